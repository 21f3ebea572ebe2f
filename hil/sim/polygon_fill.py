"""Convex ground polygons drawn into a frame at their exact pixel coverage.

The renderer (`hil.sim.render`) draws the platform, the distractors and the shadows
with these: polygons on the ground plane, projected through the camera, clipped
against its near plane, and filled with `cv2.fillConvexPoly` in fixed point. A
small group (a distant one) is drawn supersampled 4x and box-filtered, so a target
5 pixels tall has exact coverage; a large one with anti-aliased fills, inset by
their measured overspill. A tint (a shadow, a tinted patch) multiplies what lies
under its polygon by its gains, by coverage.

Pixels follow ``docs/conventions.md``: pixel (i, j) covers [i, i+1) x [j, j+1), so
its centre is (i + 0.5, j + 0.5); OpenCV drawing addresses pixel centres by integer
index, hence the half-pixel shifts below.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.core.camera import CameraProfile, project_points
from hil.sim.scene_objects import Tint
from hil.sim.target_box import NEAR_PLANE_M, clip_near, clip_to_rect

__all__ = ["Colour", "View", "paint_polygons", "tint_polygon"]

FloatArray = NDArray[np.float64]
Frame = NDArray[np.uint8]
#: A BGR fill colour.
Colour = tuple[float, float, float]

#: Fixed-point bits for sub-pixel polygon vertices.
_SHIFT = 4
#: Platforms up to this many pixels across are drawn supersampled, by this factor.
_SUPERSAMPLE_MAX_PX = 64
_SUPERSAMPLE = 4
#: Anti-aliased cv2.fillConvexPoly covers ~0.66 px beyond each edge (measured over
#: random squares); polygons are inset by that much so their area is right.
_AA_GROWTH_PX = 0.66

#: The camera a polygon is seen from: position (m), yaw (deg), gimbal pitch (deg).
View = tuple[tuple[float, float, float], float, float]


def _clip_near(points: FloatArray, depth: FloatArray) -> FloatArray:
    """Clip a world polygon to the front of the near plane (`clip_near`)."""
    verts = [(float(x), float(y), float(z)) for x, y, z in points]
    return np.array(clip_near(verts, depth.tolist()), dtype=np.float64).reshape(-1, 3)


def _clip_rect(uv: FloatArray, x0: float, y0: float, x1: float, y1: float) -> FloatArray:
    """Clip a 2-D polygon to an axis-aligned rectangle (`clip_to_rect`)."""
    points = [(float(u), float(v)) for u, v in uv]
    return np.array(clip_to_rect(points, x0, y0, x1, y1), dtype=np.float64).reshape(-1, 2)


def _inset_convex(uv: FloatArray, d: float) -> FloatArray:
    """Move every edge of a convex polygon inward by ``d`` pixels.

    Returns the polygon unchanged when it is too thin to inset (an edge would turn
    round) or degenerate (repeated vertices, collinear edges).
    """
    n = len(uv)
    nxt = (np.arange(n) + 1) % n
    prev = np.arange(n) - 1
    edges = uv[nxt] - uv  # edge i runs from vertex i to vertex i + 1
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    area2 = float(np.sum(uv[:, 0] * uv[nxt, 1] - uv[nxt, 0] * uv[:, 1]))
    if np.any(lengths < 1e-6) or abs(area2) < 1e-9:
        return uv
    normals = math.copysign(1.0, area2) * np.column_stack([-edges[:, 1], edges[:, 0]])
    starts = uv + d * normals / lengths[:, None]  # a point on each moved edge
    e1, e2 = edges[prev], edges
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    if np.any(np.abs(cross) < 1e-12):
        return uv
    diff = starts - starts[prev]
    t = (diff[:, 0] * e2[:, 1] - diff[:, 1] * e2[:, 0]) / cross
    out = starts[prev] + t[:, None] * e1  # where moved edges i - 1 and i meet
    if np.any(np.sum((out[nxt] - out) * edges, axis=1) <= 0.0):
        return uv
    return out


def _project_polygon(profile: CameraProfile, view: View, world: FloatArray) -> FloatArray:
    """Project a world polygon, clipped to the near plane; (0, 2) when all behind."""
    position, yaw_deg, pitch = view
    uv, depth = project_points(profile, position, yaw_deg, pitch, world)
    if np.all(depth >= NEAR_PLANE_M):
        return uv
    clipped = _clip_near(world, depth)
    if len(clipped) < 3:
        return np.zeros((0, 2), dtype=np.float64)
    uv, _ = project_points(profile, position, yaw_deg, pitch, clipped)
    return uv


def _pixel_box(frame: Frame, points: FloatArray) -> tuple[int, int, int, int] | None:
    """The whole-pixel box of points, cut to the frame; None when empty."""
    x0 = max(0, math.floor(float(points[:, 0].min())))
    y0 = max(0, math.floor(float(points[:, 1].min())))
    x1 = min(frame.shape[1], math.ceil(float(points[:, 0].max())))
    y1 = min(frame.shape[0], math.ceil(float(points[:, 1].max())))
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1, y1


def _visible_polygon(
    profile: CameraProfile,
    frame: Frame,
    view: View,
    world: FloatArray,
    uv: FloatArray | None = None,
    depth: FloatArray | None = None,
) -> FloatArray:
    """A world polygon in pixels: near-plane clipped, cut to a margin round the frame."""
    w, h = float(frame.shape[1]), float(frame.shape[0])
    if uv is None or depth is None:
        position, yaw_deg, pitch = view
        uv, depth = project_points(profile, position, yaw_deg, pitch, world)
    if np.any(depth < NEAR_PLANE_M):
        uv = _project_polygon(profile, view, world)
    if len(uv) >= 3 and (
        np.any(uv < (-w, -h)) or np.any(uv > (2.0 * w, 2.0 * h))
    ):  # keep fixed-point coordinates small; the margin hides the clip edges
        uv = _clip_rect(uv, -w, -h, 2.0 * w, 2.0 * h)
    return uv


def paint_polygons(
    profile: CameraProfile,
    frame: Frame,
    view: View,
    world: FloatArray,
    group: Sequence[tuple[slice, Colour]],
) -> None:
    """Draw convex polygons (``world`` rows, each with its colour), the first covering all.

    A small group (a distant one) is drawn supersampled, so that every pixel
    gets its exact coverage: anti-aliased polygon fills are off by a fraction of
    a pixel per edge, which matters when the target is 5 pixels tall. A large
    one is drawn with anti-aliased fills, inset by their measured overspill.

    Args:
        profile: The camera.
        frame: The BGR frame drawn into.
        view: The camera's position, yaw and gimbal pitch.
        world: Every polygon's vertices, (N, 3) world points on the ground.
        group: Each polygon's rows of ``world`` and its colour, in drawing order.
    """
    # One projection of every vertex; polygons crossing the near plane are redone.
    position, yaw_deg, pitch = view
    uv_all, depth = project_points(profile, position, yaw_deg, pitch, world)
    polys: list[tuple[FloatArray, Colour]] = []
    for rows, colour in group:
        uv = _visible_polygon(profile, frame, view, world[rows], uv_all[rows], depth[rows])
        if len(uv) >= 3:
            polys.append((uv, colour))
    if not polys:
        return
    box = _pixel_box(frame, np.vstack([uv for uv, _ in polys]))
    if box is None:
        return
    x0, y0, x1, y1 = box
    if max(x1 - x0, y1 - y0) <= _SUPERSAMPLE_MAX_PX:
        _paint_supersampled(frame, polys, x0, y0, x1, y1)
        return
    for uv, colour in polys:
        inset = _inset_convex(uv, _AA_GROWTH_PX)
        pts = np.rint((inset - 0.5) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillConvexPoly(frame, pts, colour, lineType=cv2.LINE_AA, shift=_SHIFT)


def _paint_supersampled(
    frame: Frame,
    polys: list[tuple[FloatArray, Colour]],
    x0: int,
    y0: int,
    x1: int,
    y1: int,
) -> None:
    """Draw polygons into frame[y0:y1, x0:x1] at exact coverage (box-filtered)."""
    n = _SUPERSAMPLE
    bw, bh = x1 - x0, y1 - y0
    colour = np.zeros((bh * n, bw * n, 3), dtype=np.uint8)
    cover = np.zeros((bh * n, bw * n), dtype=np.uint8)
    for k, (uv, bgr) in enumerate(polys):
        sub = (uv - np.array([x0, y0])) * n  # supersampled pixel coordinates
        pts = np.rint((sub - 0.5) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillConvexPoly(colour, pts, bgr, lineType=cv2.LINE_8, shift=_SHIFT)
        if k == 0:  # the plate covers all the others
            cv2.fillConvexPoly(cover, pts, 255, lineType=cv2.LINE_8, shift=_SHIFT)
    # Area averages: premultiplied colour and coverage of each output pixel.
    colour_px = cv2.resize(colour, (bw, bh), interpolation=cv2.INTER_AREA)
    keep = cv2.bitwise_not(cv2.resize(cover, (bw, bh), interpolation=cv2.INTER_AREA))
    roi = frame[y0:y1, x0:x1]
    keep3 = cv2.merge([keep, keep, keep])
    cv2.add(cv2.multiply(roi, keep3, scale=1.0 / 255.0), colour_px, dst=roi)


@functools.lru_cache(maxsize=64)
def _gain_lut(gains: tuple[float, float, float]) -> Frame:
    """The (1, 256, 3) LUT that multiplies each BGR channel by its gain (read-only)."""
    levels = np.arange(256, dtype=np.float64)
    lut = np.stack([np.clip(levels * g + 0.5, 0, 255) for g in gains], axis=1)
    out = lut.astype(np.uint8).reshape(1, 256, 3)
    out.flags.writeable = False
    return out


def _coverage(local: FloatArray, bw: int, bh: int) -> Frame:
    """A polygon's coverage (0..255) of each pixel of its (bw, bh) box."""
    if max(bw, bh) <= _SUPERSAMPLE_MAX_PX:
        n = _SUPERSAMPLE
        fine = np.zeros((bh * n, bw * n), dtype=np.uint8)
        pts = np.rint((local * n - 0.5) * (1 << _SHIFT)).astype(np.int32)
        cv2.fillConvexPoly(fine, pts, 255, lineType=cv2.LINE_8, shift=_SHIFT)
        small = cv2.resize(fine, (bw, bh), interpolation=cv2.INTER_AREA)
        return np.asarray(small, dtype=np.uint8)  # uint8 already: no copy, typed
    cover = np.zeros((bh, bw), dtype=np.uint8)
    inset = _inset_convex(local, _AA_GROWTH_PX)
    pts = np.rint((inset - 0.5) * (1 << _SHIFT)).astype(np.int32)
    cv2.fillConvexPoly(cover, pts, 255, lineType=cv2.LINE_AA, shift=_SHIFT)
    return cover


def tint_polygon(profile: CameraProfile, frame: Frame, view: View, tint: Tint) -> None:
    """Multiply what lies under a convex ground polygon by its gains, by coverage.

    Args:
        profile: The camera.
        frame: The BGR frame tinted in place.
        view: The camera's position, yaw and gimbal pitch.
        tint: The polygon (ground metres) and its per-channel gains.
    """
    flat = np.array(tint.polygon, dtype=np.float64)
    world = np.column_stack([flat, np.zeros(len(flat))])
    uv = _visible_polygon(profile, frame, view, world)
    if len(uv) < 3:
        return
    box = _pixel_box(frame, uv)
    if box is None:
        return
    x0, y0, x1, y1 = box
    cover = _coverage(uv - np.array([x0, y0]), x1 - x0, y1 - y0)
    roi = frame[y0:y1, x0:x1]
    # Where the cover is whole, a LUT of the gains (the bulk of a large shadow,
    # cheap); only the partly covered edge pixels are blended one by one.
    tinted = cv2.LUT(roi, _gain_lut(tint.gains))
    cv2.copyTo(tinted, cv2.inRange(cover, 255, 255), roi)
    edge = cv2.findNonZero(cv2.inRange(cover, 1, 254))
    if edge is not None:
        xy = np.asarray(edge, dtype=np.intp).reshape(-1, 2)
        xs, ys = xy[:, 0], xy[:, 1]
        alpha = cover[ys, xs].astype(np.float32)[:, None] * np.float32(1.0 / 255.0)
        before = roi[ys, xs].astype(np.float32)
        after = tinted[ys, xs].astype(np.float32)
        roi[ys, xs] = np.rint(before + alpha * (after - before)).astype(np.uint8)
