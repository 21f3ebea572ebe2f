"""The platform's path on the ground, reconstructed from a log's detections.

Pure: numbers in, numbers out; the log is read by `hil.resim.logdata`.

**Ground points.** Each processed frame with a detection gives one point: the camera
ray through the box centre (`hil.core.camera.ground_point_of_pixel`, the exact
pinhole camera at the aircraft's logged position, yaw and gimbal pitch; the camera
is at the aircraft, as in the simulator) meets the ground plane z = 0. A box that
touches the image border (within `TrackParams.border_margin_px`) is dropped: its
centre lies too close to the image centre by half of what is cut away; so is a
frame without a detection, and a ray that does not go down.

**Smoothing.** A constant-velocity Kalman filter over (x, y, vx, vy) with white
acceleration noise (`TrackParams.accel_std_mps2`), run forward over every processed
frame's stamp inside the tracked span (first to last kept point) and smoothed back
(Rauch–Tung–Striebel), so the track has a value at every frame, seen or not. A
point's noise grows with the slant range (`meas_std_m` + `meas_std_per_m` · range):
a pixel of error is that much further on the ground.

**Outliers** (a false detection, a box on something else): after a first smoothing
over all points, a point further from the smoothed track than
``max(outlier_sigmas · 1.4826 · median residual, outlier_floor_m)`` is dropped and
the track smoothed again without it. Both thresholds are in `TrackParams`.

A platform pose topic (``hil resim --platform-topic``) goes through the same
smoother, each sample a point with the constant noise `pose_std_m`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.core.camera import CameraProfile, ground_point_of_pixel
from hil.core.geometry import BBox, bbox_centre, uncut_axes

__all__ = [
    "Sighting",
    "Track",
    "TrackParams",
    "ground_point",
    "reconstruct",
    "sightings_to_points",
    "smooth",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class TrackParams:
    """The reconstruction's constants (module docstring).

    Attributes:
        accel_std_mps2: Std of the platform's white acceleration noise, m/s².
        meas_std_m: A ground point's noise at zero range, m.
        meas_std_per_m: Its growth per metre of slant range (m/m).
        pose_std_m: A platform pose sample's noise, m.
        outlier_sigmas: Residuals beyond this many robust sigmas are outliers.
        outlier_floor_m: ...but never below this distance, m.
        border_margin_px: A box edge within this of the image border is cut.
    """

    accel_std_mps2: float = 0.15
    meas_std_m: float = 0.02
    meas_std_per_m: float = 0.005
    pose_std_m: float = 0.02
    outlier_sigmas: float = 4.0
    outlier_floor_m: float = 0.15
    border_margin_px: float = 2.0


@dataclass(frozen=True, slots=True)
class Sighting:
    """One processed frame: where the camera was and what it saw.

    Attributes:
        stamp_ns: The frame's capture stamp.
        position: The camera (aircraft) in world metres, z above the ground.
        yaw_deg: Its yaw, CCW from east.
        gimbal_pitch_deg: The gimbal pitch (DJI, -90 down).
        box: The detection, or None when nothing was found.
    """

    stamp_ns: int
    position: tuple[float, float, float]
    yaw_deg: float
    gimbal_pitch_deg: float
    box: BBox | None


@dataclass(frozen=True, slots=True)
class Track:
    """The smoothed platform track over the tracked span.

    Attributes:
        t_ns: Stamps (every processed frame from the first kept point to the last).
        x: East, m, per stamp.
        y: North, m.
        vx: East velocity, m/s.
        vy: North velocity, m/s.
        points: Points the final smoothing used.
        outliers: Points dropped as outliers.
        cut: Detections dropped for touching the image border.
        unseen: Frames without a detection (or with a ray that does not go down).
    """

    t_ns: tuple[int, ...]
    x: tuple[float, ...]
    y: tuple[float, ...]
    vx: tuple[float, ...]
    vy: tuple[float, ...]
    points: int
    outliers: int
    cut: int = 0
    unseen: int = 0

    @property
    def span_s(self) -> float:
        """Length of the tracked span, s."""
        return (self.t_ns[-1] - self.t_ns[0]) / 1e9 if self.t_ns else 0.0

    def at(self, t_ns: int) -> tuple[float, float, float, float]:
        """The track at a time: linear between stamps, straight on at the end velocity."""
        ts = self.t_ns
        if t_ns <= ts[0] or t_ns >= ts[-1]:
            i = 0 if t_ns <= ts[0] else len(ts) - 1
            dt = (t_ns - ts[i]) / 1e9
            return (
                self.x[i] + self.vx[i] * dt,
                self.y[i] + self.vy[i] * dt,
                self.vx[i],
                self.vy[i],
            )
        j = int(np.searchsorted(ts, t_ns, side="right"))
        f = (t_ns - ts[j - 1]) / (ts[j] - ts[j - 1])

        def lerp(v: tuple[float, ...]) -> float:
            return v[j - 1] + (v[j] - v[j - 1]) * f

        return (lerp(self.x), lerp(self.y), lerp(self.vx), lerp(self.vy))


def ground_point(
    profile: CameraProfile, sighting: Sighting, margin_px: float
) -> tuple[tuple[float, float] | None, str]:
    """Where the ray through a detection's box centre meets the ground.

    Args:
        profile: The camera.
        sighting: The frame.
        margin_px: A box within this of the border is cut.

    Returns:
        ``(point, why)``: the world (x, y), or None with why: ``unseen`` (no box, or
        the ray does not go down) or ``cut`` (the box touches the border).
    """
    box = sighting.box
    if box is None:
        return None, "unseen"
    if not all(uncut_axes(box, profile, margin_px)):
        return None, "cut"
    u, v = bbox_centre(box)
    point = ground_point_of_pixel(
        profile, sighting.position, sighting.yaw_deg, sighting.gimbal_pitch_deg, u, v
    )
    return (point, "") if point is not None else (None, "unseen")


def smooth(
    t_ns: Sequence[int],
    z: Sequence[tuple[float, float] | None],
    std_m: Sequence[float],
    accel_std_mps2: float,
) -> tuple[FloatArray, FloatArray]:
    """Constant-velocity Kalman filter and RTS smoother over (x, y, vx, vy).

    Args:
        t_ns: Increasing stamps; the first must carry a point.
        z: The point at each stamp, or None (predict only).
        std_m: Each point's noise, m (ignored where ``z`` is None).
        accel_std_mps2: White acceleration noise, m/s².

    Returns:
        ``(states, covariances)``: (N, 4) smoothed states and (N, 4, 4) covariances.
    """
    n = len(t_ns)
    q = accel_std_mps2**2
    h = np.zeros((2, 4))
    h[0, 0] = h[1, 1] = 1.0
    first = z[0]
    assert first is not None
    x = np.array([first[0], first[1], 0.0, 0.0])
    p = np.diag([std_m[0] ** 2, std_m[0] ** 2, 4.0, 4.0])  # velocity: a few m/s
    xs_f = np.zeros((n, 4))
    ps_f = np.zeros((n, 4, 4))
    xs_p = np.zeros((n, 4))
    ps_p = np.zeros((n, 4, 4))
    fs = np.zeros((n, 4, 4))
    for i in range(n):
        if i:
            dt = (t_ns[i] - t_ns[i - 1]) / 1e9
            f = np.eye(4)
            f[0, 2] = f[1, 3] = dt
            g = np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]) * q
            qm = np.zeros((4, 4))
            qm[np.ix_([0, 2], [0, 2])] = g
            qm[np.ix_([1, 3], [1, 3])] = g
            x = f @ x
            p = f @ p @ f.T + qm
            fs[i] = f
        xs_p[i], ps_p[i] = x, p
        zi = z[i]
        if zi is not None and i:
            r = np.eye(2) * std_m[i] ** 2
            s = h @ p @ h.T + r
            k = p @ h.T @ np.linalg.inv(s)
            x = x + k @ (np.asarray(zi) - h @ x)
            p = (np.eye(4) - k @ h) @ p
        xs_f[i], ps_f[i] = x, p
    xs, ps = xs_f.copy(), ps_f.copy()
    for i in range(n - 2, -1, -1):
        c = ps_f[i] @ fs[i + 1].T @ np.linalg.inv(ps_p[i + 1])
        xs[i] = xs_f[i] + c @ (xs[i + 1] - xs_p[i + 1])
        ps[i] = ps_f[i] + c @ (ps[i + 1] - ps_p[i + 1]) @ c.T
    return xs, ps


def _fit(
    stamps: list[int],
    points: dict[int, tuple[float, float]],
    stds: dict[int, float],
    params: TrackParams,
) -> tuple[list[int], FloatArray]:
    """Smooth the points over every stamp from the first point to the last."""
    kept = sorted(points)
    grid = [s for s in stamps if kept[0] <= s <= kept[-1]]
    xs, _ = smooth(
        grid,
        [points.get(s) for s in grid],
        [stds.get(s, 1.0) for s in grid],
        params.accel_std_mps2,
    )
    return grid, xs


def reconstruct(
    stamps: Sequence[int],
    points: dict[int, tuple[float, float]],
    stds: dict[int, float],
    params: TrackParams,
    *,
    cut: int = 0,
    unseen: int = 0,
) -> Track:
    """Smooth ground points into a track, dropping outliers (module docstring).

    Args:
        stamps: Every processed frame's stamp (the track's grid).
        points: The ground point of each stamp that has one.
        stds: Each point's noise, m.
        params: The constants.
        cut: Detections already dropped at the border (reported).
        unseen: Frames without a detection (reported).

    Returns:
        The track. With fewer than two points it is empty (no stamps).
    """
    grid_all = sorted(set(stamps) | set(points))
    if len(points) < 2:
        return Track((), (), (), (), (), len(points), 0, cut, unseen)
    grid, xs = _fit(grid_all, points, stds, params)
    at = {s: i for i, s in enumerate(grid)}
    residual = {s: math.hypot(p[0] - xs[at[s], 0], p[1] - xs[at[s], 1]) for s, p in points.items()}
    robust = 1.4826 * float(np.median(list(residual.values())))
    limit = max(params.outlier_sigmas * robust, params.outlier_floor_m)
    kept = {s: p for s, p in points.items() if residual[s] <= limit}
    if len(kept) < len(points) and len(kept) >= 2:
        grid, xs = _fit(grid_all, kept, stds, params)
    else:
        kept = points
    return Track(
        t_ns=tuple(grid),
        x=tuple(float(v) for v in xs[:, 0]),
        y=tuple(float(v) for v in xs[:, 1]),
        vx=tuple(float(v) for v in xs[:, 2]),
        vy=tuple(float(v) for v in xs[:, 3]),
        points=len(kept),
        outliers=len(points) - len(kept),
        cut=cut,
        unseen=unseen,
    )


def sightings_to_points(
    sightings: Sequence[Sighting], profile: CameraProfile, params: TrackParams
) -> tuple[dict[int, tuple[float, float]], dict[int, float], int, int]:
    """The ground point and noise of each sighting that has one.

    Args:
        sightings: The processed frames.
        profile: The camera.
        params: The constants.

    Returns:
        ``(points, stds, cut, unseen)`` keyed by stamp.
    """
    points: dict[int, tuple[float, float]] = {}
    stds: dict[int, float] = {}
    cut = unseen = 0
    for s in sightings:
        point, why = ground_point(profile, s, params.border_margin_px)
        if point is None:
            cut += why == "cut"
            unseen += why == "unseen"
            continue
        rng = math.dist(s.position, (point[0], point[1], 0.0))
        points[s.stamp_ns] = point
        stds[s.stamp_ns] = params.meas_std_m + params.meas_std_per_m * rng
    return points, stds, cut, unseen
