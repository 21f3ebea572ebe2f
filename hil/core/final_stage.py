"""The final stages' command, below ``final_height_m``: match, correct, commit.

Below 1.1 m the controller flies continuous velocities, not the policy's branches:
the track's platform velocity plus a damped proportional-integral correction of the
offset, less the observed wind drift (`final_flight`). This module also reads what
a box measures there (`measured_offset`, `corner_box`: the far edges of a target
leaving a corner of the low view; `landing_offset`: what the committed descent's
box still shows) and decides each frame between descending,
climbing back and committing to the land flag (`final_stage`). `hil.core.controller`
calls it from its step.
"""

from __future__ import annotations

import math
from dataclasses import replace

from hil.core.camera import CameraProfile
from hil.core.command import HORIZONTAL_LIMIT_MPS, FlightControl, YawMode, dji_heading
from hil.core.controller_types import (
    ControllerInput,
    ControllerParams,
    ControllerState,
    Phase,
    Telemetry,
)
from hil.core.geometry import (
    BBox,
    complete_corner_box,
    far_edge_centre,
    pixel_offset_m,
    v_per_u,
)
from hil.core.tracking import (
    PlatformTrack,
    body_to_world,
    track_offset,
    track_velocity,
    track_velocity_now,
    world_to_body,
)

_NS = 1_000_000_000


def clip_speed(vec: tuple[float, float], limit: float) -> tuple[float, float]:
    """Scale ``vec`` down to at most ``limit`` in length, keeping its direction."""
    speed = math.hypot(vec[0], vec[1])
    if speed <= limit:
        return vec
    return (vec[0] * limit / speed, vec[1] * limit / speed)


def square_turn_deg(yaw_deg: float, pad_heading_deg: float) -> float:
    """The smallest turn (degrees, CCW positive) that puts the pad square to the camera.

    The helipad is square, so its heading matters modulo 90 degrees: the result is
    in [-45, 45).
    """
    return (pad_heading_deg - yaw_deg + 45.0) % 90.0 - 45.0


def square_to_pad(
    flight: FlightControl, track: PlatformTrack, tel: Telemetry, params: ControllerParams
) -> FlightControl:
    """Below ``square_height_m``, yaw the aircraft square to the helipad.

    The axis-aligned box of a square pad seen at 45 degrees is 1.41 times as wide
    as seen square, so it overfills the 44.8 degree vertical view below 1.03 m
    instead of 0.73 m (and the horizontal below 0.82 instead of 0.58): square, both
    axes measure 0.3 m lower and the blind descent on the track's prediction is
    shorter. The pad's heading is the platform's direction of travel (the track's
    velocity), so a slow or static platform, whose heading is not known, keeps the
    command as it is. Each frame commands an absolute heading (yaw ANGLE mode) at
    most ``square_step_deg`` from the heading now, as the search does.
    """
    if tel.height_m >= params.square_height_m:
        return flight
    # The line's slope, not the parabola's: with the parabola's noise
    # red-clay-wind landed 6/10 inside (seeds 1-10) against 7/10.
    vp = track_velocity(track, params.track_min_span_s)
    if vp is None or math.hypot(*vp) < params.square_min_speed_mps:
        return flight
    turn = square_turn_deg(tel.yaw_deg, math.degrees(math.atan2(vp[1], vp[0])))
    step = max(-params.square_step_deg, min(params.square_step_deg, turn))
    return replace(flight, yaw=dji_heading(tel.yaw_deg + step), yaw_mode=YawMode.ANGLE)


def final_flight(
    state: ControllerState,
    track: PlatformTrack,
    offset: tuple[float, float] | None,
    axes: tuple[bool, bool],
    tel: Telemetry,
    params: ControllerParams,
) -> tuple[FlightControl, tuple[float, float], bool]:
    """Final-stage horizontal command: match the platform, correct the offset (PID).

    Args:
        state: Controller state before this frame.
        track: The platform track, advanced to now.
        offset: Measured offset (world axes), or None to use the track's prediction.
        axes: Which body axes (forward, right) of ``offset`` were measured; the
            others are the track's prediction.
        tel: Telemetry now.
        params: Controller constants.

    Returns:
        The command (vertical 0), the new integral and whether the offset is within
        the alignment radius.
    """
    vp = track_velocity_now(track, params.track_min_span_s) or (0.0, 0.0)
    off = offset if offset is not None else track_offset(track, params.track_min_span_s)
    off = off or (0.0, 0.0)
    # Integrate measured offsets only: a prediction from the track would wind it up.
    # And only within the recovery radius: the integral is for what the wind leaves
    # (centimetres); an offset beyond it is a transient (a platform that stopped,
    # the climb back), and its integral would hold a steady lag for seconds after.
    measured = (
        offset is not None
        and state.phase != Phase.TRACKING
        and math.hypot(*off) <= params.final_recover_m
    )
    dt = max(0, track.t_ns - state.prev_t_ns) / _NS if measured else 0.0
    inc = off
    if not all(axes):  # only the measured body axis
        body = world_to_body(off, tel.yaw_deg)
        inc = body_to_world((body[0] * axes[0], body[1] * axes[1]), tel.yaw_deg)
    cap = params.final_integral_limit_mps / params.final_integral_per_s2
    acc = state.offset_integral_ms
    integral = (
        max(-cap, min(cap, acc[0] + inc[0] * dt)),
        max(-cap, min(cap, acc[1] + inc[1] * dt)),
    )
    k, ki, limit = params.final_gain_per_s, params.final_integral_per_s2, params.final_max_mps
    # Where the offset is heading: the relative velocity damps the correction.
    damp, own = params.final_damping_s, tel.velocity_mps
    # Ask for less of what the wind adds anyway (the observed drift).
    wx, wy = (params.drift_gain * d for d in state.drift.drift_mps)
    cx = k * (off[0] - damp * (own[0] - vp[0])) + ki * integral[0] - wx
    cy = k * (off[1] - damp * (own[1] - vp[1])) + ki * integral[1] - wy
    # The limit bounds the correction around the platform's velocity, so that a
    # platform faster than it can still be matched; DJI's limit bounds the sum.
    cx, cy = clip_speed((cx, cy), limit)
    vx, vy = clip_speed((vp[0] + cx, vp[1] + cy), HORIZONTAL_LIMIT_MPS)
    forward, right = world_to_body((vx, vy), tel.yaw_deg)
    aligned = math.hypot(off[0], off[1]) <= params.final_align_m
    return FlightControl(roll=forward, pitch=right), integral, aligned


def final_stage(
    state: ControllerState,
    phase: Phase,
    track: PlatformTrack,
    measured: tuple[float, float] | None,
    axes: tuple[bool, bool],
    tel: Telemetry,
    params: ControllerParams,
    cornered: bool = False,
) -> tuple[FlightControl, tuple[float, float], bool, Phase]:
    """The final stages' command, the new integral, whether it climbs back, the phase.

    The command carries the descent or the land flag; climbing back is
    `ControllerState.recovering`. ``cornered``: the offset was measured from a box
    cut at a corner of the image. ``phase`` is `Phase.LANDING` on the frame that
    reaches the land height; the phase returned stays `Phase.FINAL_DESCENT` when
    that frame climbs back instead: from the commit the aircraft flies the track's
    prediction (1.2 s from 0.6 m to touchdown), corrected only where a far edge
    shows it (`landing_offset`), and only far edges at both axes can abort it,
    above ``abort_height_m`` (`hil.core.controller`), so a frame that sees the
    platform leave the view is no frame to commit on.
    """
    flight, integral, aligned = final_flight(state, track, measured, axes, tel, params)
    far = measured is not None and math.hypot(*measured) > params.final_recover_m
    # Seen sliding out of a corner of the low view (a platform that stopped or
    # turned): climb back to where the box measures rather than chase it blind,
    # until the offset is back within the limit. Not for an offset that a moving
    # platform holds in view (a steady lag): that one is followed.
    recovering = (cornered and far) or (state.recovering and (far or measured is None))
    if recovering and phase == Phase.LANDING:
        phase = Phase.FINAL_DESCENT
    if recovering and tel.height_m < params.final_height_m:
        flight = replace(flight, vertical_throttle=params.final_descent_mps)
    elif phase == Phase.FINAL_DESCENT and aligned:
        # Without a measurement, waiting only ages the track's prediction.
        rate = params.final_descent_mps if all(axes) else params.final_blind_descent_mps
        flight = replace(flight, vertical_throttle=-rate)
    elif phase == Phase.LANDING:
        flight = committed_descent(flight, tel, params)
    return flight, integral, recovering, phase


def abortable(tel: Telemetry, params: ControllerParams) -> bool:
    """Whether a committed descent (`Phase.LANDING`) can still climb back here.

    Between ``land_height_m`` and ``abort_height_m`` the descent is committed (the
    track's prediction, the auto-landing's speed) but the land flag, which latches,
    is not sent yet: a platform seen leaving a corner of the view still aborts it.
    Reversing a 0.5 m/s descent takes the vertical loop about 0.15 m (its 0.3 s
    lag), so an abort from 0.3 m stops clear of the pad.
    """
    return params.abort_height_m < params.land_height_m and tel.height_m > params.abort_height_m


def committed_descent(
    flight: FlightControl, tel: Telemetry, params: ControllerParams
) -> FlightControl:
    """The committed descent's command: the land flag, or the same descent without it.

    Above ``abort_height_m`` the command descends at the auto-landing's speed, which
    is what the land flag flies, but does not latch.
    """
    if abortable(tel, params):
        return replace(flight, vertical_throttle=-params.final_blind_descent_mps)
    return replace(flight, land=True)


def measured_offset(
    body: tuple[float, float],
    axes: tuple[bool, bool],
    track: PlatformTrack,
    tel: Telemetry,
    params: ControllerParams,
) -> tuple[tuple[float, float] | None, tuple[bool, bool]]:
    """The offset this box measures (world axes), and along which body axes.

    An axis the box does not measure takes the track's prediction, so that the
    sighting moves the track only along the measured one (a point on the fitted
    line leaves the fit as it is). Without a prediction a partial box measures
    nothing.

    Args:
        body: ``(forward, right)`` from the box.
        axes: Which of them the box measures.
        track: The platform track, advanced to now.
        tel: Telemetry now.
        params: Controller constants.

    Returns:
        ``(offset, axes)``; ``(None, (False, False))`` when nothing is measured.
    """
    if not any(axes):
        return None, (False, False)
    if not all(axes):
        predicted = track_offset(track, params.track_min_span_s)
        if predicted is None:
            return None, (False, False)
        guess = world_to_body(predicted, tel.yaw_deg)
        body = (body[0] if axes[0] else guess[0], body[1] if axes[1] else guess[1])
    return body_to_world(body, tel.yaw_deg), axes


def corner_box(
    state: ControllerState,
    inputs: ControllerInput,
    profile: CameraProfile,
    params: ControllerParams,
    omega_deg: float,
) -> BBox | None:
    """A corner-cut box completed from the extent last measured, in the final stages only.

    Below the overfill height a platform that stops slides out of a corner of the
    view; its far edges still show it, while the track's prediction (its velocity
    lagging the stop) says it is still under the aircraft.
    """
    if state.phase not in (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT) or inputs.bbox is None:
        return None
    if state.extent_pxm is None or inputs.telemetry.height_m <= 0.0:
        return None
    extent = state.extent_pxm / inputs.telemetry.height_m
    return complete_corner_box(inputs.bbox, profile, params.edge_margin_px, omega_deg, extent)


def landing_offset(
    bbox: BBox,
    centre_row: float | None,
    omega_deg: float,
    extent_u_px: float,
    track: PlatformTrack,
    tel: Telemetry,
    profile: CameraProfile,
    params: ControllerParams,
) -> tuple[tuple[float, float] | None, tuple[bool, bool]]:
    """The offset (world axes) a committed descent's box still measures, and along which axes.

    Below the land height the pad overfills the view and the white H splits the
    red square: an axis cut at one border places the centre half the extent last
    measured whole from its far edge (`hil.core.geometry.far_edge_centre`), where
    that edge lies at least ``landing_edge_px`` from the border it is cut at (a
    sliver is no edge); an axis overfilled along v takes the mask's centre row;
    an uncut axis is read only where the box spans ``landing_whole_frac`` of the
    extent (a narrower one is a half of the H's split). Each axis so read is
    measured where it lies within ``landing_measure_m`` of the track's
    prediction (further off it is the split, or a platform leaving, which the
    abort reads); the others keep the prediction.
    """
    none: tuple[tuple[float, float] | None, tuple[bool, bool]] = (None, (False, False))
    if params.landing_measure_m <= 0.0:
        return none
    predicted = track_offset(track, params.track_min_span_s)
    if predicted is None:
        return none
    u, v = far_edge_centre(bbox, profile, params.edge_margin_px, omega_deg, extent_u_px)
    edge = params.landing_edge_px
    spans = (
        (bbox.xmin, bbox.xmax, profile.width, extent_u_px),
        (bbox.ymin, bbox.ymax, profile.height, extent_u_px * v_per_u(profile, omega_deg)),
    )
    keep = []
    for lo, hi, size, ext in spans:
        cut = (lo <= params.edge_margin_px, hi >= size - params.edge_margin_px)
        if cut == (False, False):
            keep.append(hi - lo >= params.landing_whole_frac * ext)
        elif cut == (True, False):  # cut at 0: the far edge is hi
            keep.append(hi >= edge)
        elif cut == (False, True):  # cut at the far border: the far edge is lo
            keep.append(lo <= size - edge)
        else:
            keep.append(False)
    u = u if keep[0] else None
    v = v if keep[1] else None
    if v is None and centre_row is not None:
        v = centre_row
    seen = pixel_offset_m((u, v), profile, tel.gimbal_pitch_deg, tel.height_m)
    guess = world_to_body(predicted, tel.yaw_deg)
    body = list(guess)
    axes = [False, False]
    for i in (0, 1):
        value = seen[i]
        if value is not None and abs(value - guess[i]) <= params.landing_measure_m:
            body[i], axes[i] = value, True
    if not any(axes):
        return none
    return body_to_world((body[0], body[1]), tel.yaw_deg), (axes[0], axes[1])
