"""The red target's true image box: where the renderer draws it, as a rectangle.

`render_target_bbox` is the one implementation, used by everything that wants the
truth without rendering: the training environments (their detection model starts
from it), the detector benchmarks and calibration, and the tests that judge the
detector against it. It follows the renderer's own geometry (`hil.sim.render`): the
same clamping of the camera height and gimbal pitch, the exact pinhole of
`hil.core.camera.project_points`, the target square clipped against the camera's
near plane, projected, clipped to the image, and dropped when what is left has no
area.

It works on plain floats (four corners), which is several times cheaper than numpy
on arrays this small; the training loop calls it once per world and decision.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hil.core.camera import CameraProfile
from hil.sim.platform import TARGET_SIZE_M

__all__ = [
    "MIN_CAMERA_HEIGHT_M",
    "NEAR_PLANE_M",
    "PlatformPose",
    "clip_near",
    "clip_to_rect",
    "ground_polygon_bbox",
    "render_target_bbox",
]

#: The camera is rendered at least this high (a landed UAV must not break the view).
MIN_CAMERA_HEIGHT_M = 0.05
#: Near clipping plane, metres along the optical axis.
NEAR_PLANE_M = 0.01
#: Below this depth a projection divides by this instead (as `project_points`).
_MIN_DEPTH = 1e-12

_HALF = TARGET_SIZE_M / 2.0
#: The target's corners in platform coordinates (a along the heading, b to its left).
_CORNERS = ((-_HALF, -_HALF), (_HALF, -_HALF), (_HALF, _HALF), (-_HALF, _HALF))

Point = tuple[float, float]
Point3 = tuple[float, float, float]
Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class PlatformPose:
    """Pose of the landing platform on the ground.

    Attributes:
        x: Centre east, metres (world ENU).
        y: Centre north, metres.
        heading_deg: Heading, degrees counter-clockwise from world +x.
    """

    x: float
    y: float
    heading_deg: float


def clip_near(points: list[Point3], depths: list[float]) -> list[Point3]:
    """Clip a polygon to the half-space in front of the near plane (Sutherland-Hodgman).

    Depth along the optical axis is affine in position, so an edge is cut where its
    interpolated depth equals `NEAR_PLANE_M`. The renderer clips with it too.

    Args:
        points: The polygon's vertices (world or camera coordinates).
        depths: Each vertex's depth along the optical axis.

    Returns:
        The vertices of the part in front of the plane.
    """
    out: list[Point3] = []
    n = len(points)
    for i in range(n):
        p, q = points[i], points[(i + 1) % n]
        dp, dq = depths[i], depths[(i + 1) % n]
        if dp >= NEAR_PLANE_M:
            out.append(p)
        if (dp >= NEAR_PLANE_M) != (dq >= NEAR_PLANE_M):
            t = (NEAR_PLANE_M - dp) / (dq - dp)
            out.append(
                (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]), p[2] + t * (q[2] - p[2]))
            )
    return out


def clip_to_rect(poly: list[Point], x0: float, y0: float, x1: float, y1: float) -> list[Point]:
    """Clip a 2-D polygon to an axis-aligned rectangle (Sutherland-Hodgman).

    The renderer clips its large polygons with it too (`hil.sim.render`).
    """
    for axis, bound, keep_less in ((0, x0, False), (0, x1, True), (1, y0, False), (1, y1, True)):
        if not poly:
            break
        poly = _clip_edge(poly, axis, bound, keep_less)
    return poly


def _clip_edge(poly: list[Point], axis: int, bound: float, keep_less: bool) -> list[Point]:
    """One Sutherland-Hodgman pass of a 2-D polygon against ``p[axis] <= / >= bound``."""
    out: list[Point] = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        p_in = p[axis] <= bound if keep_less else p[axis] >= bound
        q_in = q[axis] <= bound if keep_less else q[axis] >= bound
        if p_in:
            out.append(p)
        if p_in != q_in:
            t = (bound - p[axis]) / (q[axis] - p[axis])
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def render_target_bbox(
    profile: CameraProfile,
    camera_position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    platform: PlatformPose,
) -> Box | None:
    """The true image bounding box of the red target, clipped to the image.

    Args:
        profile: Camera profile.
        camera_position: Camera centre in world metres.
        yaw_deg: Camera yaw, degrees CCW from world +x.
        gimbal_pitch_deg: Gimbal pitch, 0 level, -90 straight down.
        platform: Platform pose.

    Returns:
        ``(xmin, ymin, xmax, ymax)`` in pixels, or None when no part of the target
        is in the image.
    """
    h = math.radians(platform.heading_deg)
    c, s = math.cos(h), math.sin(h)
    corners = [(platform.x + c * a - s * b, platform.y + s * a + c * b) for a, b in _CORNERS]
    return ground_polygon_bbox(profile, camera_position, yaw_deg, gimbal_pitch_deg, corners)


def ground_polygon_bbox(
    profile: CameraProfile,
    camera_position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    polygon: Sequence[Point],
) -> Box | None:
    """The image bounding box of a convex polygon on the ground, clipped to the image.

    The geometry of `render_target_bbox` (which calls it with the target's corners)
    for any convex polygon on z = 0: the scene objects' boxes
    (`hil.sim.scene_objects.object_boxes`) use it too.

    Args:
        profile: Camera profile.
        camera_position: Camera centre in world metres.
        yaw_deg: Camera yaw, degrees CCW from world +x.
        gimbal_pitch_deg: Gimbal pitch, 0 level, -90 straight down.
        polygon: Its vertices in order, world (east, north) metres.

    Returns:
        ``(xmin, ymin, xmax, ymax)`` in pixels, or None when no part of it is in
        the image.
    """
    x, y, z = (float(c) for c in camera_position)
    z = max(z, MIN_CAMERA_HEIGHT_M)
    pitch = min(0.0, max(-90.0, float(gimbal_pitch_deg)))
    psi, p = math.radians(yaw_deg), math.radians(pitch)
    cpsi, spsi, cp, sp = math.cos(psi), math.sin(psi), math.cos(p), math.sin(p)
    # Camera frame (hil.core.camera.camera_rotation): x right, y down, z optical axis.
    cam: list[Point3] = []
    for wx, wy in polygon:
        rx = wx - x
        ry = wy - y
        ground = rx * cpsi + ry * spsi
        cam.append((rx * spsi - ry * cpsi, sp * ground + cp * z, cp * ground - sp * z))
    if any(depth < NEAR_PLANE_M for _, _, depth in cam):
        cam = clip_near(cam, [depth for _, _, depth in cam])
        if len(cam) < 3:
            return None
    fx, fy, cx, cy = profile.fx, profile.fy, profile.cx, profile.cy
    uv: list[Point] = []
    for cx_, cy_, depth in cam:
        d = _MIN_DEPTH if abs(depth) < _MIN_DEPTH else depth
        uv.append((fx * cx_ / d + cx, fy * cy_ / d + cy))
    width, height = float(profile.width), float(profile.height)
    us = [q[0] for q in uv]
    vs = [q[1] for q in uv]
    if not (min(us) >= 0.0 and max(us) <= width and min(vs) >= 0.0 and max(vs) <= height):
        # Clipping leaves a polygon wholly inside unchanged: only clip what sticks out.
        uv = clip_to_rect(uv, 0.0, 0.0, width, height)
        us = [q[0] for q in uv]
        vs = [q[1] for q in uv]
    if len(uv) < 3:
        return None
    n = len(uv)
    area = 0.5 * abs(
        sum(uv[k][0] * uv[(k + 1) % n][1] - uv[k][1] * uv[(k + 1) % n][0] for k in range(n))
    )
    if area <= 1e-9:
        return None
    return (min(us), min(vs), max(us), max(vs))
