"""Bounding-box geometry: the paper's equations 1-8 and an exact pinhole model.

The paper (Piponidis et al., Section III) turns the detector's bounding box into the
target's bearing and distance:

1. centre ``(cx, cy) = ((xmin + xmax) / 2, (ymin + ymax) / 2)``
2. pixel offsets ``HPDist = cx - W/2`` (positive right), ``VPDist = H/2 - cy``
   (positive above the centre, i.e. further ahead)
3. ``θ = HFOV · HPDist / W``  (horizontal angle, degrees, positive right)
4. ``φ = VFOV · VPDist / H``  (vertical angle, degrees, positive up)
5. ``ω = φ + α`` with α the gimbal angle from the vertical (``α = 90 + pitch``)
6. ``d1 = h · tan ω``  (horizontal distance ahead)
7. ``d2 = d1 / cos θ``  (horizontal distance to the target)
8. ``Vp = (D2 - D1) / T + Vd``  (platform speed from two distances T seconds apart)

Equations 3 and 4 are a *linear* angle model: pixel offset proportional to angle.
A real lens is a pinhole: ``angle = atan(offset / f)``. `estimate_linear` keeps the
paper's model exactly as published; `estimate_exact` is the exact pinhole model,
which recovers the true ground position of the target and is the reference in the
property tests. Where the two differ, `linear_angle_error_deg` gives the bound.

Sign conventions of `TargetEstimate` follow the paper: θ is the horizontal image
angle (positive right), φ the vertical one (positive up), d1 is signed (negative
when the target is behind the UAV), d2 = d1 / cos θ carries d1's sign. Note that
d2 is the paper's quantity, not the true range: near the nadir (ω ≈ 0) it loses
the lateral offset. `relative_position` gives the true (forward, right) offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.core.camera import CameraProfile
from hil.core.errors import BBoxError

__all__ = [
    "BBox",
    "TargetEstimate",
    "bbox_centre",
    "complete_corner_box",
    "complete_cut_box",
    "complete_overfilled_box",
    "estimate_exact",
    "estimate_linear",
    "far_edge_centre",
    "linear_angle_error_deg",
    "pixel_offset_m",
    "pixel_offsets",
    "platform_speed",
    "relative_position",
    "target_extent_px",
    "uncut_axes",
    "validate_bbox",
]

#: ω is kept below the horizon by this margin so that tan ω stays finite.
_MAX_OMEGA_DEG = 89.0


@dataclass(frozen=True, slots=True)
class BBox:
    """An axis-aligned bounding box in pixels (xmin < xmax, ymin < ymax)."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float


@dataclass(frozen=True, slots=True)
class TargetEstimate:
    """Where the target is, from one bounding box.

    Attributes:
        theta_deg: θ, horizontal angle to the target, positive right.
        phi_deg: φ, vertical angle of the target from the image centre, positive up.
        omega_deg: ω = φ + α, angle of the line of sight from the vertical.
        d1_m: Horizontal distance ahead (signed).
        d2_m: Horizontal distance to the target, d1 / cos θ (signed like d1).
        h_m: Height above the platform used for the estimate.
        platform_speed_mps: Vp of equation 8 (0 until two estimates exist).
    """

    theta_deg: float
    phi_deg: float
    omega_deg: float
    d1_m: float
    d2_m: float
    h_m: float
    platform_speed_mps: float = 0.0


def validate_bbox(bbox: BBox, profile: CameraProfile) -> None:
    """Check that a bounding box is usable by the geometry.

    Args:
        bbox: The box.
        profile: The camera whose image it lies in.

    Raises:
        BBoxError: A value is NaN or infinite, outside the image, or the box is
            empty (xmax <= xmin or ymax <= ymin). The error names the value.
    """
    limits = {
        "xmin": profile.width,
        "xmax": profile.width,
        "ymin": profile.height,
        "ymax": profile.height,
    }
    for field, limit in limits.items():
        value = getattr(bbox, field)
        if not isinstance(value, float | int) or not math.isfinite(value):
            raise BBoxError(field, value, "a finite number of pixels")
        if not 0.0 <= value <= limit:
            raise BBoxError(field, value, f"a pixel coordinate in [0, {limit}]")
    if bbox.xmax <= bbox.xmin:
        raise BBoxError("xmax", bbox.xmax, f"greater than xmin={bbox.xmin!r}")
    if bbox.ymax <= bbox.ymin:
        raise BBoxError("ymax", bbox.ymax, f"greater than ymin={bbox.ymin!r}")


def bbox_centre(bbox: BBox) -> tuple[float, float]:
    """Equation 1: the centre of the bounding box."""
    return ((bbox.xmin + bbox.xmax) / 2.0, (bbox.ymin + bbox.ymax) / 2.0)


def _cut_sides(
    bbox: BBox, profile: CameraProfile, margin_px: float
) -> tuple[tuple[bool, bool], tuple[bool, bool]]:
    """Which image borders the box touches: ``((left, right), (top, bottom))``."""
    cut_u = (bbox.xmin <= margin_px, bbox.xmax >= profile.width - margin_px)
    cut_v = (bbox.ymin <= margin_px, bbox.ymax >= profile.height - margin_px)
    return cut_u, cut_v


def uncut_axes(bbox: BBox, profile: CameraProfile, margin_px: float) -> tuple[bool, bool]:
    """Whether the box touches neither border along u, and neither along v.

    The centre along an uncut axis is a measurement even when the other axis
    cannot be completed (`complete_cut_box` returns None): below 0.73-1.03 m the
    60 cm helipad overfills a 16:9 frame along v while u still holds it whole, and
    its u centre still gives the lateral offset.

    Args:
        bbox: The detector's box.
        profile: Its camera.
        margin_px: A box edge within this many pixels of a border touches it.

    Returns:
        ``(u_uncut, v_uncut)``.
    """
    cut_u, cut_v = _cut_sides(bbox, profile, margin_px)
    return not any(cut_u), not any(cut_v)


def complete_cut_box(
    bbox: BBox, profile: CameraProfile, margin_px: float, omega_deg: float
) -> BBox | None:
    """The box of the whole target when an image border cuts it on one side.

    A box that touches a border shows the target's far edge only, so its centre
    lies too close to the image centre, by half of what is cut away. The target is
    square, and the axis-aligned box of a square has the same extent along both
    axes whatever its heading, so the uncut axis gives the cut one's extent (scaled
    by the pixel aspect ``fy/fx`` and by ``cos ω``, the foreshortening of a level
    square seen ``ω`` from the vertical). The completed box is returned shrunk
    about its centre so that it stays inside the image (the geometry reads only
    the centre).

    Args:
        bbox: The detector's box.
        profile: Its camera.
        margin_px: A box edge within this many pixels of a border touches it.
        omega_deg: ω of the uncompleted box (the foreshortening angle).

    Returns:
        The box unchanged when it touches no border; the completed box when one
        axis is cut on one side; None when the centre cannot be known (an axis cut
        on both sides, both axes cut, or a completed centre outside the image).
    """
    cut_u, cut_v = _cut_sides(bbox, profile, margin_px)
    if not any(cut_u) and not any(cut_v):
        return bbox
    if sum(cut_u) + sum(cut_v) > 1:  # both sides of an axis, or a corner
        return None
    # Extent along v of a level square whose extent along u is 1 pixel.
    v_per_u = profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))
    xmin, ymin, xmax, ymax = bbox.xmin, bbox.ymin, bbox.xmax, bbox.ymax
    if any(cut_v):
        extent = max(ymax - ymin, (xmax - xmin) * v_per_u)
        ymin, ymax = (ymax - extent, ymax) if cut_v[0] else (ymin, ymin + extent)
    else:
        extent = max(xmax - xmin, (ymax - ymin) / v_per_u)
        xmin, xmax = (xmax - extent, xmax) if cut_u[0] else (xmin, xmin + extent)
    cu, cv = (xmin + xmax) / 2.0, (ymin + ymax) / 2.0
    half_u = min(cu, profile.width - cu, (xmax - xmin) / 2.0)
    half_v = min(cv, profile.height - cv, (ymax - ymin) / 2.0)
    if half_u <= 0.0 or half_v <= 0.0:
        return None
    return BBox(cu - half_u, cv - half_v, cu + half_u, cv + half_v)


def complete_overfilled_box(
    bbox: BBox,
    profile: CameraProfile,
    margin_px: float,
    omega_deg: float,
    centre_row: float | None,
) -> BBox | None:
    """The box of the whole target overfilling the view along v, from its centre row.

    Below 0.73-1.03 m (by the pad's heading) the helipad is cut at both the top
    and the bottom of the view, and no box says where along v its centre is; a
    square turned 45 degrees even keeps its side corners, and so its whole u
    extent, on its centre row wherever that row is. The colour mask's leftmost
    and rightmost pixels give that row (``centre_row``,
    `hil.detect.hsv.extreme_rows_centre`); with u uncut, the box about it has the
    u extent along v too (scaled as in `complete_cut_box`), shrunk about its
    centre to stay inside the image.

    Args:
        bbox: The detector's box.
        profile: Its camera.
        margin_px: A box edge within this many pixels of a border touches it.
        omega_deg: ω of the uncompleted box (the foreshortening angle).
        centre_row: The centre's row from the mask, or None.

    Returns:
        The completed box, or None unless the box is cut at both sides of v and at
        neither of u and the row lies inside the image (any other box is
        `complete_cut_box`'s).
    """
    cut_u, cut_v = _cut_sides(bbox, profile, margin_px)
    if centre_row is None or any(cut_u) or not all(cut_v):
        return None
    if not math.isfinite(centre_row) or not 0.0 < centre_row < profile.height:
        return None
    v_per_u = profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))
    cu, cv = (bbox.xmin + bbox.xmax) / 2.0, centre_row
    half_u = (bbox.xmax - bbox.xmin) / 2.0
    half_v = min(cv, profile.height - cv, half_u * v_per_u)
    if half_u <= 0.0 or half_v <= 0.0:
        return None
    return BBox(cu - half_u, cv - half_v, cu + half_u, cv + half_v)


def v_per_u(profile: CameraProfile, omega_deg: float) -> float:
    """Pixels along v per pixel along u of a level square's box seen at ``omega_deg``.

    The focal lengths' ratio times the foreshortening ``cos ω`` (as in
    `complete_cut_box`).
    """
    return profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))


def target_extent_px(
    bbox: BBox, profile: CameraProfile, margin_px: float, omega_deg: float
) -> float | None:
    """The target's whole extent along u in pixels, from an axis no border cuts, or None.

    The axis-aligned box of a level square has the same extent along both axes
    (along v scaled as in `complete_cut_box`), so either uncut axis gives it.
    """
    u_uncut, v_uncut = uncut_axes(bbox, profile, margin_px)
    v_per_u = profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))
    extents = []
    if u_uncut:
        extents.append(bbox.xmax - bbox.xmin)
    if v_uncut:
        extents.append((bbox.ymax - bbox.ymin) / v_per_u)
    return max(extents) if extents else None


def complete_corner_box(
    bbox: BBox, profile: CameraProfile, margin_px: float, omega_deg: float, extent_u_px: float
) -> BBox | None:
    """The box of the whole target when a corner of the image cuts it, from a known extent.

    A target sliding out of a low camera's view leaves a box cut by one border
    along each axis; its two far edges still show where it is once its extent is
    known (``extent_u_px``: the extent along u last measured whole, scaled to the
    height now by the caller). Each axis is completed from its far edge, at least
    to what the box shows.

    Args:
        bbox: The detector's box.
        profile: Its camera.
        margin_px: A box edge within this many pixels of a border touches it.
        omega_deg: ω of the uncompleted box (the foreshortening angle).
        extent_u_px: The whole target's extent along u, in pixels.

    Returns:
        The completed box (shrunk about its centre to stay inside the image), or
        None when the box is not cut at exactly one side of each axis or its
        completed centre falls outside the image.
    """
    cut_u, cut_v = _cut_sides(bbox, profile, margin_px)
    if sum(cut_u) != 1 or sum(cut_v) != 1:
        return None
    v_per_u = profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))
    xmin, ymin, xmax, ymax = bbox.xmin, bbox.ymin, bbox.xmax, bbox.ymax
    ext_u = max(xmax - xmin, extent_u_px)
    ext_v = max(ymax - ymin, extent_u_px * v_per_u)
    xmin, xmax = (xmax - ext_u, xmax) if cut_u[0] else (xmin, xmin + ext_u)
    ymin, ymax = (ymax - ext_v, ymax) if cut_v[0] else (ymin, ymin + ext_v)
    cu, cv = (xmin + xmax) / 2.0, (ymin + ymax) / 2.0
    half_u = min(cu, profile.width - cu, ext_u / 2.0)
    half_v = min(cv, profile.height - cv, ext_v / 2.0)
    if half_u <= 0.0 or half_v <= 0.0:
        return None
    return BBox(cu - half_u, cv - half_v, cu + half_u, cv + half_v)


def far_edge_centre(
    bbox: BBox, profile: CameraProfile, margin_px: float, omega_deg: float, extent_u_px: float
) -> tuple[float | None, float | None]:
    """The whole target's centre ``(u, v)`` in pixels from its far edges, per axis.

    Below the land height a platform that stops leaves the low view by an edge or
    a corner; the edge that stays inside the image (the far one) and the extent
    last measured whole (``extent_u_px``, scaled to the height now) still place
    its centre, which may then lie outside the image (unlike
    `complete_corner_box`, which must hand the estimate a box inside it). An axis
    no border cuts gives the box's own centre; one cut at both sides (overfilled)
    gives None.
    """
    cut_u, cut_v = _cut_sides(bbox, profile, margin_px)
    v_per_u = profile.fy / profile.fx * math.cos(math.radians(min(abs(omega_deg), _MAX_OMEGA_DEG)))

    def centre(lo: float, hi: float, cut: tuple[bool, bool], ext: float) -> float | None:
        ext = max(hi - lo, ext)
        if cut == (False, False):
            return (lo + hi) / 2.0
        if cut == (True, False):
            return hi - ext / 2.0
        if cut == (False, True):
            return lo + ext / 2.0
        return None

    return (
        centre(bbox.xmin, bbox.xmax, cut_u, extent_u_px),
        centre(bbox.ymin, bbox.ymax, cut_v, extent_u_px * v_per_u),
    )


def pixel_offset_m(
    centre: tuple[float | None, float | None],
    profile: CameraProfile,
    gimbal_pitch_deg: float,
    h_m: float,
) -> tuple[float | None, float | None]:
    """The ``(forward, right)`` ground offset (metres) of a pixel, per known axis.

    The pinhole ray through the pixel, tilted by the gimbal's pitch, met with the
    ground ``h_m`` below (exact, like `hil.core.camera.ground_point_of_pixel`;
    it serves where no box inside the image can be had for `relative_position`).
    An axis without a coordinate gives None; without v the ray is taken at the
    image's middle row.
    """
    u, v = centre
    tilt = math.radians(90.0 + gimbal_pitch_deg)  # 0 when the camera looks straight down
    up = math.atan((profile.cy - v) / profile.fy) if v is not None else 0.0
    limit = math.radians(_MAX_OMEGA_DEG)
    along = max(-limit, min(limit, tilt + up))  # the ray's angle from the vertical
    forward = h_m * math.tan(along) if v is not None else None
    # The ray (a, b, 1) meets the ground at h / (cos t + b sin t) = h cos(up) / cos(along).
    scale = h_m * math.cos(up) / math.cos(along)
    right = scale * (u - profile.cx) / profile.fx if u is not None else None
    return forward, right


def pixel_offsets(centre: tuple[float, float], profile: CameraProfile) -> tuple[float, float]:
    """Equation 2: ``(HPDist, VPDist)``, positive right and up, in pixels."""
    return (centre[0] - profile.width / 2.0, profile.height / 2.0 - centre[1])


def _alpha_deg(gimbal_pitch_deg: float) -> float:
    """The paper's α: gimbal angle from the vertical (0 = straight down)."""
    return 90.0 + gimbal_pitch_deg


def _distances(omega_deg: float, theta_deg: float, h_m: float) -> tuple[float, float]:
    """Equations 6 and 7, with ω kept below the horizon."""
    omega = math.radians(min(omega_deg, _MAX_OMEGA_DEG))
    d1 = h_m * math.tan(omega)
    return d1, d1 / math.cos(math.radians(theta_deg))


def estimate_linear(
    bbox: BBox, profile: CameraProfile, gimbal_pitch_deg: float, h_m: float
) -> TargetEstimate:
    """Equations 1-7 exactly as the paper writes them (linear angle model).

    Args:
        bbox: Detector bounding box.
        profile: Camera profile.
        gimbal_pitch_deg: Gimbal pitch (DJI, -90 down).
        h_m: Height of the camera above the platform.

    Returns:
        The estimate (platform speed 0; see `platform_speed`).

    Raises:
        BBoxError: The box is unusable.
    """
    validate_bbox(bbox, profile)
    hp, vp = pixel_offsets(bbox_centre(bbox), profile)
    theta = profile.hfov_deg * hp / profile.width
    phi = profile.vfov_deg * vp / profile.height
    omega = phi + _alpha_deg(gimbal_pitch_deg)
    d1, d2 = _distances(omega, theta, h_m)
    return TargetEstimate(theta, phi, omega, d1, d2, h_m)


def estimate_exact(
    bbox: BBox, profile: CameraProfile, gimbal_pitch_deg: float, h_m: float
) -> TargetEstimate:
    """Equations 1-7 with the exact pinhole angles in place of eqs. 3-4.

    θ = atan(HPDist / fx) and φ = atan(VPDist / fy) are the exact angles of the
    bbox centre's ray; equations 5 and 6 are then exact, so d1 is the true forward
    distance, and `relative_position` recovers the true lateral offset as well.
    θ keeps the paper's meaning (the horizontal image angle), so both models feed
    the policy the same kind of observation.

    Args:
        bbox: Detector bounding box.
        profile: Camera profile.
        gimbal_pitch_deg: Gimbal pitch (DJI, -90 down).
        h_m: Height of the camera above the platform.

    Returns:
        The estimate (platform speed 0; see `platform_speed`).

    Raises:
        BBoxError: The box is unusable.
    """
    validate_bbox(bbox, profile)
    hp, vp = pixel_offsets(bbox_centre(bbox), profile)
    theta = math.degrees(math.atan(hp / profile.fx))
    phi = math.degrees(math.atan(vp / profile.fy))
    omega = phi + _alpha_deg(gimbal_pitch_deg)
    d1, d2 = _distances(omega, theta, h_m)
    return TargetEstimate(theta, phi, omega, d1, d2, h_m)


def relative_position(estimate: TargetEstimate) -> tuple[float, float]:
    """The target's ``(forward, right)`` offset from the UAV, metres, level body frame.

    The ray of the bbox centre has camera direction ``(tan θ, -tan φ, 1)``; its
    downward component in the level body frame is ``cos ω / cos φ``. Scaling the ray
    to the height h gives ``forward = h·tan ω = d1`` and
    ``right = h·tan θ·cos φ / cos ω``. Exact for `estimate_exact`; for
    `estimate_linear` it is the same reading of the paper's angles.

    Args:
        estimate: A target estimate.

    Returns:
        ``(forward, right)`` in metres.
    """
    omega = math.radians(min(estimate.omega_deg, _MAX_OMEGA_DEG))
    right = (
        estimate.h_m
        * math.tan(math.radians(estimate.theta_deg))
        * math.cos(math.radians(estimate.phi_deg))
        / math.cos(omega)
    )
    return (estimate.d1_m, right)


def platform_speed(d2_prev_m: float, d2_now_m: float, dt_s: float, drone_speed_mps: float) -> float:
    """Equation 8: ``Vp = (D2 - D1) / T + Vd``.

    Args:
        d2_prev_m: Distance to the target at the earlier frame (D1).
        d2_now_m: Distance to the target now (D2).
        dt_s: Time between the two frames (T), > 0.
        drone_speed_mps: The UAV's speed towards the target over that time (Vd).

    Returns:
        The platform's speed away from the UAV, m/s.
    """
    if dt_s <= 0.0:
        raise ValueError(f"dt_s={dt_s!r}, expected > 0")
    return (d2_now_m - d2_prev_m) / dt_s + drone_speed_mps


def linear_angle_error_deg(offset_px: float, size_px: int, fov_deg: float) -> float:
    """How far the paper's linear angle (eqs. 3-4) is from the exact pinhole angle.

    For a pixel offset ``o`` from the centre on an axis of ``S`` pixels and field of
    view ``F``, the linear model says ``F·o/S`` and the pinhole says
    ``atan(2·o·tan(F/2)/S)``. The two agree at the centre (o = 0) and at the image
    edge (|o| = S/2); in between the error is

        e(o) = | F·o/S - atan(2·o·tan(F/2)/S) |   (degrees),

    which is the exact bound used by the property tests. For the Mavic Air live view
    it peaks at about 2.0° horizontally (72.5° HFOV) and 0.45° vertically.

    Args:
        offset_px: Pixel offset from the image centre.
        size_px: Image size along that axis.
        fov_deg: Field of view along that axis.

    Returns:
        The absolute angle error in degrees.
    """
    linear = fov_deg * offset_px / size_px
    exact = math.degrees(
        math.atan(2.0 * offset_px * math.tan(math.radians(fov_deg) / 2.0) / size_px)
    )
    return abs(linear - exact)
