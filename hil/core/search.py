"""The acquisition search: find a target that is not in view, without flying blind.

When the target has not been seen yet, or has been out of view for longer than the
re-acquire window, the controller searches (docs/decisions.md has the numbers and
why):

1. **Sweep.** Turn on the spot through a full turn with the gimbal at a search
   pitch. Each processed frame commands an absolute heading (DJI yaw ANGLE mode)
   ``yaw_step_deg`` past the heading the frame was captured at, so the aircraft
   can never turn more than that between two processed frames, however late the
   next frame comes: with the Mavic Air's 72.5° HFOV a 20° step keeps a target in
   at least three consecutive frames. The turn goes towards the side the target
   was last seen on (right when it was never seen).
2. **Next pitch.** After a full turn, sweep again at the next of ``pitches_deg``:
   a middle band first (where a handover usually leaves the target), then close
   in below the aircraft, then far out.
   A search that begins below ``floor_m`` climbs there first (step 3's climb):
   a target lost in the last metres (a platform that stopped or turned under a
   low aircraft) is out of a view that small, and from the floor a sweep covers
   the ground the platform can have driven to meanwhile.
3. **Climb a step.** After every pitch, climb ``climb_step_m`` (a wider view) and
   sweep again, never above ``ceiling_m``. The climb commands the step's top as an
   absolute altitude (DJI vertical POSITION mode), so the aircraft's own loop stops
   there, however late the frames come. At the ceiling the sweeps go on.
4. **Give up.** After ``limit_s`` of searching the aircraft hovers where it is: the
   operator takes over. `hil.land` sets the limit to the scenario's timeout.

The aircraft never moves horizontally while searching. A sighting ends the search
at once (the controller goes back to the approach, `hil.core.controller`).
Everything here is pure: `search_step` maps the search state, the frame's stamp and
telemetry to the new state and the command.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

from hil.core.command import (
    FlightControl,
    GimbalCommand,
    GimbalMode,
    VerticalMode,
    YawMode,
    dji_heading,
    wrap_deg,
)

__all__ = [
    "SearchParams",
    "SearchStage",
    "SearchState",
    "dji_heading",
    "search_begin",
    "search_step",
    "wrap_deg",
]

_NS = 1_000_000_000
#: A climb step ends this close below its top.
_CLIMB_DONE_M = 0.1


@dataclass(frozen=True, slots=True)
class SearchParams:
    """The search's bounds.

    Attributes:
        yaw_step_deg: Largest turn between two processed frames (degrees), in (0, 60].
        pitches_deg: Gimbal pitches of the sweeps at one height (DJI, -90 down).
        climb_step_m: Climb between two rounds of sweeps.
        sweep_deg: How far one sweep turns (a full turn).
        limit_s: Longest search; then hover.
        floor_m: A search that begins below this height climbs to it before its
            first sweep (one climb step: at 1.2 m a -45 degree sweep sees the
            ground 0.5-2.9 m out, at 3 m 1.2-7 m, where a platform at 1.5 m/s
            is after the re-acquire window and the climb).
    """

    yaw_step_deg: float = 20.0
    pitches_deg: tuple[float, ...] = (-45.0, -75.0, -20.0)
    climb_step_m: float = 3.0
    sweep_deg: float = 360.0
    limit_s: float = 120.0
    floor_m: float = 3.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.yaw_step_deg) and 0.0 < self.yaw_step_deg <= 60.0):
            raise ValueError(f"yaw_step_deg={self.yaw_step_deg!r}, expected a number in (0, 60]")
        if not self.pitches_deg or not all(-90.0 <= p <= 0.0 for p in self.pitches_deg):
            raise ValueError(f"pitches_deg={self.pitches_deg!r}, expected pitches in [-90, 0]")
        if not (math.isfinite(self.floor_m) and self.floor_m >= 0.0):
            raise ValueError(f"floor_m={self.floor_m!r}, expected a number >= 0")
        for name in ("climb_step_m", "sweep_deg", "limit_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}, expected a number > 0")


class SearchStage(IntEnum):
    """What the search is doing."""

    SWEEP = 0
    CLIMB = 1
    GAVE_UP = 2


@dataclass(frozen=True, slots=True)
class SearchState:
    """Where the search is.

    Attributes:
        since_ns: When the search began.
        stage: Sweeping, climbing or given up.
        direction: +1 turns right (clockwise from above), -1 left.
        sweep: Index into `SearchParams.pitches_deg` of the current sweep.
        turned_deg: How far the current sweep has turned.
        last_yaw_deg: Telemetry yaw at the previous frame (CCW from east).
        climb_to_m: Height the current climb ends at.
        ceiling_m: Highest the search may climb.
    """

    since_ns: int
    stage: SearchStage
    direction: int
    sweep: int
    turned_deg: float
    last_yaw_deg: float
    climb_to_m: float
    ceiling_m: float


def search_begin(
    t_ns: int,
    yaw_deg: float,
    direction: int,
    ceiling_m: float,
    height_m: float | None = None,
    floor_m: float = 0.0,
) -> SearchState:
    """A search that starts now with its first sweep, or below ``floor_m`` a climb to it.

    Args:
        t_ns: Now.
        yaw_deg: Telemetry yaw now.
        direction: +1 right, -1 left.
        ceiling_m: Highest the search may climb.
        height_m: Telemetry height now (None: sweep where it is).
        floor_m: Below this height the search first climbs to it (at most to
            ``ceiling_m``); `SearchParams.floor_m`.
    """
    climb_to = min(floor_m, ceiling_m)
    low = height_m is not None and height_m < climb_to - _CLIMB_DONE_M
    return SearchState(
        since_ns=t_ns,
        stage=SearchStage.CLIMB if low else SearchStage.SWEEP,
        direction=1 if direction >= 0 else -1,
        sweep=0,
        turned_deg=0.0,
        last_yaw_deg=yaw_deg,
        climb_to_m=climb_to if low else 0.0,
        ceiling_m=ceiling_m,
    )


def _sweep_command(state: SearchState, yaw_deg: float, params: SearchParams) -> FlightControl:
    """Hold height and position; head ``yaw_step_deg`` past the heading now."""
    heading = wrap_deg(dji_heading(yaw_deg) + state.direction * params.yaw_step_deg)
    return FlightControl(yaw=heading, yaw_mode=YawMode.ANGLE)


def search_step(
    state: SearchState,
    t_ns: int,
    height_m: float,
    yaw_deg: float,
    params: SearchParams,
) -> tuple[SearchState, FlightControl, GimbalCommand]:
    """Advance the search by one processed frame without a sighting.

    Args:
        state: The search so far.
        t_ns: The frame's capture stamp.
        height_m: Telemetry height.
        yaw_deg: Telemetry yaw, CCW from east.
        params: The search's bounds.

    Returns:
        ``(new_state, flight, gimbal)``.
    """
    pitches = params.pitches_deg
    hold_gimbal = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, pitches[state.sweep % len(pitches)])
    if state.stage == SearchStage.GAVE_UP or t_ns - state.since_ns >= round(params.limit_s * _NS):
        gave_up = replace(state, stage=SearchStage.GAVE_UP, last_yaw_deg=yaw_deg)
        return gave_up, FlightControl(), hold_gimbal
    # How far the aircraft turned since the last frame, in the sweep's direction.
    turned = state.turned_deg
    if state.stage == SearchStage.SWEEP:
        turned += max(0.0, -state.direction * wrap_deg(yaw_deg - state.last_yaw_deg))
    state = replace(state, turned_deg=turned, last_yaw_deg=yaw_deg)

    if state.stage == SearchStage.SWEEP and turned >= params.sweep_deg:
        sweep = state.sweep + 1
        climb_to = min(height_m + params.climb_step_m, state.ceiling_m)
        if sweep % len(pitches) == 0 and climb_to > height_m:
            state = replace(
                state,
                stage=SearchStage.CLIMB,
                sweep=sweep,
                climb_to_m=climb_to,
            )
        else:  # the next pitch, or at the ceiling a new round at this height
            state = replace(state, sweep=sweep, turned_deg=0.0)
    if state.stage == SearchStage.CLIMB and height_m >= state.climb_to_m - _CLIMB_DONE_M:
        state = replace(state, stage=SearchStage.SWEEP, turned_deg=0.0)

    gimbal = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, pitches[state.sweep % len(pitches)])
    if state.stage == SearchStage.CLIMB:
        top = FlightControl(vertical_throttle=state.climb_to_m, vertical_mode=VerticalMode.POSITION)
        return state, top, gimbal
    return state, _sweep_command(state, yaw_deg, params), gimbal
