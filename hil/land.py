"""One closed-loop landing, in process, one thread, deterministic.

The loop (docs/architecture.md §1, §5): the simulated camera captures at 30 FPS;
every 125 ms the pipeline takes the newest frame, and its commands reach the
simulated DJI flight controller at that decision tick. In process only the frames
that the pipeline takes are rendered: a skipped frame would be rendered and dropped
unseen, so leaving it out changes no output and saves most of the rendering time.
Frames are made by the one capture path, `hil.capture.SceneCamera` (render, then the
JPEG round trip when the scenario sets a quality), so the in-process run and a run
over Zenoh see the same pixels. The frame timing is `hil.core.schedule`'s.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable

from hil.capture import SceneCamera
from hil.core.camera import profile_by_name
from hil.core.command import ActionMapping
from hil.core.controller import ControllerParams, Phase
from hil.core.geometry import relative_position
from hil.core.latency import Decision, next_decision
from hil.core.schedule import CAMERA_FPS, decision_period_ns, frame_stamp_ns
from hil.core.search import SearchParams
from hil.core.tracking import body_to_world
from hil.detect.protocol import Detector
from hil.detect.registry import DEFAULT_DETECTOR, detector_name, load_detector
from hil.outputs import Digest
from hil.pipeline import Frame, Pipeline, StepResult
from hil.policy.baseline import BaselinePolicy
from hil.policy.protocol import Policy
from hil.results import LandingResult, is_fly_away
from hil.sim.pipeline_timing import PipelineTimings
from hil.sim.scenario import Scenario
from hil.sim.world import World, WorldState

__all__ = [
    "controller_params",
    "run_landing",
]


def controller_params(scenario: Scenario, geometry: str = "linear") -> ControllerParams:
    """The controller constants for a scenario.

    Its commanded speed, and an acquisition search that gives up (hovers) at the
    scenario's timeout at the latest.
    """
    return ControllerParams(
        mapping=ActionMapping(horizontal_mps=scenario.uav.speed_mps),
        geometry=geometry,
        search=SearchParams(limit_s=scenario.timeout_s),
    )


def _distance(state: WorldState) -> float:
    """Horizontal aircraft-platform distance in a world state (truth), m."""
    return math.hypot(state.uav.x - state.platform.x, state.uav.y - state.platform.y)


class _Excursion:
    """The fly-away figures of a run, from the simulator's truth at each processed frame.

    Observing changes nothing in the run: it reads the states and the step only.
    """

    def __init__(self) -> None:
        self.first_seen_ns: int | None = None
        self.first_distance_m = math.nan
        self.max_distance_m = math.nan
        self.estimate_error_m = math.nan

    def observe(self, step: StepResult, captured: WorldState, now: WorldState) -> None:
        """Add one processed frame: its step, the world at capture and at the decision."""
        if self.first_seen_ns is None and step.detection.found:
            self.first_seen_ns = now.t_ns
            self.first_distance_m = self.max_distance_m = _distance(now)
        if self.first_seen_ns is not None:
            self.end(now)
        estimate = step.output.estimate
        if estimate is not None:
            # Where the estimate put the target on the ground, from the aircraft at
            # capture, against where the platform truly was then.
            dx, dy = body_to_world(relative_position(estimate), captured.uav.yaw_deg)
            self.estimate_error_m = math.hypot(
                captured.uav.x + dx - captured.platform.x, captured.uav.y + dy - captured.platform.y
            )

    def end(self, state: WorldState) -> None:
        """Take the last state (the touchdown's or the timeout's) into the excursion."""
        if self.first_seen_ns is not None:
            self.max_distance_m = max(self.max_distance_m, _distance(state))


class _Events:
    """The world's stops in time order: camera captures, then commands acting.

    The world stops at every 30 FPS camera stamp (rendered or not, so that
    recording all frames changes nothing in the run) and at each command's act
    time; at one instant a capture comes before a command acting, so a frame never
    shows a command decided from it. Queued commands act in their order.
    """

    def __init__(
        self,
        world: World,
        camera: SceneCamera,
        on_camera: Callable[[Frame, WorldState], None] | None,
    ) -> None:
        self.world = world
        self.camera = camera
        self.on_camera = on_camera
        self.next_frame = 0
        self.acts: deque[tuple[int, StepResult]] = deque()
        #: The world at each camera stamp not yet past (and the frame, when rendered
        #: already): a frame is rendered when the pipeline takes it, which with a
        #: camera latency is after the world has flown on.
        self.captured: dict[int, tuple[WorldState, Frame | None]] = {}

    def frame(self, n: int) -> tuple[Frame, WorldState]:
        """Camera frame ``n`` (captured already) and the world at its capture.

        Forgets the frames up to ``n``: the pipeline never takes an older one.
        """
        state, shot = self.captured[n]
        if shot is None:
            shot = self.camera.capture_state(n, frame_stamp_ns(n, CAMERA_FPS), state)
        for old in [m for m in self.captured if m <= n]:
            del self.captured[old]
        return shot, state

    def queue(self, act_ns: int, result: StepResult) -> None:
        """A decided command, acting at ``act_ns`` (no earlier than the last queued)."""
        self.acts.append((act_ns, result))

    def run_to(self, t_ns: int, *, acts: bool = False, until_acts_done: bool = False) -> bool:
        """Advance the world to ``t_ns`` through the captures and acts before it.

        Args:
            t_ns: Where to stop.
            acts: Commands acting at ``t_ns`` itself act too.
            until_acts_done: Stop at the last queued command's act instead (the end
                of a run, ``t_ns`` its timeout).

        Returns:
            False when the aircraft touched down on the way.
        """
        world = self.world
        while True:
            stamp = frame_stamp_ns(self.next_frame, CAMERA_FPS)
            act = self.acts[0][0] if self.acts else None
            if until_acts_done and act is None:
                return True
            if stamp <= t_ns and (act is None or stamp <= act):
                world.advance_to(stamp)
                if world.touchdown is not None:
                    return False
                n, self.next_frame = self.next_frame, self.next_frame + 1
                state, frame = world.state, None
                if self.on_camera is not None:
                    frame = self.camera.capture_state(n, stamp, state)
                    self.on_camera(frame, state)
                self.captured[n] = (state, frame)
            elif act is not None and (act < t_ns or (acts and act == t_ns)):
                world.advance_to(act)
                if world.touchdown is not None:
                    return False
                result = self.acts.popleft()[1]
                world.set_flight_command(result.output.flight)
                world.set_gimbal_command(result.output.gimbal)
            else:
                world.advance_to(t_ns)
                return world.touchdown is None


def run_landing(
    scenario: Scenario,
    seed: int | None = None,
    policy: Policy | None = None,
    *,
    geometry: str = "linear",
    detector: Detector | None = None,
    on_step: Callable[[StepResult, World], None] | None = None,
    on_frame: Callable[[Frame, WorldState, StepResult, int, int], None] | None = None,
    on_camera: Callable[[Frame, WorldState], None] | None = None,
) -> LandingResult:
    """Fly one closed-loop landing.

    Args:
        scenario: The scenario.
        seed: Overrides the scenario's seed.
        policy: The policy in the slot (default: the baseline controller).
        geometry: ``linear`` (the paper's) or ``exact``.
        detector: The detector (default: `hil.detect.registry.DEFAULT_DETECTOR`, fused).
        on_step: Called after each processed frame with the world now (for plots).
        on_frame: Called after each processed frame with the frame, the world at
            its capture, the step, the instant its command was decided and the
            instant it acts on the aircraft (for recording; equal without
            ``[pipeline]`` latencies).
        on_camera: Called with every 30 FPS camera frame and the world at its
            capture, processed or not; giving it renders every frame (for
            recording the whole camera stream).

    Returns:
        The result, with the output digest.
    """
    wall0 = time.perf_counter()
    seed = scenario.seed if seed is None else seed
    policy = policy if policy is not None else BaselinePolicy()
    profile = profile_by_name(scenario.camera_profile)
    world = World(scenario, seed, camera_fps=CAMERA_FPS)
    camera = SceneCamera(profile, scenario.render, seed)
    detector = detector if detector is not None else load_detector(DEFAULT_DETECTOR)
    pipeline = Pipeline(
        detector,
        policy,
        controller_params(scenario, geometry),
        profile,
    )
    digest = Digest()
    timings = PipelineTimings(scenario.pipeline, seed)
    period = decision_period_ns(scenario.pipeline.processed_fps)
    timeout_ns = scenario.timeout_ns
    frames = lost = rejected = 0
    excursion = _Excursion()
    loop = _Events(world, camera, on_camera)
    decision: Decision | None = None
    while True:
        decision = next_decision(decision, timings, CAMERA_FPS, period, timeout_ns)
        if decision is None:
            break
        # The world reaches the decision (a touchdown on the way ends the run before
        # the pipeline sees the frame), through the frame's capture.
        if not loop.run_to(decision.decided_ns):
            break
        frame, captured = loop.frame(decision.seq)
        result = pipeline.step(frame)
        digest.add_step(result)
        frames += 1
        lost += result.output.target_lost
        rejected += result.output.bbox_rejected
        loop.queue(decision.act_ns, result)
        flying = loop.run_to(decision.decided_ns, acts=True)
        excursion.observe(result, captured, world.state)
        if on_step is not None:
            on_step(result, world)
        if on_frame is not None:
            on_frame(frame, captured, result, decision.decided_ns, decision.act_ns)
        if not flying:
            break
    if world.touchdown is None:
        # The commands still on their way act until the timeout.
        loop.run_to(max(timeout_ns, world.t_ns), acts=True, until_acts_done=True)

    touchdown = world.touchdown
    phase = pipeline.state.phase if touchdown is None else Phase.LANDED
    end_state = world.state
    excursion.end(end_state)
    seen_ns = excursion.first_seen_ns
    return LandingResult(
        scenario=scenario.name,
        seed=seed,
        policy=policy.name,
        geometry=geometry,
        landed=touchdown is not None,
        inside_target=bool(touchdown and touchdown.inside_target),
        on_platform=bool(touchdown and touchdown.on_platform),
        deviation_m=touchdown.deviation_m if touchdown else math.nan,
        dx_m=touchdown.dx if touchdown else math.nan,
        dy_m=touchdown.dy if touchdown else math.nan,
        time_s=(touchdown.t_ns if touchdown else world.t_ns) / 1e9,
        frames_processed=frames,
        target_lost_frames=lost,
        bbox_rejected=rejected,
        final_phase=phase.name,
        digest=digest.hexdigest(),
        wall_s=time.perf_counter() - wall0,
        detector=detector_name(detector),
        first_seen_s=math.nan if seen_ns is None else seen_ns / 1e9,
        first_seen_distance_m=excursion.first_distance_m,
        excursion_m=excursion.max_distance_m,
        fly_away=is_fly_away(excursion.max_distance_m, excursion.first_distance_m),
        end_distance_m=_distance(end_state),
        estimate_error_m=excursion.estimate_error_m,
    )
