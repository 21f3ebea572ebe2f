"""PPO training of the paper's network in the render-free environment.

We use stable-baselines3's PPO (well kept, tested, the MultiDiscrete action space
maps one to one onto the paper's four branches of 3) rather than ML-Agents (Unity
only) or our own PPO. The network is SB3's ``MlpPolicy`` with separate policy and
value MLPs, ``hidden`` wide, Swish (``nn.SiLU``) between layers: its policy half is
exactly the paper's 3 → 128 → 128 → 12 and is what `extract_params` copies out.

The environments are stepped together by `hil.learn.batch_env.BatchLandingEnv`
(the worlds' physics as numpy arrays; the same episodes as ``DummyVecEnv`` over
`LandingEnv`, about 3x faster).

Determinism: for a given config and seed on CPU, with the same torch thread count,
the run is bit-repeatable: the environments are stepped in one process, world ``i``
seeded with ``seed + i``, torch is seeded and asked for deterministic algorithms.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hil.learn.config import TrainConfig, config_to_dict
from hil.learn.curve import Series
from hil.learn.curve import plot_curve as curve_png
from hil.learn.detection import DetectionModel
from hil.learn.env import LandingEnv
from hil.policy.network import MlpParams

__all__ = [
    "CURVE_FIELDS",
    "TrainResult",
    "evaluate_params",
    "extract_params",
    "plot_curve",
    "train",
    "trained_steps",
]

#: Columns of the learning-curve CSV.
CURVE_FIELDS = (
    "timesteps",
    "episodes",
    "wall_s",
    "mean_return",
    "entered_rate",
    "handover_offset_m",
    "mean_length",
)


@dataclass(frozen=True, slots=True)
class TrainResult:
    """What a training run produced.

    Attributes:
        params: The policy network's weights.
        timesteps: Agent decisions trained on.
        episodes: Episodes finished.
        wall_s: Wall-clock time of the training loop.
        curve: Learning-curve rows (`CURVE_FIELDS`).
    """

    params: MlpParams
    timesteps: int
    episodes: int
    wall_s: float
    curve: list[dict[str, float]]


def extract_params(
    model: Any, observation: str, obs_mean: Any = None, obs_var: Any = None, epsilon: float = 1e-8
) -> MlpParams:
    """Copy the policy half of an SB3 ``MlpPolicy`` into numpy `MlpParams`.

    When the training observations were normalised (``VecNormalize``: ``(x - mean) /
    sqrt(var + eps)``, no clipping reached), that affine map is folded into the first
    layer, so the result reads raw observations: ``W0' = W0 / s`` (per input row),
    ``b0' = b0 - (mean / s) @ W0``.
    """
    import torch

    layers = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    layers.append(model.policy.action_net)
    weights = [np.asarray(m.weight.detach().cpu().numpy().T, np.float64) for m in layers]
    biases = [np.asarray(m.bias.detach().cpu().numpy(), np.float64) for m in layers]
    if obs_mean is not None and obs_var is not None:
        scale = np.sqrt(np.asarray(obs_var, np.float64) + epsilon)
        mean = np.asarray(obs_mean, np.float64)
        biases[0] = biases[0] - (mean / scale) @ weights[0]
        weights[0] = weights[0] / scale[:, None]
    return MlpParams(
        tuple(np.ascontiguousarray(w, np.float32) for w in weights),
        tuple(np.ascontiguousarray(b, np.float32) for b in biases),
        observation,
    )


def trained_steps(config: TrainConfig) -> int:
    """The agent steps `train` takes: ``total_steps`` rounded up to whole rollouts.

    PPO collects ``n_steps`` from each of ``n_envs`` environments before it learns,
    and stops only after a whole rollout: ``--steps 2048`` with 16 x 256 trains 4096.
    """
    rollout = config.ppo.n_steps * config.n_envs
    return -(-config.total_steps // rollout) * rollout


def _make_callback(
    progress: Callable[[dict[str, float]], None] | None,
    curve: list[dict[str, float]],
    t0: float,
    on_steps: Callable[[int], None] | None = None,
) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class CurveCallback(BaseCallback):
        """Collects finished episodes; writes one curve row per rollout."""

        def __init__(self) -> None:
            super().__init__()
            self.returns: deque[float] = deque(maxlen=100)
            self.entered: deque[float] = deque(maxlen=100)
            self.offset: deque[float] = deque(maxlen=100)
            self.lengths: deque[float] = deque(maxlen=100)
            self.episodes = 0
            self._ret: np.ndarray[Any, np.dtype[np.float64]] | None = None
            self._len: np.ndarray[Any, np.dtype[np.int64]] | None = None

        def _on_step(self) -> bool:
            if on_steps is not None:
                on_steps(self.num_timesteps)
            rewards = self.locals["rewards"]
            original = getattr(self.training_env, "get_original_reward", None)
            if original is not None:  # VecNormalize: the curve shows the true return
                rewards = original()
            dones = self.locals["dones"]
            infos = self.locals["infos"]
            if self._ret is None:
                self._ret = np.zeros(len(rewards))
                self._len = np.zeros(len(rewards), np.int64)
            assert self._len is not None
            self._ret += rewards
            self._len += 1
            for i, done in enumerate(dones):
                if not done:
                    continue
                info = infos[i]
                self.episodes += 1
                self.returns.append(float(self._ret[i]))
                self.lengths.append(float(self._len[i]))
                self.entered.append(1.0 if info.get("entered_target") else 0.0)
                if "handover_offset_m" in info:
                    self.offset.append(float(info["handover_offset_m"]))
                self._ret[i] = 0.0
                self._len[i] = 0
            return True

        def _on_rollout_end(self) -> None:
            def mean(values: deque[float]) -> float:
                return float(np.mean(values)) if values else math.nan

            row = {
                "timesteps": float(self.num_timesteps),
                "episodes": float(self.episodes),
                "wall_s": time.perf_counter() - t0,
                "mean_return": mean(self.returns),
                "entered_rate": mean(self.entered),
                "handover_offset_m": mean(self.offset),
                "mean_length": mean(self.lengths),
            }
            curve.append(row)
            if progress is not None:
                progress(row)

    return CurveCallback()


def _schedule(start: float, final: float | None) -> Any:
    """A constant rate, or SB3's linear schedule from ``start`` to ``final``."""
    if final is None:
        return start

    def rate(progress_remaining: float) -> float:
        return final + (start - final) * progress_remaining

    return rate


def train(
    config: TrainConfig,
    *,
    on_steps: Callable[[int], None] | None = None,
    on_row: Callable[[dict[str, float]], None] | None = None,
    detection: DetectionModel | None = None,
) -> TrainResult:
    """Train a policy with PPO.

    Args:
        config: The run.
        on_steps: Called with the agent steps taken so far, after every vectorised
            step (for a progress bar; `trained_steps` is the total).
        on_row: Called with each learning-curve row as it is made.
        detection: The detection model (default: the calibrated one).

    Returns:
        The trained weights and the learning curve.
    """
    import torch
    from stable_baselines3 import PPO

    from hil.learn.batch_env import BatchLandingEnv
    from hil.learn.sb3_vec_env import SB3VecEnv

    torch.set_num_threads(config.threads)
    torch.manual_seed(config.seed)
    torch.use_deterministic_algorithms(True)

    if detection is None:
        from hil.learn.detection_config import load_detection_model

        detection = load_detection_model()
    ppo = config.ppo
    venv: Any = SB3VecEnv(BatchLandingEnv(config.env, config.n_envs, detection))
    venv.seed(config.seed)
    if ppo.normalize_observations or ppo.normalize_rewards:
        from stable_baselines3.common.vec_env import VecNormalize

        # Clipping off: the fold into the first layer is exact only without it.
        venv = VecNormalize(
            venv,
            norm_obs=ppo.normalize_observations,
            norm_reward=ppo.normalize_rewards,
            clip_obs=1e9,
            clip_reward=1e9,
            gamma=ppo.gamma,
        )
    model = PPO(
        "MlpPolicy",
        venv,
        learning_rate=_schedule(ppo.learning_rate, ppo.learning_rate_final),
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        policy_kwargs={
            "net_arch": {"pi": list(config.network.hidden), "vf": list(config.network.hidden)},
            "activation_fn": torch.nn.SiLU,
        },
        seed=config.seed,
        device="cpu",
        verbose=0,
    )
    curve: list[dict[str, float]] = []
    t0 = time.perf_counter()
    callback = _make_callback(on_row, curve, t0, on_steps)
    # hil draws its own bar (hil.progress): SB3's drew on stdout, against total_steps.
    model.learn(total_timesteps=config.total_steps, callback=callback, progress_bar=False)
    wall = time.perf_counter() - t0
    if ppo.normalize_observations:
        rms = venv.obs_rms
        params = extract_params(model, config.env.observation, rms.mean, rms.var, venv.epsilon)
    else:
        params = extract_params(model, config.env.observation)
    venv.close()
    return TrainResult(params, int(model.num_timesteps), callback.episodes, wall, curve)


def evaluate_params(
    params: MlpParams,
    config: TrainConfig,
    seeds: range = range(10),
    detection: DetectionModel | None = None,
) -> dict[str, float]:
    """Greedy render-free landings to touchdown of every config scenario × seed (quick check).

    Args:
        params: The weights.
        config: Which scenarios and environment.
        seeds: Scenario seeds.
        detection: The detection model (default: the calibrated one).

    Returns:
        ``episodes``, ``success_rate``, ``mean_deviation_m``, ``landed_rate``.
    """
    from hil.policy.network import greedy_branches, mlp_logits

    env = LandingEnv(replace(config.env, episode_end="touchdown"), detection)
    inside = landed = 0
    deviations: list[float] = []
    n = 0
    for index in range(len(config.env.scenarios)):
        for seed in seeds:
            obs, info = env.reset(seed=seed, options={"scenario": index, "seed": seed})
            done = not info.get("truncated", False) and info.get("landed", False)
            while not done:
                action = greedy_branches(mlp_logits(params, obs.reshape(1, -1)))[0]
                obs, _, terminated, truncated, info = env.step(action)
                done = terminated or truncated
            n += 1
            if info.get("landed"):
                landed += 1
                deviations.append(float(info["deviation_m"]))
                inside += bool(info.get("inside_target"))
    return {
        "episodes": float(n),
        "success_rate": inside / n if n else math.nan,
        "landed_rate": landed / n if n else math.nan,
        "mean_deviation_m": float(np.mean(deviations)) if deviations else math.nan,
    }


def plot_curve(path: str | os.PathLike[str], curve: list[dict[str, float]], title: str) -> None:
    """Plot mean episode return and success rate against steps (the paper's Fig.)."""
    curve_png(
        path,
        curve,
        title=title,
        x=("timesteps", 1e6, "environment steps (millions)"),
        left=(Series("mean_return", "mean return", "tab:blue"), "mean episode return (last 100)"),
        right=(
            [Series("entered_rate", "entered target", "tab:green")],
            "entered the target at handover (last 100)",
        ),
    )


def provenance(config: TrainConfig, result: TrainResult, command: str) -> dict[str, Any]:
    """Metadata recorded in the policy file."""
    return {
        "command": command,
        "config": config_to_dict(config),
        "timesteps": result.timesteps,
        "episodes": result.episodes,
        "wall_s": round(result.wall_s, 1),
        "final": result.curve[-1] if result.curve else {},
    }
