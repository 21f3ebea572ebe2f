"""The landing controller's phases, as a pure step function.

Per processed frame (8 FPS) the controller turns the detector's bounding box into a
target estimate (paper eqs. 1-8), asks the policy for the four discrete branches,
maps them to virtual-stick velocities and points the gimbal at ω. Around that sit
the phases of the published code and our safe behaviour for a lost target:

``TRACKING``
    The policy flies. Below ``final_height_m`` (1.1 m) the network is no longer
    used and the controller goes to ``FINAL_PAUSE``.
``FINAL_PAUSE``
    Hold height for ``final_pause_s`` while centring over the target.
``FINAL_DESCENT``
    Descend slowly while centred; at ``land_height_m`` (0.6 m) set the land flag.
``LANDING``
    The land flag is set; the aircraft finishes the descent and stops on contact.
    Centring goes on while the target is seen; when it is not (it overfills the
    frame this low) the last horizontal command is kept, since stopping would let
    the moving platform slide away.
``LOST_HOVER`` / ``LOST_CLIMB``
    Target lost: hover (zero velocity) for ``lost_hover_s``, then climb at
    ``lost_climb_mps`` to widen the view, at most ``search_climb_m`` above the
    height where it was lost and never above ``search_ceiling_m``; then hover.
    The aircraft never moves horizontally without a detection.
``LANDED``
    Touchdown reported by telemetry; zero commands.

Everything here is pure: ``controller_step(state, inputs, params, act)`` returns the
new state and the outputs; the policy comes in as a function.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import IntEnum

from hil.core.camera import CameraProfile
from hil.core.command import (
    Action,
    ActionMapping,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    action_to_flight_control,
)
from hil.core.errors import BBoxError
from hil.core.geometry import (
    BBox,
    TargetEstimate,
    estimate_exact,
    estimate_linear,
    platform_speed,
    relative_position,
)
from hil.core.observation import observation

__all__ = [
    "ControllerInput",
    "ControllerOutput",
    "ControllerParams",
    "ControllerState",
    "Phase",
    "Telemetry",
    "controller_step",
    "initial_state",
]

_NS = 1_000_000_000


class Phase(IntEnum):
    """Controller phase; the values are ``hil_msgs/msg/FlightControl`` PHASE_* constants."""

    TRACKING = 0
    LOST_HOVER = 1
    LOST_CLIMB = 2
    FINAL_PAUSE = 3
    FINAL_DESCENT = 4
    LANDING = 5
    LANDED = 6


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Controller constants (the published code's where it has them).

    Attributes:
        mapping: Fixed velocities of the discrete branches.
        geometry: ``linear`` (the paper's eqs. 3-4) or ``exact`` (pinhole).
        final_height_m: Below this height the network is no longer used (1.1 m).
        land_height_m: The land flag is set at this height (0.6 m).
        final_pause_s: Pause at the start of the final stage.
        final_descent_mps: Descent speed of the final stage.
        final_align_m: Horizontal offset within which the final stage descends.
        final_deadband_m: Dead band of the final stage's centring.
        lost_hover_s: Hover this long after losing the target, before climbing.
        lost_climb_mps: Climb rate of the search.
        search_climb_m: Most the search climbs above the height of the loss.
        search_ceiling_m: Absolute ceiling of the search climb.
    """

    mapping: ActionMapping = ActionMapping()
    geometry: str = "linear"
    final_height_m: float = 1.1
    land_height_m: float = 0.6
    final_pause_s: float = 0.5
    final_descent_mps: float = 0.3
    final_align_m: float = 0.08
    final_deadband_m: float = 0.03
    lost_hover_s: float = 1.5
    lost_climb_mps: float = 0.5
    search_climb_m: float = 5.0
    search_ceiling_m: float = 30.0

    def __post_init__(self) -> None:
        if self.geometry not in ("linear", "exact"):
            raise ValueError(f"geometry={self.geometry!r}, expected 'linear' or 'exact'")


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What the aircraft reports at the frame's capture time.

    Attributes:
        height_m: Height of the camera above the platform surface.
        gimbal_pitch_deg: Gimbal pitch (DJI, -90 down).
        forward_speed_mps: Body-forward ground speed (Vd of eq. 8).
        landed: Touchdown happened.
    """

    height_m: float
    gimbal_pitch_deg: float
    forward_speed_mps: float = 0.0
    landed: bool = False


@dataclass(frozen=True, slots=True)
class ControllerInput:
    """One processed frame.

    Attributes:
        t_ns: Capture stamp of the frame (stream time).
        bbox: The detector's box, or None when nothing was found.
        telemetry: Aircraft state at capture.
    """

    t_ns: int
    bbox: BBox | None
    telemetry: Telemetry


@dataclass(frozen=True, slots=True)
class ControllerState:
    """What the controller remembers between frames."""

    phase: Phase = Phase.TRACKING
    phase_since_ns: int = 0
    lost_since_ns: int | None = None
    last_seen_height_m: float | None = None
    prev_d2_m: float | None = None
    prev_t_ns: int = 0
    last_flight: FlightControl = FlightControl()


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """The controller's decision for one frame.

    Attributes:
        flight: Virtual-stick command.
        gimbal: Gimbal command.
        estimate: Target estimate, or None when the target was not seen.
        action: The discrete branches that produced ``flight`` (None in phases
            that do not use them).
        phase: Phase after this frame.
        target_lost: The target was not seen on this frame (outside LANDING).
        bbox_rejected: The detector reported a box the geometry could not use.
    """

    flight: FlightControl
    gimbal: GimbalCommand
    estimate: TargetEstimate | None
    action: Action | None
    phase: Phase
    target_lost: bool
    bbox_rejected: bool = False


def initial_state(t_ns: int = 0) -> ControllerState:
    """The state before the first frame."""
    return ControllerState(phase_since_ns=t_ns, prev_t_ns=t_ns)


def _estimate(
    bbox: BBox, profile: CameraProfile, telemetry: Telemetry, params: ControllerParams
) -> TargetEstimate:
    model = estimate_exact if params.geometry == "exact" else estimate_linear
    return model(bbox, profile, telemetry.gimbal_pitch_deg, telemetry.height_m)


def _gimbal_towards(estimate: TargetEstimate) -> GimbalCommand:
    """Point the camera at ω so the target stays vertically centred."""
    return GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, min(0.0, max(-90.0, estimate.omega_deg - 90.0)))


def _centring(estimate: TargetEstimate, params: ControllerParams, descend: bool) -> Action:
    """Final-stage rule: centre over the target with the same discrete branches."""
    forward, right = relative_position(estimate)
    db = params.final_deadband_m

    def towards(offset: float, positive: int, negative: int) -> int:
        if offset > db:
            return positive
        if offset < -db:
            return negative
        return 0

    aligned = math.hypot(forward, right) <= params.final_align_m
    return Action(
        yaw=0,
        altitude=2 if (descend and aligned) else 0,
        forward=towards(forward, 1, 2),
        side=towards(right, 2, 1),
    )


def _phase_after_sighting(state: ControllerState, h_m: float, params: ControllerParams) -> Phase:
    """The phase to be in when the target is seen."""
    if state.phase in (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT, Phase.LANDING):
        return state.phase
    if h_m < params.final_height_m:
        return Phase.FINAL_PAUSE
    return Phase.TRACKING


def _lost(
    state: ControllerState, inputs: ControllerInput, params: ControllerParams
) -> tuple[ControllerState, ControllerOutput]:
    """Target not seen: hover, then a bounded climb; never move horizontally."""
    t = inputs.t_ns
    h = inputs.telemetry.height_m
    hold_gimbal = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, inputs.telemetry.gimbal_pitch_deg)
    if state.phase == Phase.LANDING:
        # Committed: keep the last horizontal command, the aircraft is touching down.
        out = ControllerOutput(state.last_flight, hold_gimbal, None, None, Phase.LANDING, False)
        return state, out
    lost_since = state.lost_since_ns if state.lost_since_ns is not None else t
    climbing = t - lost_since >= int(params.lost_hover_s * _NS)
    phase = Phase.LOST_CLIMB if climbing else Phase.LOST_HOVER
    # Never seen yet: the search is bounded relative to where it started.
    base = state.last_seen_height_m if state.last_seen_height_m is not None else h
    ceiling = min(base + params.search_climb_m, params.search_ceiling_m)
    vz = params.lost_climb_mps if (climbing and h < ceiling) else 0.0
    flight = FlightControl(vertical_throttle=vz)
    new_state = replace(
        state,
        phase=phase,
        phase_since_ns=state.phase_since_ns if phase == state.phase else t,
        lost_since_ns=lost_since,
        last_seen_height_m=base,
        prev_d2_m=None,
        last_flight=flight,
    )
    return new_state, ControllerOutput(flight, hold_gimbal, None, None, phase, True)


def controller_step(
    state: ControllerState,
    inputs: ControllerInput,
    params: ControllerParams,
    profile: CameraProfile,
    act: Callable[[Sequence[float]], Action],
) -> tuple[ControllerState, ControllerOutput]:
    """Advance the controller by one processed frame.

    Args:
        state: State after the previous frame.
        inputs: This frame's detection and telemetry.
        params: Controller constants.
        profile: Camera profile of the frame.
        act: The policy: observation -> action.

    Returns:
        ``(new_state, output)``.
    """
    t = inputs.t_ns
    tel = inputs.telemetry
    if tel.landed or state.phase == Phase.LANDED:
        out = ControllerOutput(
            FlightControl(),
            GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, tel.gimbal_pitch_deg),
            None,
            None,
            Phase.LANDED,
            False,
        )
        return replace(state, phase=Phase.LANDED, last_flight=out.flight), out

    rejected = False
    estimate: TargetEstimate | None = None
    if inputs.bbox is not None:
        try:
            estimate = _estimate(inputs.bbox, profile, tel, params)
        except BBoxError:
            rejected = True
    if estimate is None:
        new_state, out = _lost(state, inputs, params)
        return new_state, replace(out, bbox_rejected=rejected)

    if state.prev_d2_m is not None and t > state.prev_t_ns:
        vp = platform_speed(
            state.prev_d2_m, estimate.d2_m, (t - state.prev_t_ns) / _NS, tel.forward_speed_mps
        )
        estimate = replace(estimate, platform_speed_mps=vp)

    phase = _phase_after_sighting(state, tel.height_m, params)
    since = state.phase_since_ns if phase == state.phase else t
    if phase == Phase.FINAL_PAUSE and t - since >= int(params.final_pause_s * _NS):
        phase, since = Phase.FINAL_DESCENT, t
    if phase == Phase.FINAL_DESCENT and tel.height_m <= params.land_height_m:
        phase, since = Phase.LANDING, t

    action: Action
    if phase == Phase.TRACKING:
        action = act(observation(estimate))
        flight = action_to_flight_control(action, params.mapping)
    else:
        action = _centring(estimate, params, descend=phase == Phase.FINAL_DESCENT)
        flight = action_to_flight_control(action, params.mapping)
        if phase == Phase.FINAL_DESCENT:
            vz = -params.final_descent_mps if action.altitude == 2 else 0.0
            flight = replace(flight, vertical_throttle=vz)
        elif phase == Phase.FINAL_PAUSE:
            flight = replace(flight, vertical_throttle=0.0)
        else:  # LANDING
            flight = replace(flight, vertical_throttle=0.0, land=True)

    new_state = ControllerState(
        phase=phase,
        phase_since_ns=since,
        lost_since_ns=None,
        last_seen_height_m=tel.height_m,
        prev_d2_m=estimate.d2_m,
        prev_t_ns=t,
        last_flight=flight,
    )
    return new_state, ControllerOutput(
        flight, _gimbal_towards(estimate), estimate, action, phase, False
    )
