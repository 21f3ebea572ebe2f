"""The training environment: the closed-loop landing without rendering (Gymnasium).

One episode is one landing of a scenario (drawn from the config's list, with a
fresh seed), flown by the same pure controller as `hil land`
(`hil.core.controller.controller_step`): the agent is the policy in its slot. What
differs from `hil land` is only the camera: instead of rendering a frame and running
the HSV detector, the true image box of the target (`render_target_bbox`, the
renderer's own projection) goes through the calibrated detection model
(`hil.learn.detection`: pixel noise growing with height, misses), optionally
delayed by a latency. Then eqs. 1-8 and the observation are the controller's.

Timing is `hil land`'s, from the same code: the decisions of the episode's
`hil.sim.pipeline_timing.LoopSchedule` (without ``[pipeline]`` knobs one every 125 ms,
8 FPS, on the newest 30 FPS frame), the world stepped by `hil.sim.loop_events.LoopEvents`
through every frame stamp and every command acting (at the decision without knobs;
with them frames reach the controller late and commands act at their arrival). The
knobs are the scenario's, `EnvConfig.pipeline` for every episode, or each episode's
own, drawn from `EnvConfig.latency_randomization` (`episode_pipeline`). An episode
truncated at the timeout ends there: commands still on their way do not fly.

The agent is asked only when the controller would ask the policy (phase
``TRACKING``). Decisions in the other phases (target lost: hover and climb) run by
themselves between two agent steps; their time counts towards the reward of the
agent's last action. The network's part ends at the *handover*: the first decision
below the final-stage height (1.1 m), after which the controller's final stage
flies. With ``episode_end = "handover"`` (training) the episode terminates there;
with ``"touchdown"`` (evaluation) the final stage is flown to touchdown inside the
same step. Either way it is truncated at the scenario's timeout. The info of the
last step holds ``handover_offset_m`` and ``entered_target`` once handed over, and
``landed``, ``inside_target``, ``deviation_m`` after a touchdown.

Spaces: observation ``Box(k,)`` float32 (k = 3 paper, 17 extended); action
``MultiDiscrete([3, 3, 3, 3])`` (yaw, altitude, forward, side; docs/architecture.md §5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from hil.core.camera import CameraProfile, profile_by_name
from hil.core.command import Action, ActionMapping
from hil.core.controller import (
    ControllerInput,
    ControllerOutput,
    ControllerParams,
    ControllerState,
    Phase,
    controller_step,
    initial_state,
)
from hil.core.geometry import BBox
from hil.core.latency import Decision
from hil.core.observation import OBSERVATION_KINDS
from hil.core.schedule import CAMERA_FPS
from hil.core.tracking import world_to_body
from hil.learn.detection import DetectionModel, apply_detection_model
from hil.learn.latency_random import LatencyRandomization
from hil.learn.latency_random import episode_pipeline as draw_pipeline
from hil.learn.reward import Reward, RewardInputs, load_reward
from hil.sim.loop_events import LoopEvents
from hil.sim.pipeline_params import PipelineParams
from hil.sim.pipeline_timing import LoopSchedule
from hil.sim.platform import TARGET_SIZE_M
from hil.sim.scenario import Scenario, load_scenario
from hil.sim.target_box import PlatformPose, render_target_bbox
from hil.sim.world import World, WorldState, telemetry_of, touchdown_of

__all__ = [
    "OBS_LIMIT",
    "TRAIN_SEED_BASE",
    "EnvConfig",
    "LandingEnv",
    "episode_pipeline",
    "reward_inputs",
]

#: The phases after the network's handover (below the final-stage height).
_FINAL_PHASES = (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT, Phase.LANDING)
#: Observations are far inside this box; it exists because Gymnasium wants one.
OBS_LIMIT = 100.0
#: Training seeds start here, clear of the 0-99 the benchmarks and suites fly.
TRAIN_SEED_BASE = 1_000_000


@dataclass(frozen=True, slots=True)
class EnvConfig:
    """What the environment simulates.

    Attributes:
        scenarios: Built-in names or TOML paths; each episode draws one uniformly.
        observation: ``paper`` or ``extended``.
        latency_s: Extra age of the detection beyond the frame's own (0: the box
            is measured on the newest frame, as in `hil land`).
        reward: ``paper`` or ``module:function`` (`hil.learn.reward.load_reward`).
        geometry: ``linear`` (the paper's) or ``exact``.
        speed_mps: Overrides the scenarios' commanded horizontal speed when set.
        episode_end: ``handover`` (the network's part is done; training) or
            ``touchdown`` (the final stage flown too; evaluation).
        feed_forward: The controller adds the platform's velocity to the agent's
            branches in TRACKING (``ControllerParams.tracking_feed_forward``, as the
            baseline declares); off for the shipped PPO policies, trained without it.
        pipeline: The ``[pipeline]`` knobs every episode flies instead of its
            scenario's (`hil.sim.pipeline_params.PipelineParams`); None: the scenario's.
        latency_randomization: Each episode draws its own ``[pipeline]`` knobs from
            it instead (`hil.learn.latency_random`, `episode_pipeline`); None: off.
            Not with ``pipeline``.
    """

    scenarios: tuple[str, ...] = (
        "static",
        "linear",
        "circle",
        "waypoints",
        "random-walk",
        "windy",
        "high-altitude",
    )
    observation: str = "paper"
    latency_s: float = 0.0
    reward: str = "paper"
    geometry: str = "linear"
    speed_mps: float | None = None
    episode_end: str = "handover"
    feed_forward: bool = False
    pipeline: PipelineParams | None = None
    latency_randomization: LatencyRandomization | None = None

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise ValueError("scenarios must not be empty")
        if self.observation not in OBSERVATION_KINDS:
            raise ValueError(f"observation={self.observation!r}, expected paper or extended")
        if not (0.0 <= self.latency_s <= 1.0):
            raise ValueError(f"latency_s={self.latency_s!r}, expected 0..1")
        if self.episode_end not in ("handover", "touchdown"):
            raise ValueError(f"episode_end={self.episode_end!r}, expected handover or touchdown")
        if self.pipeline is not None and self.latency_randomization is not None:
            raise ValueError("pipeline and latency_randomization: fixed knobs or drawn ones")


def episode_pipeline(config: EnvConfig, scenario: Scenario, seed: int) -> PipelineParams:
    """The ``[pipeline]`` knobs an episode of ``scenario`` flies (both envs ask here).

    Drawn from `EnvConfig.latency_randomization` when set, from the episode's seed
    (`hil.learn.latency_random.episode_pipeline`, its own stream: the episode's other
    draws stay as they were); else `EnvConfig.pipeline` when set; else the
    scenario's own.

    Args:
        config: The environment.
        scenario: The scenario the episode drew.
        seed: The episode's scenario seed (itself drawn from the environment's seed,
            so episode ``k`` of world ``i`` has one table, whichever env flies it).
    """
    if config.latency_randomization is not None:
        return draw_pipeline(config.latency_randomization, seed, 0)
    return config.pipeline if config.pipeline is not None else scenario.pipeline


def reward_inputs(state: WorldState) -> RewardInputs:
    """The true quantities a reward looks at, from a world state."""
    uav, platform = state.uav, state.platform
    rel = (platform.x - uav.x, platform.y - uav.y)
    horizontal = math.hypot(*rel)
    forward, right = world_to_body(rel, uav.yaw_deg)
    theta = math.degrees(math.atan2(right, forward)) if horizontal > 1e-6 else 0.0
    td = state.touchdown
    rel_pf = td if td is not None else touchdown_of(state.t_ns, uav, platform)
    half = TARGET_SIZE_M / 2.0
    return RewardInputs(
        theta_deg=theta,
        horizontal_m=horizontal,
        height_m=uav.z,
        over_target=abs(rel_pf.dx) <= half and abs(rel_pf.dy) <= half,
        touched_down=td is not None,
        inside_target=bool(td is not None and td.inside_target),
        relative_speed_mps=(
            0.0 if td is not None else math.hypot(uav.vx - platform.vx, uav.vy - platform.vy)
        ),
    )


class LandingEnv(gym.Env[NDArray[np.float32], NDArray[np.int64]]):
    """Gymnasium environment over the render-free closed loop (module docstring).

    Args:
        config: What to simulate.
        detection: The detection model (default: the calibrated one shipped with
            hil, `hil.learn.detection_config.load_detection_model`).
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 (Gymnasium's API)

    def __init__(
        self, config: EnvConfig | None = None, detection: DetectionModel | None = None
    ) -> None:
        super().__init__()
        self.config = config if config is not None else EnvConfig()
        if detection is None:
            from hil.learn.detection_config import load_detection_model

            detection = load_detection_model()
        self.detection = detection
        self.reward_fn: Reward = load_reward(self.config.reward)
        self._scenarios: list[Scenario] = [load_scenario(s) for s in self.config.scenarios]
        k = OBSERVATION_KINDS[self.config.observation]
        self._obs_size = k
        self.observation_space = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (k,), np.float32)
        self.action_space = gym.spaces.MultiDiscrete([3, 3, 3, 3])
        self._latency_frames = round(self.config.latency_s * CAMERA_FPS)
        # Set by reset().
        self._world: World | None = None
        self._scenario: Scenario = self._scenarios[0]
        self._profile: CameraProfile = profile_by_name(self._scenario.camera_profile)
        self._params = ControllerParams()
        self._ctrl: ControllerState = initial_state()
        self._schedule = LoopSchedule(PipelineParams(), 0, self._scenario.timeout_ns)
        self._loop: LoopEvents | None = None
        self._decision: Decision | None = None
        # The world at each camera frame from the oldest a detection may still see.
        self._states: dict[int, WorldState] = {}
        self._k = 0
        self._det_rng = np.random.default_rng(0)
        self._pending: ControllerInput | None = None
        self._before: RewardInputs | None = None
        self._handover: RewardInputs | None = None
        self._entered_now = False

    # --- Gymnasium API ------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a landing: draw a scenario and its seed, fly to the first decision.

        Args:
            seed: Seeds the environment's generator (Gymnasium's rule).
            options: ``scenario`` (index into the config's list) and ``seed`` (the
                scenario seed) pin the draw, for evaluation.

        Returns:
            The first observation and an info dict (``scenario``, ``seed``).
        """
        super().reset(seed=seed)
        rng = self.np_random
        opts = options or {}
        index = int(opts.get("scenario", rng.integers(len(self._scenarios))))
        run_seed = int(opts.get("seed", TRAIN_SEED_BASE + int(rng.integers(2**30))))
        self._det_rng = np.random.default_rng(int(rng.integers(2**63)))
        scenario = self._scenarios[index]
        self._scenario = scenario
        self._profile = profile_by_name(scenario.camera_profile)
        speed = (
            self.config.speed_mps if self.config.speed_mps is not None else scenario.uav.speed_mps
        )
        self._params = ControllerParams(
            mapping=ActionMapping(horizontal_mps=speed),
            geometry=self.config.geometry,
            observation=self.config.observation,
            tracking_feed_forward=self.config.feed_forward,
        )
        self._world = World(scenario, run_seed, camera_fps=CAMERA_FPS)
        params = episode_pipeline(self.config, scenario, run_seed)
        self._schedule = LoopSchedule(params, run_seed, scenario.timeout_ns)
        self._states = {}
        self._loop = LoopEvents(self._world, self._on_capture)
        self._decision = None
        self._ctrl = initial_state()
        self._k = 0
        self._pending = None
        self._handover = None
        self._entered_now = False
        obs, _, _, truncated, info = self._run_to_agent()
        if obs is None:  # landed or timed out before ever seeing the target
            obs = np.zeros(self._obs_size, np.float32)
        self._before = reward_inputs(self._world.state)
        info.update(scenario=scenario.name, seed=run_seed, truncated=truncated)
        return obs, info

    def step(
        self, action: NDArray[np.int64] | Sequence[int]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Apply the agent's branches at this decision, fly to the next one.

        Args:
            action: Four values in {0, 1, 2}: yaw, altitude, forward, side.

        Returns:
            ``(observation, reward, terminated, truncated, info)``.
        """
        world, pending, before = self._world, self._pending, self._before
        if world is None or pending is None or before is None:
            raise RuntimeError("step() before reset() or after the episode ended")
        chosen = Action(*(int(a) for a in action))
        self._ctrl, out = controller_step(
            self._ctrl, pending, self._params, self._profile, lambda _obs: chosen
        )
        self._apply(out)
        self._entered_now = False
        obs, terminated, _, truncated, info = self._run_to_agent()
        after = replace(
            reward_inputs(world.state),
            entered_target=self._entered_now,
            action=chosen.as_tuple(),
        )
        reward = float(self.reward_fn(before, after))
        self._before = after
        if obs is None:
            obs = np.zeros(self._obs_size, np.float32)
            self._pending = None
        return obs, reward, terminated, truncated, info

    # --- the loop -------------------------------------------------------------------

    def _on_capture(self, n: int, _stamp: int, state: WorldState) -> None:
        self._states[n] = state

    def _apply(self, out: ControllerOutput) -> None:
        """Queue the decision's commands to act at its act time (now without knobs)."""
        loop, decision = self._loop, self._decision
        assert loop is not None
        assert decision is not None
        loop.queue(decision.act_ns, out.flight, out.gimbal)
        loop.run_to(decision.decided_ns, acts=True)  # the world is there: nothing moves
        self._k += 1

    def _detect(self, captured: WorldState) -> BBox | None:
        uav, platform = captured.uav, captured.platform
        box = render_target_bbox(
            self._profile,
            (uav.x, uav.y, uav.z),
            uav.yaw_deg,
            captured.gimbal.pitch_deg,
            PlatformPose(platform.x, platform.y, platform.heading_deg),
        )
        return apply_detection_model(
            self.detection,
            box,
            uav.z,
            self._det_rng,
            self._profile.width,
            self._profile.height,
        )

    def _inputs_now(self, decision: Decision) -> ControllerInput | None:
        """Advance through the frames and acts to this decision; None at touchdown."""
        loop = self._loop
        assert loop is not None
        self._decision = decision
        if not loop.run_to(decision.decided_ns):
            return None
        loop.take(decision.seq)
        seq, states = decision.seq, self._states
        # The box is as old as the latency; the telemetry is the frame's own.
        oldest = max(seq - self._latency_frames, 0)
        captured, frame = states[oldest], states[seq]
        for old in [m for m in states if m < oldest]:
            del states[old]
        return ControllerInput(frame.t_ns, self._detect(captured), telemetry_of(frame))

    def _run_to_agent(
        self,
    ) -> tuple[NDArray[np.float32] | None, bool, bool, bool, dict[str, Any]]:
        """Fly decisions the agent is not asked about, up to one it is.

        Returns:
            ``(obs or None, terminated, _, truncated, info)``; obs is None when the
            episode ended.
        """
        world = self._world
        assert world is not None
        while True:
            decision = self._schedule.decision(self._k)
            if decision is None:  # it would start past the timeout
                return None, False, False, True, self._info()
            inputs = self._inputs_now(decision)
            if inputs is None:
                return None, True, False, False, self._info()
            seen: list[tuple[float, ...]] = []

            def probe(obs: Sequence[float], seen: list[tuple[float, ...]] = seen) -> Action:
                seen.append(tuple(obs))
                return Action()

            state, out = controller_step(self._ctrl, inputs, self._params, self._profile, probe)
            if seen:
                self._pending = inputs
                return np.asarray(seen[0], np.float32), False, False, False, self._info()
            self._ctrl = state
            self._apply(out)
            if self._handover is None and state.phase in _FINAL_PHASES:
                self._handover = reward_inputs(world.state)
                self._entered_now = self._handover.over_target
                if self.config.episode_end == "handover":
                    return None, True, False, False, self._info()

    def _info(self) -> dict[str, Any]:
        world = self._world
        assert world is not None
        td = world.touchdown
        info: dict[str, Any] = {
            "t_s": world.t_ns / 1e9,
            "phase": self._ctrl.phase.name,
            "landed": td is not None,
        }
        if self._handover is not None:
            info.update(
                handover_offset_m=self._handover.horizontal_m,
                entered_target=self._handover.over_target,
            )
        if td is not None:
            info.update(inside_target=td.inside_target, deviation_m=td.deviation_m)
        return info

    def controller_phase(self) -> Phase:
        """The controller's phase now (for tests and diagnostics)."""
        return self._ctrl.phase
