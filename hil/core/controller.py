"""The landing controller's phases, as a pure step function.

Per processed frame (8 FPS) the controller turns the detector's bounding box into a
target estimate (paper eqs. 1-8), asks the policy for the four discrete branches,
maps them to virtual-stick velocities and points the gimbal at ω. Around that sit
the phases of the published code and our safe behaviour for a lost target:

``TRACKING``
    The policy flies. For a policy that declares ``feed_forward`` (the baseline)
    the track's platform velocity is added to its branches and it descends only
    while the relative velocity is small (`_feed_forward`). Below
    ``final_height_m`` (1.1 m) the network is no longer used and the controller
    goes to ``FINAL_PAUSE``.
``FINAL_PAUSE``
    Hold height for ``final_pause_s`` while centring over the target.
``FINAL_DESCENT``
    Descend slowly while centred; at ``land_height_m`` (0.6 m) commit to touchdown.
``LANDING``
    Committed: the descent flies the track's prediction at the auto-landing's
    speed and the land flag is sent below ``abort_height_m`` (0.3 m); above it a
    box whose far edges place the platform over ``final_recover_m`` away (both
    axes, as at a corner) aborts back to ``FINAL_DESCENT``, climbing towards it.
    Each body axis whose far edge (or the mask's centre row) the box still shows
    within ``landing_measure_m`` of the prediction corrects the command, before
    and after the flag (`hil.core.final_stage.landing_offset`). The aircraft
    stops on contact.

In the final stages (below 1.1 m) the controller flies continuous velocities, not
the branches: it matches the platform's velocity (`hil.core.tracking`: own
odometry plus sightings, a least-squares eq. 8 in two axes) and adds a
proportional-integral-derivative correction of the offset: the derivative term damps
the speed relative to the platform that the network hands over (it flies ±v
branches, so the aircraft arrives moving), and the integral, fed only by measured
offsets (never by the track's predictions, which would wind it up), takes out what
the wind leaves of the flight controller's velocity tracking. A moving platform slides
away from an aircraft that merely stops, and a discrete ±v command cannot hold a
platform moving at a speed in between. The command is also lowered by the drift that
the wind adds to DJI's velocity tracking, which a telemetry observer
(`hil.core.drift`) has measured since the first frame.

A box cut by one image border is completed from the other axis's extent (the
target is square, `hil.core.geometry.complete_cut_box`), so its centre is not
pulled towards the image centre. When no completion is possible (the target
overfills the frame along an axis, below 0.73-1.03 m by the helipad's heading,
or a corner is cut), the body axis whose image axis touches no border is still
measured (right from u while the target overfills along v) and the other is
predicted from the track; a box overfilled along v alone whose detector measured
the centre's row from its colour mask (`ControllerInput.centre_row`: the side
corners of the square) is measured on both axes at that row
(`hil.core.geometry.complete_overfilled_box`); with neither the whole offset is
predicted. In the final stages a box cut at a corner is completed from the
target's extent last measured whole (`ControllerState.extent_pxm`), and an offset
measured so over ``final_recover_m`` climbs back towards ``final_height_m`` until it is
within it again (`ControllerState.recovering`): the platform is leaving the low view;
such a frame at the land height sets no land flag. The final stages' command is
`hil.core.final_stage`.
Without a measurement of both axes the final descent runs at the
auto-landing's speed: waiting only ages the prediction.

``LOST_HOVER`` / ``SEARCH`` / ``LOST_CLIMB``
    Target not seen yet, or lost: hover (zero velocity) for ``lost_hover_s`` (the
    re-acquire window), then the acquisition search (`hil.core.search`; below
    its floor, 3 m, it first climbs there, ``LOST_CLIMB``): sweeps
    on the spot through a full turn at each of the search's gimbal pitches
    (``SEARCH``), then a climb step (``LOST_CLIMB``), at most ``search_climb_m``
    above the height where the target was last seen (or where the search began)
    and never above ``search_ceiling_m``; after the search's time limit, hover
    (``LOST_HOVER``). The aircraft never moves horizontally without a detection,
    and any sighting ends the search.
``LANDED``
    Touchdown reported by telemetry; zero commands.

Everything here is pure: ``controller_step(state, inputs, params, act)`` returns the
new state and the outputs; the policy comes in as a function.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

from hil.core.camera import CameraProfile
from hil.core.command import (
    HORIZONTAL_LIMIT_MPS,
    Action,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    action_to_flight_control,
)
from hil.core.controller_types import (
    ControllerInput,
    ControllerOutput,
    ControllerParams,
    ControllerState,
    Phase,
    Telemetry,
    initial_state,
)
from hil.core.drift import drift_update
from hil.core.errors import BBoxError
from hil.core.final_stage import (
    abortable,
    clip_speed,
    committed_descent,
    corner_box,
    final_flight,
    final_stage,
    landing_offset,
    measured_offset,
    square_to_pad,
)
from hil.core.geometry import (
    BBox,
    TargetEstimate,
    complete_cut_box,
    complete_overfilled_box,
    estimate_exact,
    estimate_linear,
    far_edge_centre,
    pixel_offset_m,
    platform_speed,
    relative_position,
    target_extent_px,
    uncut_axes,
)
from hil.core.observation import extended_observation, observation
from hil.core.search import SearchStage, search_begin, search_step
from hil.core.tracking import (
    PlatformTrack,
    body_to_world,
    track_add_sighting,
    track_advance,
    track_velocity,
    world_to_body,
)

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


def _estimate(
    bbox: BBox, profile: CameraProfile, telemetry: Telemetry, params: ControllerParams
) -> TargetEstimate:
    model = estimate_exact if params.geometry == "exact" else estimate_linear
    return model(bbox, profile, telemetry.gimbal_pitch_deg, telemetry.height_m)


def _gimbal_towards(estimate: TargetEstimate) -> GimbalCommand:
    """Point the camera at ω so the target stays vertically centred."""
    return GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, min(0.0, max(-90.0, estimate.omega_deg - 90.0)))


def _feed_forward(
    flight: FlightControl,
    offset: tuple[float, float],
    track: PlatformTrack,
    tel: Telemetry,
    params: ControllerParams,
) -> FlightControl:
    """TRACKING with the platform's velocity fed forward (``tracking_feed_forward``).

    The policy's branches become a correction around the track's platform velocity
    (eq. 8's estimate, least-squares over the track's window: a filtered one), so a
    platform faster than the branches' ±v is caught instead of chased. A branch
    keeps its direction; its speed falls with the offset along its axis
    (``feed_forward_gain_per_s``, at least ``feed_forward_min_mps``, at most the
    branch's): ±v around a velocity already matched would only swing across the
    dead band. The altitude branch may descend only while the aircraft moves with
    the platform: a descent begun while it still closes in reaches the final-stage
    height off the target. The feed-forward fades in with the platform's estimated
    speed over ``feed_forward_fade_mps``: a slow platform is caught by the branches
    alone, and the estimate's lag (a platform that stops) and noise cost a slow
    one's landings centimetres. Below the fade, and before the track has a
    velocity, the command is the policy's.

    Args:
        flight: The policy's command (`action_to_flight_control`).
        offset: The target's ``(forward, right)`` offset from this frame's box.
        track: The platform track, with this frame's sighting.
        tel: Telemetry now.
        params: Controller constants.

    Returns:
        The command, its horizontal speed within DJI's limit.
    """
    vp = track_velocity(track, params.track_min_span_s)
    lo, hi = params.feed_forward_fade_mps
    w = 0.0 if vp is None else min(1.0, max(0.0, (math.hypot(*vp) - lo) / (hi - lo)))
    if vp is None or w == 0.0:
        return flight
    v = params.mapping.horizontal_mps
    gain, floor = params.feed_forward_gain_per_s, params.feed_forward_min_mps
    fwd, right = (
        math.copysign((1.0 - w) * v + w * min(v, max(floor, gain * abs(off))), cmd) if cmd else 0.0
        for cmd, off in ((flight.roll, offset[0]), (flight.pitch, offset[1]))
    )
    platform = world_to_body(vp, tel.yaw_deg)
    roll, pitch = clip_speed((w * platform[0] + fwd, w * platform[1] + right), HORIZONTAL_LIMIT_MPS)
    vertical = flight.vertical_throttle
    own = tel.velocity_mps
    relative = math.hypot(own[0] - vp[0], own[1] - vp[1])
    if vertical < 0.0 and relative > params.descent_max_relative_mps:
        vertical = 0.0
    return replace(flight, roll=roll, pitch=pitch, vertical_throttle=vertical)


def _policy_input(
    estimate: TargetEstimate,
    track: PlatformTrack,
    tel: Telemetry,
    previous: Action | None,
    params: ControllerParams,
) -> tuple[float, ...]:
    """The observation vector the policy reads (``params.observation``)."""
    if params.observation == "paper":
        return observation(estimate)
    vp = track_velocity(track, params.track_min_span_s)
    body = world_to_body(vp, tel.yaw_deg) if vp is not None else None
    return extended_observation(estimate, body, previous)


def _phase_after_sighting(state: ControllerState, h_m: float, params: ControllerParams) -> Phase:
    """The phase to be in when the target is seen."""
    if state.phase in (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT):
        return state.phase
    if h_m < params.final_height_m:
        return Phase.FINAL_PAUSE
    return Phase.TRACKING


def _landing(
    state: ControllerState,
    inputs: ControllerInput,
    profile: CameraProfile,
    params: ControllerParams,
) -> tuple[ControllerState, ControllerOutput]:
    """Committed to touchdown: fly the track's prediction, corrected where the box still shows.

    Below the land height the target overfills the frame and the white H splits
    the red square, so a box there measures only what its far edges (or the
    mask's centre row) place within ``landing_measure_m`` of the prediction.
    """
    tel = inputs.telemetry
    track = track_advance(state.track, inputs.t_ns, tel.velocity_mps)
    # The reading corrects the command only: added to the track, one axis's point
    # an eighth of a second after the last swung the fit's velocity by up to
    # 1.2 m/s (glare-gusts-circle seed 7, 27 -> 64 cm).
    measured, axes = _landing_measurement(state, inputs, track, profile, params)
    flight, integral, _ = final_flight(state, track, measured, axes, tel, params)
    flight = committed_descent(flight, tel, params)
    hold_gimbal = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, tel.gimbal_pitch_deg)
    out = ControllerOutput(flight, hold_gimbal, None, None, Phase.LANDING, False)
    new_state = replace(
        state, prev_t_ns=inputs.t_ns, track=track, offset_integral_ms=integral, last_flight=flight
    )
    return new_state, out


def _landing_measurement(
    state: ControllerState,
    inputs: ControllerInput,
    track: PlatformTrack,
    profile: CameraProfile,
    params: ControllerParams,
) -> tuple[tuple[float, float] | None, tuple[bool, bool]]:
    """What a committed descent's box still measures (`hil.core.final_stage.landing_offset`)."""
    tel = inputs.telemetry
    if inputs.bbox is None or state.extent_pxm is None or tel.height_m <= 0.0:
        return None, (False, False)
    try:
        omega = _estimate(inputs.bbox, profile, tel, params).omega_deg
    except BBoxError:
        return None, (False, False)
    extent = state.extent_pxm / tel.height_m
    return landing_offset(
        inputs.bbox, inputs.centre_row, omega, extent, track, tel, profile, params
    )


def _far_edges(
    state: ControllerState,
    inputs: ControllerInput,
    profile: CameraProfile,
    params: ControllerParams,
) -> tuple[tuple[float, float], tuple[bool, bool]] | None:
    """The ``(forward, right)`` offset the box's far edges show, and its known axes.

    Read from the edges inside the image and the extent last measured whole
    (`hil.core.geometry.far_edge_centre`), for the low view where the box is cut
    and its completed centre may lie outside the image. None without a box or an
    extent, or where an axis is overfilled.
    """
    tel = inputs.telemetry
    if inputs.bbox is None or state.extent_pxm is None or tel.height_m <= 0.0:
        return None
    try:
        omega = _estimate(inputs.bbox, profile, tel, params).omega_deg
    except BBoxError:
        return None
    centre = far_edge_centre(
        inputs.bbox, profile, params.edge_margin_px, omega, state.extent_pxm / tel.height_m
    )
    # Both axes, as at a corner: a box overfilled along one axis and cut at one
    # side of the other is, this low, as often the white H's split of the red
    # square (a false 0.35 m at 0.36 m in glare-beside-turns seed 3's trace).
    forward, right = pixel_offset_m(centre, profile, tel.gimbal_pitch_deg, tel.height_m)
    if forward is None or right is None:
        return None
    return (forward, right), (True, True)


def _aborts(
    state: ControllerState,
    inputs: ControllerInput,
    profile: CameraProfile,
    params: ControllerParams,
) -> bool:
    """Whether this frame aborts a committed descent above ``abort_height_m``.

    A box whose far edges place the platform over ``final_recover_m`` away (it
    stopped or turned and is leaving the low view by an edge or a corner) aborts;
    the final stage then climbs back towards it (`ControllerState.recovering`).
    """
    if not abortable(inputs.telemetry, params):
        return False
    seen = _far_edges(state, inputs, profile, params)
    return seen is not None and math.hypot(*seen[0]) > params.final_recover_m


_SEARCH_PHASES = {
    SearchStage.SWEEP: Phase.SEARCH,
    SearchStage.CLIMB: Phase.LOST_CLIMB,
    SearchStage.GAVE_UP: Phase.LOST_HOVER,
}


def _lost(
    state: ControllerState, inputs: ControllerInput, params: ControllerParams
) -> tuple[ControllerState, ControllerOutput]:
    """Target not seen: hover for the re-acquire window, then search; never move sideways."""
    t = inputs.t_ns
    tel = inputs.telemetry
    lost_since = state.lost_since_ns if state.lost_since_ns is not None else t
    # Never seen yet: the search is bounded relative to where it started.
    base = state.last_seen_height_m if state.last_seen_height_m is not None else tel.height_m
    search = state.search
    # Without frames (inputs.camera False) the search would turn blind: it waits.
    if inputs.camera and search is None and t - lost_since >= round(params.lost_hover_s * _NS):
        ceiling = min(base + params.search_climb_m, params.search_ceiling_m)
        # Turn towards the side the target was last seen on.
        direction = -1 if (state.last_theta_deg or 0.0) < 0.0 else 1
        search = search_begin(
            t, tel.yaw_deg, direction, ceiling, tel.height_m, params.search.floor_m
        )
    if search is None or not inputs.camera:
        phase = Phase.LOST_HOVER
        flight = FlightControl()
        gimbal = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, tel.gimbal_pitch_deg)
    else:
        search, flight, gimbal = search_step(search, t, tel.height_m, tel.yaw_deg, params.search)
        phase = _SEARCH_PHASES[search.stage]
    new_state = replace(
        state,
        phase=phase,
        phase_since_ns=state.phase_since_ns if phase == state.phase else t,
        lost_since_ns=lost_since,
        last_seen_height_m=base,
        prev_d2_m=None,
        prev_t_ns=t,
        offset_integral_ms=(0.0, 0.0),
        track=track_advance(state.track, t, tel.velocity_mps),
        last_flight=flight,
        search=search,
    )
    return new_state, ControllerOutput(flight, gimbal, None, None, phase, True)


def _read_box(
    state: ControllerState,
    inputs: ControllerInput,
    profile: CameraProfile,
    params: ControllerParams,
) -> tuple[TargetEstimate | None, tuple[bool, bool], float | None, bool, bool]:
    """This frame's box as an estimate, completed where it is cut.

    Returns:
        ``(estimate, axes, extent_pxm, cornered, rejected)``: the estimate (None
        without a usable box), the body axes it measures, the target's extent
        (`ControllerState.extent_pxm`), whether it was completed at a corner, and
        whether the geometry refused the box.
    """
    tel = inputs.telemetry
    rejected = False
    estimate: TargetEstimate | None = None
    # A box cut by the image border is completed; one whose centre cannot be known
    # still steers the policy and the gimbal, but measures only the body axis
    # (forward from v, right from u) along which it touches no border, if any.
    axes = (False, False)
    extent_pxm = state.extent_pxm
    cornered = False
    if inputs.bbox is not None:
        try:
            estimate = _estimate(inputs.bbox, profile, tel, params)
            whole = complete_cut_box(
                inputs.bbox, profile, params.edge_margin_px, estimate.omega_deg
            )
            if whole is not None:
                axes = (True, True)
                if whole != inputs.bbox:
                    estimate = _estimate(whole, profile, tel, params)
            elif (
                over := complete_overfilled_box(
                    inputs.bbox,
                    profile,
                    params.edge_margin_px,
                    estimate.omega_deg,
                    inputs.centre_row,
                )
            ) is not None:
                # Overfilled along v: the mask's side corners measure its centre row.
                axes = (True, True)
                estimate = _estimate(over, profile, tel, params)
            else:
                u_uncut, v_uncut = uncut_axes(inputs.bbox, profile, params.edge_margin_px)
                axes = (v_uncut, u_uncut)
                corner = corner_box(state, inputs, profile, params, estimate.omega_deg)
                if corner is not None and not any(axes):
                    axes, cornered = (True, True), True
                    estimate = _estimate(corner, profile, tel, params)
            extent = target_extent_px(
                inputs.bbox, profile, params.edge_margin_px, estimate.omega_deg
            )
            if extent is not None:
                extent_pxm = extent * tel.height_m
        except BBoxError:
            rejected = True
    return estimate, axes, extent_pxm, cornered, rejected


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

    # The command in force since the last frame against the velocity flown now.
    last = state.last_flight
    drift = drift_update(
        state.drift,
        t,
        body_to_world((last.roll, last.pitch), tel.yaw_deg),
        tel.velocity_mps,
        params.drift_lag_s,
        params.drift_filter_s,
    )
    state = replace(state, drift=drift)
    if state.phase == Phase.LANDING:
        if not _aborts(state, inputs, profile, params):
            return _landing(state, inputs, profile, params)
        # Seen leaving before the land flag: the final stage climbs back.
        state = replace(state, phase=Phase.FINAL_DESCENT, recovering=True)

    estimate, axes, extent_pxm, cornered, rejected = _read_box(state, inputs, profile, params)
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

    track = track_advance(state.track, t, tel.velocity_mps)
    body_offset = relative_position(estimate)
    measured, axes = measured_offset(body_offset, axes, track, tel, params)
    if measured is None and state.recovering:
        # Climbing back with no box inside the image: fly towards the far edges.
        seen = _far_edges(state, inputs, profile, params)
        if seen is not None:
            measured, axes = measured_offset(seen[0], seen[1], track, tel, params)
    if measured is not None:
        track = track_add_sighting(track, measured, params.track_window_s)
    action: Action | None
    integral = (0.0, 0.0)
    recovering = False
    if phase == Phase.TRACKING:
        action = act(_policy_input(estimate, track, tel, state.last_action, params))
        flight = action_to_flight_control(action, params.mapping)
        if params.tracking_feed_forward:
            flight = _feed_forward(flight, body_offset, track, tel, params)
        if flight.yaw == 0.0:  # the policy's own turn wins
            flight = square_to_pad(flight, track, tel, params)
    else:
        action = None
        flight, integral, recovering, phase = final_stage(
            state, phase, track, measured, axes, tel, params, cornered
        )
        flight = square_to_pad(flight, track, tel, params)
        since = state.phase_since_ns if phase == state.phase else since

    new_state = ControllerState(
        phase=phase,
        phase_since_ns=since,
        lost_since_ns=None,
        last_seen_height_m=tel.height_m,
        prev_d2_m=estimate.d2_m,
        prev_t_ns=t,
        track=track,
        offset_integral_ms=integral,
        drift=drift,
        last_flight=flight,
        last_action=action,
        last_theta_deg=estimate.theta_deg,
        extent_pxm=extent_pxm,
        recovering=recovering,
    )
    return new_state, ControllerOutput(
        flight, _gimbal_towards(estimate), estimate, action, phase, False
    )
