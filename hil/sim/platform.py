"""The moving landing platform: a 100x100 cm plate with a 60x60 cm target.

The platform's top is the ground plane z = 0 (``docs/conventions.md``); it starts at
the world origin (``path``: where its track puts it at time 0) and moves in one of
six ways (`PlatformParams.motion`):

* ``static``: stays at (0, 0) facing ``heading_deg``.
* ``linear``: straight along ``heading_deg`` at ``speed_mps``.
* ``circle``: starts at (0, 0) heading ``heading_deg`` and turns left (CCW) at
  ``speed_mps / radius_m`` rad/s, so it circles a centre ``radius_m`` to its left.
* ``waypoints``: visits ``waypoints_m`` (positions relative to the start) in order at
  ``speed_mps``, then returns to the start and loops; with ``dwell_s`` it stops at
  each point (the start included) for that long, turning on the spot to face the
  next leg.
* ``random_walk``: speed and turn rate wander (mean-reverting, bounded: speed in
  [0.5, 1.5]·``speed_mps``, |turn rate| ≤ ``turn_rate_dps``).
* ``path``: follows a given track ``path_m`` of ``(t_s, x, y)`` points (world
  east/north metres at scenario times, e.g. a field log's reconstructed platform,
  ``hil resim``): a cubic Hermite curve through the points in time, with the
  tangent at an inner point the slope of its neighbours' chord
  ``(p[i+1] - p[i-1]) / (t[i+1] - t[i-1])`` and at an end point its segment's
  slope, so position and velocity are continuous and each segment depends only on
  its four nearest points. Speed and heading are the derivative's (heading from
  the tangent; where the speed is below 1 mm/s, the segment's chord, else
  ``heading_deg``), the turn rate from the second derivative. Before the first
  point and after the last the platform keeps the end velocity (a straight line):
  a re-flown landing may take longer than the track.

The first four and ``path`` are closed-form functions of the elapsed time, so the
platform's state at a time does not depend on how the caller stepped to it. The
random walk draws its increments on a fixed grid (`WALK_GRID_NS`, every 100 ms of
stream time): speed and turn rate are constant within a grid cell and the pose inside
a cell is the exact arc from the cell's start pose, so the path is also independent
of the step sizes (bit-identical), and only the random generator passed in decides it.

`PlatformTrack` is the platform alone, stepped to increasing times with `step_platform`
as the world steps it (`hil.sim.world.advance_world`): for whoever needs the
platform's pose but not the aircraft (the virtual camera's scenery).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from hil.core.command import wrap_deg

__all__ = [
    "MOTIONS",
    "PLATFORM_SIZE_M",
    "TARGET_SIZE_M",
    "WALK_GRID_NS",
    "WALK_SPEED_RANGE",
    "WALK_SPEED_STD",
    "WALK_SPEED_TAU_S",
    "WALK_TURN_TAU_S",
    "PlatformMotion",
    "PlatformParams",
    "PlatformState",
    "PlatformTrack",
    "initial_platform_state",
    "step_platform",
]

#: Side of the square platform, m.
PLATFORM_SIZE_M = 1.0
#: Side of the red helipad target in the platform's middle, m.
TARGET_SIZE_M = 0.6

PlatformMotion = Literal["static", "linear", "circle", "waypoints", "random_walk", "path"]
#: The motion names accepted by `PlatformParams.motion`.
MOTIONS: tuple[str, ...] = get_args(PlatformMotion)

#: Random walk: one draw of speed and turn rate every 100 ms of stream time.
WALK_GRID_NS = 100_000_000
#: Random walk: speed bounds as fractions of ``speed_mps``.
WALK_SPEED_RANGE = (0.5, 1.5)
#: Random walk: stationary std of the speed as a fraction of ``speed_mps``.
WALK_SPEED_STD = 0.25
#: Random walk: correlation time of the speed, s.
WALK_SPEED_TAU_S = 3.0
#: Random walk: correlation time of the turn rate, s (stationary std turn_rate/2).
WALK_TURN_TAU_S = 2.0


@dataclass(frozen=True, slots=True)
class PlatformParams:
    """How the platform moves.

    Attributes:
        motion: ``static``, ``linear``, ``circle``, ``waypoints`` or ``random_walk``.
        speed_mps: Speed (the mean speed of a random walk), m/s, >= 0.
        heading_deg: Initial heading, degrees CCW from +x.
        radius_m: Circle radius, m, > 0.
        waypoints_m: ``((x, y), ...)`` relative to the start, for ``waypoints``.
        turn_rate_dps: Random walk: bound on the turn rate, deg/s, >= 0.
        dwell_s: Waypoints: stop this long at each point, s, >= 0.
        path_m: ``((t_s, x, y), ...)`` for ``path``: at least 2 points, times strictly
            increasing, positions in world metres (module docstring).
    """

    motion: PlatformMotion = "static"
    speed_mps: float = 0.3
    heading_deg: float = 0.0
    radius_m: float = 5.0
    waypoints_m: tuple[tuple[float, float], ...] = ()
    turn_rate_dps: float = 20.0
    dwell_s: float = 0.0
    path_m: tuple[tuple[float, float, float], ...] = ()
    # The path's times, and per point position and Hermite tangent (x, y, mx, my).
    _path_t: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _path_p: tuple[tuple[float, float, float, float], ...] = field(
        init=False, repr=False, compare=False
    )
    # The waypoint loop (start, waypoints..., start) with cumulative lengths.
    _legs: tuple[tuple[float, float, float, float, float, float], ...] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if self.motion not in MOTIONS:
            raise ValueError(f"PlatformParams.motion={self.motion!r}, expected one of {MOTIONS}")
        if not (math.isfinite(self.speed_mps) and self.speed_mps >= 0):
            raise ValueError(f"PlatformParams.speed_mps={self.speed_mps!r}, expected >= 0")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0):
            raise ValueError(f"PlatformParams.radius_m={self.radius_m!r}, expected > 0")
        if not (math.isfinite(self.turn_rate_dps) and self.turn_rate_dps >= 0):
            raise ValueError(f"PlatformParams.turn_rate_dps={self.turn_rate_dps!r}, expected >= 0")
        if not (math.isfinite(self.dwell_s) and self.dwell_s >= 0):
            raise ValueError(f"PlatformParams.dwell_s={self.dwell_s!r}, expected >= 0")
        if self.motion == "waypoints" and not self.waypoints_m:
            raise ValueError("PlatformParams.waypoints_m is empty, expected at least one point")
        if self.motion == "path" and len(self.path_m) < 2:
            raise ValueError(
                f"PlatformParams.path_m has {len(self.path_m)} points, expected at least 2"
            )
        times = tuple(float(p[0]) for p in self.path_m)
        if not all(math.isfinite(v) for p in self.path_m for v in p):
            raise ValueError("PlatformParams.path_m holds a value that is not finite")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise ValueError("PlatformParams.path_m: times are not strictly increasing")
        object.__setattr__(self, "_path_t", times)
        object.__setattr__(self, "_path_p", _hermite_points(self.path_m))
        points = [(0.0, 0.0), *((float(x), float(y)) for x, y in self.waypoints_m), (0.0, 0.0)]
        legs = []
        start = 0.0
        for (x0, y0), (x1, y1) in itertools.pairwise(points):
            length = math.hypot(x1 - x0, y1 - y0)
            legs.append((x0, y0, x1, y1, start, length))
            start += length
        object.__setattr__(self, "_legs", tuple(legs))


def _hermite_points(
    path: tuple[tuple[float, float, float], ...],
) -> tuple[tuple[float, float, float, float], ...]:
    """Each point's position and tangent: neighbours' chord slope, one-sided at the ends."""
    n = len(path)
    out = []
    for i in range(n):
        a = path[max(i - 1, 0)]
        b = path[min(i + 1, n - 1)]
        dt = b[0] - a[0]
        mx, my = ((b[1] - a[1]) / dt, (b[2] - a[2]) / dt) if dt > 0 else (0.0, 0.0)
        out.append((float(path[i][1]), float(path[i][2]), mx, my))
    return tuple(out)


@dataclass(frozen=True, slots=True)
class PlatformState:
    """The platform's pose and motion.

    Attributes:
        x: Centre east, m.
        y: Centre north, m.
        heading_deg: Heading, degrees CCW from +x, in [-180, 180).
        speed_mps: Speed, m/s.
        vx: East velocity, m/s.
        vy: North velocity, m/s.
        t_ns: Time since the platform started moving.
        turn_rate_dps: CCW turn rate, deg/s.
        leg: Waypoints: index of the leg being driven (0 = start to the first
            waypoint, len(waypoints_m) = last waypoint back to the start); path: the
            segment (from point ``leg`` to ``leg + 1``; 0 before the track).
        lap: Waypoints: completed loops.
        cell_ns: Random walk: start time of the current grid cell.
        cell_x: Random walk: x at the start of the cell.
        cell_y: Random walk: y at the start of the cell.
        cell_heading_deg: Random walk: heading at the start of the cell.
    """

    x: float
    y: float
    heading_deg: float
    speed_mps: float
    vx: float
    vy: float
    t_ns: int = 0
    turn_rate_dps: float = 0.0
    leg: int = 0
    lap: int = 0
    cell_ns: int = 0
    cell_x: float = 0.0
    cell_y: float = 0.0
    cell_heading_deg: float = 0.0


def _arc(
    x: float, y: float, heading_rad: float, speed: float, rate_rad: float, dt: float
) -> tuple[float, float]:
    """Exact end point of a constant-speed, constant-turn-rate arc (chord form)."""
    half = 0.5 * rate_rad * dt
    # sin(h)/h, stable for small turns.
    sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-4 else math.sin(half) / half
    chord = speed * dt * sinc
    mid = heading_rad + half
    return x + chord * math.cos(mid), y + chord * math.sin(mid)


def _moving(
    t_ns: int,
    x: float,
    y: float,
    heading_deg: float,
    speed: float,
    turn_rate_dps: float = 0.0,
    leg: int = 0,
    lap: int = 0,
) -> PlatformState:
    h = math.radians(heading_deg)
    return PlatformState(
        t_ns=t_ns,
        x=x,
        y=y,
        heading_deg=wrap_deg(heading_deg),
        speed_mps=speed,
        vx=speed * math.cos(h),
        vy=speed * math.sin(h),
        turn_rate_dps=turn_rate_dps,
        leg=leg,
        lap=lap,
    )


def _dwelling_at(params: PlatformParams, t_ns: int, total: float) -> PlatformState:
    """Waypoints with stops: drive each leg, then stand ``dwell_s`` at its end."""
    legs = params._legs
    speed, dwell = params.speed_mps, params.dwell_s
    t = t_ns * 1e-9
    lap_s = total / speed + dwell * len(legs)
    lap = int(t // lap_s)
    s = t - lap * lap_s
    for index, (x0, y0, x1, y1, _, length) in enumerate(legs):
        heading = math.degrees(math.atan2(y1 - y0, x1 - x0))
        drive = length / speed
        if s < drive:
            frac = s / drive
            x, y = x0 + (x1 - x0) * frac, y0 + (y1 - y0) * frac
            return _moving(t_ns, x, y, heading, speed, leg=index, lap=lap)
        s -= drive
        if s < dwell or index == len(legs) - 1:
            # Stand still, turning on the spot towards the next leg.
            nx0, ny0, nx1, ny1, _, _ = legs[(index + 1) % len(legs)]
            turn = wrap_deg(math.degrees(math.atan2(ny1 - ny0, nx1 - nx0)) - heading)
            frac = min(1.0, s / dwell)
            return _moving(
                t_ns, x1, y1, heading + turn * frac, 0.0, turn / dwell, leg=index, lap=lap
            )
        s -= dwell
    raise AssertionError("unreachable: the last leg returns")


def _waypoints_at(params: PlatformParams, t_ns: int) -> PlatformState:
    legs = params._legs
    total = legs[-1][4] + legs[-1][5]
    speed = params.speed_mps
    if total <= 0.0 or (params.dwell_s > 0.0 and speed <= 0.0):
        return PlatformState(0.0, 0.0, wrap_deg(params.heading_deg), 0.0, 0.0, 0.0, t_ns)
    if params.dwell_s > 0.0:
        return _dwelling_at(params, t_ns, total)
    travelled = speed * t_ns * 1e-9
    lap = int(travelled // total)
    s = travelled - lap * total
    index = 0
    for index, (_, _, _, _, start, length) in enumerate(legs):  # noqa: B007
        if s < start + length and length > 0.0:
            break
    x0, y0, x1, y1, start, length = legs[index]
    frac = min(1.0, (s - start) / length) if length > 0.0 else 1.0
    heading = math.degrees(math.atan2(y1 - y0, x1 - x0))
    x = x0 + (x1 - x0) * frac
    y = y0 + (y1 - y0) * frac
    return _moving(t_ns, x, y, heading, speed, leg=index, lap=lap)


#: Below this speed (m/s) a path's heading is its segment's chord, not its tangent.
_PATH_STILL_MPS = 1e-3


def _path_at(params: PlatformParams, t_ns: int) -> PlatformState:
    """The path's cubic Hermite pose at a time; straight on at the end velocity outside."""
    times, pts = params._path_t, params._path_p
    t = t_ns * 1e-9
    i = min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)
    t0, t1 = times[i], times[i + 1]
    x0, y0, mx0, my0 = pts[i]
    x1, y1, mx1, my1 = pts[i + 1]
    ax = ay = 0.0
    if t < t0 or t > t1:
        # Outside the track (only past an end point): straight on at the end velocity.
        x0, y0, vx, vy, te = (x0, y0, mx0, my0, t0) if t < t0 else (x1, y1, mx1, my1, t1)
        x, y = x0 + vx * (t - te), y0 + vy * (t - te)
    else:
        h = t1 - t0
        s = (t - t0) / h
        s2, s3 = s * s, s * s * s
        h00, h10, h01, h11 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2
        x = h00 * x0 + h10 * h * mx0 + h01 * x1 + h11 * h * mx1
        y = h00 * y0 + h10 * h * my0 + h01 * y1 + h11 * h * my1
        # d/dt of the basis (divided by h once), and d2/dt2 (by h twice).
        d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
        vx = (d00 * x0 + d01 * x1) / h + d10 * mx0 + d11 * mx1
        vy = (d00 * y0 + d01 * y1) / h + d10 * my0 + d11 * my1
        e00, e10, e01, e11 = 12 * s - 6, 6 * s - 4, -12 * s + 6, 6 * s - 2
        ax = ((e00 * x0 + e01 * x1) / h + e10 * mx0 + e11 * mx1) / h
        ay = ((e00 * y0 + e01 * y1) / h + e10 * my0 + e11 * my1) / h
    speed = math.hypot(vx, vy)
    if speed >= _PATH_STILL_MPS:
        heading = math.degrees(math.atan2(vy, vx))
        rate = math.degrees((vx * ay - vy * ax) / (speed * speed))
    elif (x1, y1) != (x0, y0):
        heading, rate = math.degrees(math.atan2(y1 - y0, x1 - x0)), 0.0
    else:
        heading, rate = params.heading_deg, 0.0
    return PlatformState(
        t_ns=t_ns,
        x=x,
        y=y,
        heading_deg=wrap_deg(heading),
        speed_mps=speed,
        vx=vx,
        vy=vy,
        turn_rate_dps=rate,
        leg=i,
    )


def _closed_form(params: PlatformParams, t_ns: int) -> PlatformState:
    """Pose of the deterministic motions at an elapsed time."""
    motion = params.motion
    if motion == "path":
        return _path_at(params, t_ns)
    if motion == "static":
        return PlatformState(0.0, 0.0, wrap_deg(params.heading_deg), 0.0, 0.0, 0.0, t_ns)
    t = t_ns * 1e-9
    speed = params.speed_mps
    if motion == "linear":
        h = math.radians(params.heading_deg)
        d = speed * t
        return _moving(t_ns, d * math.cos(h), d * math.sin(h), params.heading_deg, speed)
    if motion == "circle":
        r = params.radius_m
        h0 = math.radians(params.heading_deg)
        h = h0 + speed / r * t
        # Centre at the start point's left, radius r away.
        x = r * (math.sin(h) - math.sin(h0))
        y = r * (math.cos(h0) - math.cos(h))
        return _moving(t_ns, x, y, math.degrees(h), speed, math.degrees(speed / r))
    return _waypoints_at(params, t_ns)


def initial_platform_state(params: PlatformParams) -> PlatformState:
    """Return the platform at the origin at time 0.

    Args:
        params: Its motion.

    Returns:
        The state.
    """
    if params.motion == "random_walk":
        state = _moving(0, 0.0, 0.0, params.heading_deg, params.speed_mps)
        return PlatformState(
            t_ns=0,
            x=0.0,
            y=0.0,
            heading_deg=state.heading_deg,
            speed_mps=state.speed_mps,
            vx=state.vx,
            vy=state.vy,
            cell_heading_deg=state.heading_deg,
        )
    return _closed_form(params, 0)


def _walk_draw(
    speed: float, rate: float, params: PlatformParams, rng: np.random.Generator
) -> tuple[float, float]:
    """Next cell's speed and turn rate: bounded mean-reverting (OU) steps."""
    dt = WALK_GRID_NS * 1e-9
    mean = params.speed_mps
    rho_s = math.exp(-dt / WALK_SPEED_TAU_S)
    rho_r = math.exp(-dt / WALK_TURN_TAU_S)
    # Draw order is part of the stream's definition: speed, then turn rate.
    n_speed = float(rng.standard_normal())
    n_rate = float(rng.standard_normal())
    speed = (
        mean + rho_s * (speed - mean) + WALK_SPEED_STD * mean * math.sqrt(1 - rho_s**2) * n_speed
    )
    lo, hi = WALK_SPEED_RANGE
    speed = min(max(speed, lo * mean), hi * mean)
    limit = params.turn_rate_dps
    rate = rho_r * rate + 0.5 * limit * math.sqrt(1 - rho_r**2) * n_rate
    rate = min(max(rate, -limit), limit)
    return speed, rate


def _step_walk(
    state: PlatformState, params: PlatformParams, dt_ns: int, rng: np.random.Generator
) -> PlatformState:
    t_ns = state.t_ns + dt_ns
    cell_ns = state.cell_ns
    cx, cy, ch = state.cell_x, state.cell_y, state.cell_heading_deg
    speed, rate = state.speed_mps, state.turn_rate_dps
    while t_ns >= cell_ns + WALK_GRID_NS:
        # Close the cell with the full-cell arc, whatever the caller's steps were.
        dt = WALK_GRID_NS * 1e-9
        cx, cy = _arc(cx, cy, math.radians(ch), speed, math.radians(rate), dt)
        ch = wrap_deg(ch + rate * dt)
        cell_ns += WALK_GRID_NS
        speed, rate = _walk_draw(speed, rate, params, rng)
    tau = (t_ns - cell_ns) * 1e-9
    x, y = _arc(cx, cy, math.radians(ch), speed, math.radians(rate), tau)
    heading = wrap_deg(ch + rate * tau)
    h = math.radians(heading)
    return PlatformState(
        t_ns=t_ns,
        x=x,
        y=y,
        heading_deg=heading,
        speed_mps=speed,
        vx=speed * math.cos(h),
        vy=speed * math.sin(h),
        turn_rate_dps=rate,
        cell_ns=cell_ns,
        cell_x=cx,
        cell_y=cy,
        cell_heading_deg=ch,
    )


def step_platform(
    state: PlatformState,
    params: PlatformParams,
    dt_ns: int,
    rng: np.random.Generator,
) -> PlatformState:
    """Advance the platform by one step.

    Args:
        state: The platform at the start of the step.
        params: Its motion.
        dt_ns: Step length in ns.
        rng: The platform's random stream (only the random walk draws from it: two
            standard normals, speed then turn rate, per `WALK_GRID_NS` of time).

    Returns:
        The platform at the end of the step.
    """
    if dt_ns <= 0:
        return state
    if params.motion == "random_walk":
        return _step_walk(state, params, dt_ns, rng)
    return _closed_form(params, state.t_ns + dt_ns)


class PlatformTrack:
    """The platform alone, stepped to increasing times as the world steps it.

    `hil.sim.world.advance_world` moves the platform with one `step_platform` from its
    last time to the time it reaches; `advance_to` does the same, so for the same
    params and generator (the world's `hil.sim.world.STREAM_PLATFORM` stream of the
    seed) the poses are the world's, bit for bit, at the same times (the world's
    platform stops only at the aircraft's touchdown).

    Args:
        params: The platform's motion (the scenario's ``[platform]``).
        rng: The platform's random stream (only the random walk draws from it).
    """

    def __init__(self, params: PlatformParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        self._state = initial_platform_state(params)

    @property
    def state(self) -> PlatformState:
        """The platform now."""
        return self._state

    @property
    def t_ns(self) -> int:
        """Stream time of the pose now."""
        return self._state.t_ns

    def advance_to(self, t_ns: int) -> PlatformState:
        """Move the platform to a time and return its state there.

        Args:
            t_ns: The time to reach; not before the current time.

        Returns:
            The platform at ``t_ns``.

        Raises:
            ValueError: ``t_ns`` is before the current time.
        """
        if t_ns < self._state.t_ns:
            raise ValueError(f"advance_to({t_ns}) is before the platform's time {self.t_ns}")
        self._state = step_platform(self._state, self.params, t_ns - self._state.t_ns, self._rng)
        return self._state
