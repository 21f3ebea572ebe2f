"""Where the platform is and how fast it moves, from sightings and own velocity.

The aircraft integrates its own reported ground velocity (DJI telemetry gives it in
the world frame) into an odometry position; each usable sighting adds the target's
offset to that position, giving the platform's position in the odometry frame. A
least-squares line through the sightings of the last ``window_s`` seconds gives the
platform's velocity: eq. 8's idea (speed from distances over time plus own speed),
in two axes and over more than two frames, so that detector noise averages out.
Between sightings the track predicts where the platform is now.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "PlatformTrack",
    "body_to_world",
    "track_add_sighting",
    "track_advance",
    "track_offset",
    "track_velocity",
    "track_velocity_now",
    "world_to_body",
]

_NS = 1_000_000_000
#: Standard errors by which a track's curvature must stand out to be used.
CURVE_T = 6.0


@dataclass(frozen=True, slots=True)
class PlatformTrack:
    """Odometry and recent platform sightings.

    Attributes:
        t_ns: Time of the last update.
        odom: Aircraft position by integrated velocity (arbitrary origin), world axes.
        velocity: Aircraft ground velocity at ``t_ns``, world axes.
        sightings: ``(t_ns, x, y)`` of the platform in odometry coordinates, oldest
            first.
    """

    t_ns: int = 0
    odom: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)
    sightings: tuple[tuple[int, float, float], ...] = ()


def body_to_world(vec: tuple[float, float], yaw_deg: float) -> tuple[float, float]:
    """Rotate a (forward, right) vector into world (x, y)."""
    psi = math.radians(yaw_deg)
    f, r = vec
    return (f * math.cos(psi) + r * math.sin(psi), f * math.sin(psi) - r * math.cos(psi))


def world_to_body(vec: tuple[float, float], yaw_deg: float) -> tuple[float, float]:
    """Rotate a world (x, y) vector into (forward, right)."""
    psi = math.radians(yaw_deg)
    x, y = vec
    return (x * math.cos(psi) + y * math.sin(psi), x * math.sin(psi) - y * math.cos(psi))


def track_advance(track: PlatformTrack, t_ns: int, velocity: tuple[float, float]) -> PlatformTrack:
    """Integrate own velocity (trapezoid) up to ``t_ns``."""
    dt = max(0, t_ns - track.t_ns) / _NS
    vx = 0.5 * (track.velocity[0] + velocity[0])
    vy = 0.5 * (track.velocity[1] + velocity[1])
    odom = (track.odom[0] + vx * dt, track.odom[1] + vy * dt)
    return PlatformTrack(t_ns, odom, velocity, track.sightings)


def track_add_sighting(
    track: PlatformTrack, offset_world: tuple[float, float], window_s: float
) -> PlatformTrack:
    """Record the platform at ``odom + offset`` now, dropping sightings older than the window."""
    oldest = track.t_ns - int(window_s * _NS)
    kept = tuple(s for s in track.sightings if s[0] >= oldest)
    point = (track.t_ns, track.odom[0] + offset_world[0], track.odom[1] + offset_world[1])
    return PlatformTrack(track.t_ns, track.odom, track.velocity, (*kept, point))


def _fit(
    track: PlatformTrack, min_span_s: float
) -> tuple[float, float, float, float, float] | None:
    """Least-squares line through the sightings: (mean t, mean x, mean y, vx, vy)."""
    pts = track.sightings
    if len(pts) < 3 or (pts[-1][0] - pts[0][0]) / _NS < min_span_s:
        return None
    t0 = pts[0][0]
    ts = [(p[0] - t0) / _NS for p in pts]
    mt = sum(ts) / len(ts)
    var = sum((t - mt) ** 2 for t in ts)
    means = []
    slopes = []
    for axis in (1, 2):
        vals = [p[axis] for p in pts]
        mv = sum(vals) / len(vals)
        means.append(mv)
        slopes.append(sum((t - mt) * (v - mv) for t, v in zip(ts, vals, strict=True)) / var)
    return (t0 / _NS + mt, means[0], means[1], slopes[0], slopes[1])


def track_velocity(track: PlatformTrack, min_span_s: float) -> tuple[float, float] | None:
    """Least-squares platform velocity over the window, or None with too little data."""
    fit = _fit(track, min_span_s)
    return None if fit is None else (fit[3], fit[4])


def _curve(
    track: PlatformTrack, mt: float
) -> tuple[tuple[float, float], float, float, float] | None:
    """The parabola's term of the fit: ``((cx, cy), m2, k, now - mt)``, or None.

    It regresses the sightings on the centred square of time orthogonalised against
    1 and t, ``q(t) = t² - m2 - k·t``, so that the line's mean and slope stay as
    they are and the curvature adds ``c·q(t)``.
    """
    pts = track.sightings
    if len(pts) < 4:
        return None
    ts = [p[0] / _NS - mt for p in pts]
    n = len(ts)
    m2 = sum(t * t for t in ts) / n
    k = sum(t**3 for t in ts) / n / m2
    q = [t * t - m2 - k * t for t in ts]
    qq = sum(v * v for v in q)
    if qq <= 1e-12:
        return None
    cx = sum(qi * p[1] for qi, p in zip(q, pts, strict=True)) / qq
    cy = sum(qi * p[2] for qi, p in zip(q, pts, strict=True)) / qq
    # Only a turn the sightings show: the curvature must stand out of the scatter
    # about the parabola by CURVE_T standard errors, or the line stays (on a
    # straight path the curvature is the detector's noise, and it grows fast ahead).
    mx = sum(p[1] for p in pts) / n
    my = sum(p[2] for p in pts) / n
    sx = sum(t * (p[1] - mx) for t, p in zip(ts, pts, strict=True)) / (m2 * n)
    sy = sum(t * (p[2] - my) for t, p in zip(ts, pts, strict=True)) / (m2 * n)
    scatter = sum(
        (p[1] - mx - sx * t - cx * qi) ** 2 + (p[2] - my - sy * t - cy * qi) ** 2
        for t, qi, p in zip(ts, q, pts, strict=True)
    ) / (2 * (n - 3))
    if (cx * cx + cy * cy) * qq <= CURVE_T**2 * max(scatter, 1e-12) * 2:
        return None
    return (cx, cy), m2, k, track.t_ns / _NS - mt


def track_velocity_now(track: PlatformTrack, min_span_s: float) -> tuple[float, float] | None:
    """The platform's velocity now, from a least-squares parabola through the window.

    The line's slope (`track_velocity`) is the mean velocity over the window, i.e.
    the velocity of half a window ago: on a circle it points behind the platform's
    heading now (1.3 m/s on a 9 m circle: 6 degrees, 0.14 m/s off over a 1.5 s
    window). A parabola's derivative now removes that lag, at the cost of more
    noise, so it is used only where the curvature stands out of the scatter
    (``CURVE_T``); otherwise, and with fewer than four sightings, it is the line's
    slope.

    Args:
        track: The track.
        min_span_s: Least time the sightings must span.

    Returns:
        ``(vx, vy)`` in world axes, or None with too little data.
    """
    fit = _fit(track, min_span_s)
    if fit is None:
        return None
    curve = _curve(track, fit[0])
    if curve is None:
        return (fit[3], fit[4])
    (cx, cy), _, k, dt = curve
    dq = 2.0 * dt - k
    return (fit[3] + cx * dq, fit[4] + cy * dq)


def track_offset(track: PlatformTrack, min_span_s: float) -> tuple[float, float] | None:
    """Predicted platform offset from the aircraft now (world axes), or None.

    Uses the fitted parabola when there is one (it averages the detector's noise
    and follows a turning platform), else the last sighting.
    """
    if not track.sightings:
        return None
    fit = _fit(track, min_span_s)
    now = track.t_ns / _NS
    if fit is None:
        _, px, py = track.sightings[-1]
    else:
        mt, mx, my, vx, vy = fit
        px, py = mx + vx * (now - mt), my + vy * (now - mt)
        curve = _curve(track, mt)
        if curve is not None:  # a turning platform leaves the line
            (cx, cy), m2, k, dt = curve
            qn = dt * dt - m2 - k * dt
            px, py = px + cx * qn, py + cy * qn
    return (px - track.odom[0], py - track.odom[1])
