"""`BatchLandingEnv` as a stable-baselines3 ``VecEnv``.

Per-world info dicts with ``terminal_observation`` and ``TimeLimit.truncated``, and
SB3's seeding rule, so that PPO trains on the batched environment exactly as it
would on ``DummyVecEnv`` over `hil.learn.env.LandingEnv`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from hil.learn.batch_env import BatchLandingEnv

__all__ = ["SB3VecEnv"]


class SB3VecEnv(VecEnv):
    """`BatchLandingEnv` as a stable-baselines3 ``VecEnv``.

    Seeds follow SB3's rule (``seed(s)`` gives world ``i`` the seed ``s + i`` at the
    next `reset`), as ``DummyVecEnv`` over `LandingEnv` does, so the same training
    run sees the same episodes with either. Each step's info of a world whose
    episode ended holds ``landed``, ``inside_target``, ``deviation_m`` (when landed),
    ``t_s``, ``scenario``, ``seed``, SB3's ``terminal_observation`` and
    ``TimeLimit.truncated``.

    Args:
        env: The batch environment.
    """

    def __init__(self, env: BatchLandingEnv) -> None:
        self.env = env
        self._actions: NDArray[np.int64] | None = None
        self.render_mode = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    def reset(self) -> NDArray[np.float32]:
        """Reset every world with the pending seeds and options."""
        seeds = list(self._seeds)
        options: dict[str, Any] = {}
        opts = self._options
        for key in ("scenario", "seed"):
            if opts and all(key in o for o in opts):
                options[key] = [o[key] for o in opts]
        obs, infos = self.env.reset(
            seed=seeds if any(s is not None for s in seeds) else None, options=options
        )
        self.reset_infos = [
            {"scenario": infos["scenario"][i], "seed": int(infos["seed"][i])}
            for i in range(self.num_envs)
        ]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: NDArray[np.int64]) -> None:
        """Store the actions for `step_wait`."""
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every world; ended ones are reset (their last obs in the info)."""
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        rewards, terminated, truncated, ended, _ = self.env._step(self._actions)
        self._actions = None
        obs = self.env._obs.copy()
        t_s = (self.env.world.t_ns / 1e9).tolist()
        infos: list[dict[str, Any]] = [{"t_s": t, "landed": False} for t in t_s]
        for e in ended:
            info = dict(e.info)
            info["terminal_observation"] = np.zeros(self.env._obs_shape, np.float32)
            info["TimeLimit.truncated"] = e.truncated and not e.terminated
            infos[e.index] = info
        dones = terminated | truncated
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        """Close the batch environment."""
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The batch environment's attribute, once per world asked."""
        return [
            getattr(self, attr_name) if attr_name == "render_mode" else getattr(self.env, attr_name)
            for _ in self._get_indices(indices)
        ]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the batch environment (shared by all worlds)."""
        setattr(self.env, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the batch environment, once per world asked."""
        method = getattr(self.env, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper[Any, Any, Any, Any]], indices: VecEnvIndices = None
    ) -> list[bool]:
        """No world is wrapped."""
        return [False for _ in self._get_indices(indices)]
