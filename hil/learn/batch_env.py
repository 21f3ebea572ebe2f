"""Many landings at once: the training environment over `BatchWorld`.

`BatchLandingEnv` is a Gymnasium vector environment of n landings, each exactly a
`hil.learn.env.LandingEnv` episode: the same scenario draw and seeds, the same
controller (`hil.core.controller.controller_step`, called per world: it is the real,
pure Python controller), detection model, 8 FPS decisions on the newest 30 FPS
frame, reward over the span of an agent decision, the agent asked only in phase
``TRACKING``, the end at the handover to the final stage or at touchdown
(``EnvConfig.episode_end``, terminated) or at the scenario's timeout (truncated).
It runs the same model code as `LandingEnv` and `hil land`: the world is
`hil.sim.world` (a `hil.learn.batch_world.BatchWorld` is N of them), the target's
true box is `hil.sim.target_box.render_target_bbox`, the detection model
`hil.learn.detection.apply_detection_model` and the reward inputs
`hil.learn.env.reward_inputs`. What the batch saves is the per-step overhead of N
separate environments, and the agent sees all N at once.

World ``i`` has its own generator, seeded like the ``i``-th environment of
``gymnasium.vector.SyncVectorEnv`` (``reset(seed=s)`` seeds it with ``s + i``),
drawing what `LandingEnv.reset` draws (scenario, scenario seed, detection seed), and
its detection noise comes from its own stream. So world ``i`` flies the landing a
`LandingEnv` seeded ``s + i`` flies under the same actions, whatever the other worlds
do, bit for bit: it is the same code on the same state. The tests check episodes
against `LandingEnv`.

``[pipeline]`` knobs (the scenario's, `EnvConfig.pipeline`, or drawn per episode
from `EnvConfig.latency_randomization` and the episode's seed:
`hil.learn.env.episode_pipeline`): a world that flies them takes its decisions
from its `hil.sim.pipeline_timing.LoopSchedule` and is stepped by
`hil.sim.loop_events.LoopEvents` (`BatchWorld.reset` with ``queued``), as
`LandingEnv` is; the others keep the frame ring, which is the same loop without
latencies.

Rounds: a `step` applies every world's action, then flies rounds of one decision per
world that is not yet waiting for the agent, until none is left; a world losing the
target or in the final stage flies many decisions in one step, so the last rounds
hold few worlds.

Autoreset: ``AutoresetMode.SAME_STEP`` (``metadata["autoreset_mode"]``), what
stable-baselines3 expects: a world that ends is reset within the same `step`; the
returned observation is the new episode's first one, and ``infos["final_obs"]`` /
``infos["final_info"]`` (masks ``"_final_obs"`` / ``"_final_info"``) hold the ended
episode's last observation (zeros, as `LandingEnv` returns) and its info: `LandingEnv`'s
(``t_s``, ``phase``, ``landed``; ``handover_offset_m``, ``entered_target`` once
handed over; ``inside_target``, ``deviation_m`` after a touchdown) plus ``scenario``
and ``seed``. A landing that ends before the agent is ever asked (never with the
built-in scenarios) shows a zero observation; the next `step` ignores its action and
ends it with reward 0, as if it had been one step.

`hil.learn.sb3_vec_env.SB3VecEnv` adapts it to stable-baselines3.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from hil.core.camera import profile_by_name
from hil.core.command import Action, ActionMapping, FlightControl, GimbalCommand
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    ControllerState,
    Phase,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.geometry import BBox
from hil.core.latency import Decision
from hil.core.observation import OBSERVATION_KINDS
from hil.core.schedule import (
    CAMERA_FPS,
    NS_PER_S,
    PROCESSED_FPS,
    decision_period_ns,
    frame_stamp_ns,
    newest_frame_index,
)
from hil.learn.batch_world import BatchWorld
from hil.learn.detection import DetectionModel, apply_detection_model
from hil.learn.env import (
    OBS_LIMIT,
    TRAIN_SEED_BASE,
    EnvConfig,
    episode_pipeline,
    reward_inputs,
)
from hil.learn.reward import Reward, RewardInputs, load_reward
from hil.sim.pipeline_timing import LoopSchedule
from hil.sim.scenario import Scenario, load_scenario
from hil.sim.target_box import PlatformPose, render_target_bbox

__all__ = ["BatchLandingEnv"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

#: The phases after the network's handover, as `hil.learn.env`.
_FINAL_PHASES = (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT, Phase.LANDING)


def _constant(action: Action) -> Callable[[Sequence[float]], Action]:
    """A policy that answers ``action`` (the agent's choice at a pending decision)."""

    def act(_obs: Sequence[float]) -> Action:
        return action

    return act


@dataclass(slots=True)
class _Ended:
    """An episode that ended in this step."""

    index: int
    terminated: bool
    truncated: bool
    info: dict[str, Any]


# --- the environment -------------------------------------------------------------------


class BatchLandingEnv(gym.vector.VectorEnv[NDArray[np.float32], NDArray[np.int64], NDArray[Any]]):
    """n `LandingEnv` landings stepped together (module docstring).

    Args:
        config: What to simulate (as `LandingEnv`).
        n: Number of landings.
        detection: The detection model (default: the calibrated one shipped with hil).
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (Gymnasium's API)
        "autoreset_mode": AutoresetMode.SAME_STEP,
        "render_modes": [],
    }

    def __init__(
        self,
        config: EnvConfig,
        n: int,
        detection: DetectionModel | None = None,
    ) -> None:
        if n < 1:
            raise ValueError(f"n={n!r}, expected >= 1")
        self.config = config
        if detection is None:
            from hil.learn.detection_config import load_detection_model

            detection = load_detection_model()
        self.detection = detection
        self.reward_fn: Reward = load_reward(config.reward)
        self._scenarios: list[Scenario] = [load_scenario(s) for s in config.scenarios]
        self._profiles = [profile_by_name(s.camera_profile) for s in self._scenarios]
        self._ctrl_params = [
            ControllerParams(
                mapping=ActionMapping(
                    horizontal_mps=config.speed_mps
                    if config.speed_mps is not None
                    else s.uav.speed_mps
                ),
                geometry=config.geometry,
                observation=config.observation,
                tracking_feed_forward=config.feed_forward,
            )
            for s in self._scenarios
        ]
        self.num_envs = n
        k = OBSERVATION_KINDS[config.observation]
        self.single_observation_space = gym.spaces.Box(-OBS_LIMIT, OBS_LIMIT, (k,), np.float32)
        self.single_action_space = gym.spaces.MultiDiscrete([3, 3, 3, 3])
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._period = decision_period_ns(PROCESSED_FPS)
        self._latency = round(config.latency_s * CAMERA_FPS)
        self.world = BatchWorld(n, camera_fps=CAMERA_FPS, frame_history=self._latency + 1)
        self._rngs = [seeding.np_random(None)[0] for _ in range(n)]
        self._det_rngs = [np.random.default_rng(0) for _ in range(n)]
        self._index = [0] * n
        self._seed = [0] * n
        self._ctrl: list[ControllerState] = [initial_state()] * n
        self._k = np.zeros(n, np.int64)
        # Worlds with [pipeline] knobs: their decisions, and the one being flown.
        self._schedule: list[LoopSchedule | None] = [None] * n
        self._decision: list[Decision | None] = [None] * n
        self._pending: list[ControllerInput | None] = [None] * n
        self._before: list[RewardInputs | None] = [None] * n
        self._handover: list[RewardInputs | None] = [None] * n
        self._entered_now = [False] * n
        self._chosen: list[tuple[int, int, int, int] | None] = [None] * n
        self._reset_end: list[tuple[bool, bool, dict[str, Any]] | None] = [None] * n
        self._obs_shape = (k,)
        self._obs = np.zeros((n, k), np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, np.bool_)
        self._truncated = np.zeros(n, np.bool_)
        self._ready = False

    # --- Gymnasium API -------------------------------------------------------------

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Start a landing in every world (`LandingEnv.reset` per world).

        Args:
            seed: An int seeds world ``i`` with ``seed + i`` (`SyncVectorEnv`'s rule);
                a sequence gives one seed (or None) per world.
            options: ``scenario`` and ``seed``, each an int for every world or a
                sequence of n, pin the draws (as `LandingEnv.reset`'s options).

        Returns:
            The first observations (n, k) and the infos (``scenario``, ``seed``,
            ``t_s``, ``landed``, with ``_``-masks).
        """
        n = self.num_envs
        if seed is not None:
            seeds = [seed + i for i in range(n)] if isinstance(seed, int) else list(seed)
            if len(seeds) != n:
                raise ValueError(f"reset: {len(seeds)} seeds for {n} worlds")
            for i, s in enumerate(seeds):
                if s is not None:
                    self._rngs[i] = seeding.np_random(s)[0]
        opts = options or {}
        per_world = [self._option(opts, i) for i in range(n)]
        ended: list[_Ended] = []
        for i in range(n):
            self._reset_world(i, per_world[i])
        self._fly(list(range(n)), [False] * n, ended, autoreset=False)
        self._ready = True
        infos = self._infos(range(n), ended)
        return self._obs.copy(), infos

    def step(
        self, actions: NDArray[np.int64] | Sequence[Sequence[int]]
    ) -> tuple[
        NDArray[np.float32],
        NDArray[np.float64],
        NDArray[np.bool_],
        NDArray[np.bool_],
        dict[str, Any],
    ]:
        """Apply every world's branches, fly each to its next agent decision.

        Args:
            actions: (n, 4) values in {0, 1, 2}: yaw, altitude, forward, side.

        Returns:
            ``(observations, rewards, terminated, truncated, infos)``; ended worlds
            are already reset (SAME_STEP, module docstring).
        """
        rewards, terminated, truncated, ended, resets = self._step(actions)
        infos = self._infos(resets, ended)
        return self._obs.copy(), rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release."""

    # --- stepping ------------------------------------------------------------------

    def _step(
        self, actions: NDArray[np.int64] | Sequence[Sequence[int]]
    ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_], list[_Ended], list[int]]:
        if not self._ready:
            raise RuntimeError("step() before reset()")
        n = self.num_envs
        acts = np.asarray(actions, np.int64).reshape(n, 4).tolist()
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, np.bool_)
        self._truncated = np.zeros(n, np.bool_)
        ended: list[_Ended] = []
        resets: list[int] = []
        flying: list[int] = []
        flights: list[FlightControl] = []
        gimbals: list[GimbalCommand] = []
        for i in range(n):
            pending = self._pending[i]
            if pending is None:
                end = self._reset_end[i]
                assert end is not None
                # Ended before the agent was ever asked: one empty step, then anew.
                self._terminated[i], self._truncated[i] = end[0], end[1]
                ended.append(_Ended(i, end[0], end[1], end[2]))
                self._reset_world(i, {})
                resets.append(i)
                continue
            a = acts[i]
            chosen = Action(a[0], a[1], a[2], a[3])
            state, out = controller_step(
                self._ctrl[i],
                pending,
                self._ctrl_params[self._index[i]],
                self._profiles[self._index[i]],
                _constant(chosen),
            )
            self._ctrl[i] = state
            self._entered_now[i] = False
            self._chosen[i] = chosen.as_tuple()
            flights.append(out.flight)
            gimbals.append(out.gimbal)
            flying.append(i)
        self.world.command(flying, flights, gimbals, self._act_times(flying))
        self._k[flying] += 1
        stepping = [True] * len(flying) + [False] * len(resets)
        self._fly(flying + resets, stepping, ended, autoreset=True, resets=resets)
        return self._rewards, self._terminated, self._truncated, ended, resets

    def _option(self, opts: dict[str, Any], i: int) -> dict[str, int]:
        out: dict[str, int] = {}
        for key in ("scenario", "seed"):
            if key in opts:
                value = opts[key]
                out[key] = int(value if isinstance(value, int | np.integer) else value[i])
        return out

    def _reset_world(self, i: int, opts: dict[str, int]) -> None:
        """`LandingEnv.reset`'s draws and set-up, for world ``i``."""
        rng = self._rngs[i]
        # The same draws in the same order as LandingEnv.reset (its defaults are
        # evaluated even when an option pins the value).
        drawn_index = int(rng.integers(len(self._scenarios)))
        drawn_seed = TRAIN_SEED_BASE + int(rng.integers(2**30))
        index = opts.get("scenario", drawn_index)
        run_seed = opts.get("seed", drawn_seed)
        self._det_rngs[i] = np.random.default_rng(int(rng.integers(2**63)))
        self._index[i] = index
        self._seed[i] = run_seed
        scenario = self._scenarios[index]
        params = episode_pipeline(self.config, scenario, run_seed)
        queued = not params.is_default
        self.world.reset(i, scenario, run_seed, queued=queued)
        self._schedule[i] = LoopSchedule(params, run_seed, scenario.timeout_ns) if queued else None
        self._decision[i] = None
        self._ctrl[i] = initial_state()
        self._k[i] = 0
        self._pending[i] = None
        self._before[i] = None
        self._handover[i] = None
        self._entered_now[i] = False
        self._reset_end[i] = None
        self._obs[i] = 0.0

    def _fly(
        self,
        active: list[int],
        stepping: list[bool],
        ended: list[_Ended],
        *,
        autoreset: bool,
        resets: list[int] | None = None,
    ) -> None:
        """Fly decisions the agent is not asked about, up to one it is, per world.

        Args:
            active: Worlds to fly; each has its next decision index in ``_k``.
            stepping: Per world, whether it flies an agent action (its reward is
                due on arrival) or a fresh reset.
            ended: Collects the episodes that end.
            autoreset: Reset an ended stepping world and fly on (SAME_STEP).
            resets: Collects the worlds reset here.
        """
        mode = dict(zip(active, stepping, strict=True))
        world = self.world
        while active:
            rows = np.asarray(active, np.int64)
            timeouts = np.array([self._scenarios[self._index[i]].timeout_ns for i in active])
            t_dec, late = self._decision_times(rows, timeouts)
            go = rows[~late]
            targets = world.t_ns.copy()
            targets[go] = t_dec[~late]
            world.advance_to(targets)
            landed = world.touched_down[go]
            deciding = go[~landed]
            arrivals: list[int] = []
            ends: list[tuple[int, bool, bool]] = [(i, False, True) for i in rows[late].tolist()]
            ends += [(i, True, False) for i in go[landed].tolist()]
            next_active: list[int] = []
            if deciding.size:
                arrivals, next_active, handed = self._decide(deciding, t_dec[~late][~landed])
                if handed:
                    self._hand_over(handed)
                    if self.config.episode_end == "handover":
                        ends += [(i, True, False) for i in handed]
                        gone = set(handed)
                        next_active = [i for i in next_active if i not in gone]
            self._arrive(arrivals, ends, mode, ended)
            if autoreset:
                for i, _, _ in ends:
                    if mode[i]:
                        self._reset_world(i, {})
                        mode[i] = False
                        next_active.append(i)
                        if resets is not None:
                            resets.append(i)
            active = next_active

    def _decide(self, rows: IntArray, t_dec: IntArray) -> tuple[list[int], list[int], list[int]]:
        """One decision of each world in ``rows`` at its time ``t_dec``.

        Returns:
            The worlds now waiting for the agent, those whose decision flew, and of
            these the ones that just handed over to the final stage.
        """
        world = self.world
        newest = (CAMERA_FPS * (t_dec + 1) - 1) // NS_PER_S
        for j, i in enumerate(rows.tolist()):
            decision = self._decision[i]
            if decision is not None:
                newest[j] = decision.seq  # with knobs: the schedule's frame
        frame = world.frames(rows, newest)
        captured = frame
        oldest = np.maximum(newest - self._latency, 0)
        if self._latency:
            captured = world.frames(rows, oldest)
        for i, n, o in zip(rows.tolist(), newest.tolist(), oldest.tolist(), strict=True):
            world.forget(i, n, o)
        bboxes = self._detect(rows, captured)
        frame_t = (newest * NS_PER_S) // CAMERA_FPS
        frame_l = frame.tolist()
        t_l = frame_t.tolist()
        asked: list[int] = []
        flown: list[int] = []
        flights: list[FlightControl] = []
        gimbals: list[GimbalCommand] = []
        for j, i in enumerate(rows.tolist()):
            fr = frame_l[j]
            bbox = bboxes[j]
            tel = Telemetry(
                height_m=fr[2], gimbal_pitch_deg=fr[6], yaw_deg=fr[3], velocity_mps=(fr[4], fr[5])
            )
            inputs = ControllerInput(t_l[j], bbox, tel)
            seen: list[Sequence[float]] = []

            def probe(obs: Sequence[float], seen: list[Sequence[float]] = seen) -> Action:
                seen.append(obs)
                return Action()

            index = self._index[i]
            state, out = controller_step(
                self._ctrl[i], inputs, self._ctrl_params[index], self._profiles[index], probe
            )
            if seen:
                self._pending[i] = inputs
                self._obs[i] = seen[0]
                asked.append(i)
            else:
                self._ctrl[i] = state
                flights.append(out.flight)
                gimbals.append(out.gimbal)
                flown.append(i)
        world.command(flown, flights, gimbals, self._act_times(flown))
        self._k[flown] += 1
        handed = [
            i for i in flown if self._handover[i] is None and self._ctrl[i].phase in _FINAL_PHASES
        ]
        return asked, flown, handed

    def _decision_times(
        self, rows: IntArray, timeouts: IntArray
    ) -> tuple[IntArray, NDArray[np.bool_]]:
        """Each world's next decision instant, and whether there is none (the timeout).

        Without knobs a decision past the timeout is none; with them the schedule's
        rule holds, as in `LandingEnv`: none starts past the timeout, but one started
        before it is decided (and flown) even after it.
        """
        t_dec = self._k[rows] * self._period
        late = t_dec > timeouts
        for j, i in enumerate(rows.tolist()):
            schedule = self._schedule[i]
            if schedule is not None:
                decision = self._decision[i] = schedule.decision(int(self._k[i]))
                late[j] = decision is None
                t_dec[j] = timeouts[j] + 1 if decision is None else decision.decided_ns
        return t_dec, late

    def _act_times(self, rows: list[int]) -> list[int]:
        """When the commands of each world's decision act (read for knob worlds only)."""
        return [-1 if (d := self._decision[i]) is None else d.act_ns for i in rows]

    def _hand_over(self, rows: list[int]) -> None:
        """Record the handover to the final stage (as `LandingEnv._run_to_agent`)."""
        for i, ri in zip(rows, self._reward_inputs_now(rows), strict=True):
            self._handover[i] = ri
            self._entered_now[i] = ri.over_target

    def _reward_inputs_now(self, rows: list[int]) -> list[RewardInputs]:
        """`hil.learn.env.reward_inputs` of the worlds now."""
        return [reward_inputs(self.world.state(i)) for i in rows]

    def _detect(self, rows: IntArray, captured: FloatArray) -> list[BBox | None]:
        """Detected boxes of the captured frames: `hil.learn.env.LandingEnv`'s model."""
        out: list[BBox | None] = []
        for j, i in enumerate(rows.tolist()):
            prof = self._profiles[self._index[i]]
            x, y, z, yaw, _, _, pitch, px, py, heading = captured[j].tolist()
            true = render_target_bbox(prof, (x, y, z), yaw, pitch, PlatformPose(px, py, heading))
            rng = self._det_rngs[i]
            out.append(apply_detection_model(self.detection, true, z, rng, prof.width, prof.height))
        return out

    def _arrive(
        self,
        arrivals: list[int],
        ends: list[tuple[int, bool, bool]],
        mode: dict[int, bool],
        ended: list[_Ended],
    ) -> None:
        """Rewards of worlds at an agent decision or at the end of their episode."""
        everyone = arrivals + [e[0] for e in ends]
        if not everyone:
            return
        for i, after in zip(everyone, self._reward_inputs_now(everyone), strict=True):
            before = self._before[i]
            if mode[i]:
                assert before is not None
                after = replace(after, entered_target=self._entered_now[i], action=self._chosen[i])
                self._rewards[i] = float(self.reward_fn(before, after))
            self._before[i] = after
        for i, terminated, truncated in ends:
            info = self._end_info(i, terminated)
            self._pending[i] = None
            if mode[i]:
                self._terminated[i], self._truncated[i] = terminated, truncated
                ended.append(_Ended(i, terminated, truncated, info))
            else:
                self._reset_end[i] = (terminated, truncated, info)
                self._obs[i] = 0.0

    def _end_info(self, i: int, terminated: bool) -> dict[str, Any]:
        """`LandingEnv`'s info at the end of an episode."""
        td = self.world.touchdown(i)
        t_ns = int(self.world.t_ns[i])
        if terminated and td is not None:
            # LandingEnv's world stops at the first frame stamp after the touchdown.
            n_first = newest_frame_index(td.t_ns - 1, CAMERA_FPS) + 1
            t_ns = min(t_ns, frame_stamp_ns(n_first, CAMERA_FPS))
        info: dict[str, Any] = {
            "t_s": t_ns / 1e9,
            "phase": self._ctrl[i].phase.name,
            "landed": td is not None,
            "scenario": self._scenarios[self._index[i]].name,
            "seed": self._seed[i],
        }
        handover = self._handover[i]
        if handover is not None:
            info.update(
                handover_offset_m=handover.horizontal_m, entered_target=handover.over_target
            )
        if td is not None:
            info.update(inside_target=td.inside_target, deviation_m=td.deviation_m)
        return info

    # --- infos -----------------------------------------------------------------------

    def _infos(self, resets: Iterable[int], ended: list[_Ended]) -> dict[str, Any]:
        n = self.num_envs
        every = np.ones(n, np.bool_)
        infos: dict[str, Any] = {
            "t_s": self.world.t_ns / 1e9,
            "_t_s": every,
            "landed": self.world.touched_down.copy(),
            "_landed": every.copy(),
        }
        reset_rows = list(resets)
        if reset_rows:
            mask = np.zeros(n, np.bool_)
            mask[reset_rows] = True
            scen = np.full(n, None, dtype=object)
            seeds = np.zeros(n, np.int64)
            for i in reset_rows:
                scen[i] = self._scenarios[self._index[i]].name
                seeds[i] = self._seed[i]
            infos.update(scenario=scen, _scenario=mask, seed=seeds, _seed=mask.copy())
        if ended:
            mask = np.zeros(n, np.bool_)
            final_obs = np.full(n, None, dtype=object)
            final_info: dict[str, Any] = {}
            for e in ended:
                mask[e.index] = True
                final_obs[e.index] = np.zeros(self._obs_shape, np.float32)
                final_info = self._add_info(final_info, e.info, e.index)
            infos.update(final_obs=final_obs, _final_obs=mask, final_info=final_info)
            infos["_final_info"] = mask.copy()
        return infos
