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

import itertools
import math
import time
from collections.abc import Callable

from hil.capture import SceneCamera
from hil.core.camera import profile_by_name
from hil.core.command import ActionMapping
from hil.core.controller import ControllerParams, Phase
from hil.core.geometry import relative_position
from hil.core.latency import Decision
from hil.core.schedule import CAMERA_FPS
from hil.core.search import SearchParams
from hil.core.tracking import body_to_world
from hil.detect.protocol import Detector
from hil.detect.registry import DEFAULT_DETECTOR, detector_name, load_detector
from hil.outputs import Digest
from hil.pipeline import Frame, Pipeline, StepResult
from hil.policy.baseline import BaselinePolicy
from hil.policy.protocol import Policy
from hil.results import LandingResult, is_fly_away
from hil.sim.loop_events import LoopEvents
from hil.sim.pipeline_timing import LoopSchedule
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


def _taken_frame(
    shots: dict[int, Frame], camera: SceneCamera, decision: Decision, captured: WorldState
) -> Frame:
    """The decision's frame: rendered at its capture already, or now from that state."""
    frame = shots.pop(decision.seq, None)
    if frame is None:
        frame = camera.capture_state(decision.seq, decision.capture_ns, captured)
    for old in [m for m in shots if m < decision.seq]:
        del shots[old]  # the pipeline never takes an older frame
    return frame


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
    schedule = LoopSchedule(scenario.pipeline, seed, scenario.timeout_ns)
    timeout_ns = scenario.timeout_ns
    frames = lost = rejected = 0
    excursion = _Excursion()
    # Frames rendered at their capture (all of them for on_camera), else when taken:
    # with a camera latency the pipeline takes a frame after the world flew on.
    shots: dict[int, Frame] = {}

    def capture(n: int, stamp: int, state: WorldState) -> None:
        assert on_camera is not None
        shots[n] = camera.capture_state(n, stamp, state)
        on_camera(shots[n], state)

    loop = LoopEvents(world, capture if on_camera is not None else None)
    for k in itertools.count():
        decision = schedule.decision(k)
        if decision is None:
            break
        # The world reaches the decision (a touchdown on the way ends the run before
        # the pipeline sees the frame), through the frame's capture.
        if not loop.run_to(decision.decided_ns):
            break
        captured = loop.take(decision.seq)
        frame = _taken_frame(shots, camera, decision, captured)
        result = pipeline.step(frame)
        digest.add_step(result)
        frames += 1
        lost += result.output.target_lost
        rejected += result.output.bbox_rejected
        loop.queue(decision.act_ns, result.output.flight, result.output.gimbal)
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
