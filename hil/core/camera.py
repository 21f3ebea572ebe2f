"""Camera profiles and the exact pinhole camera model.

Conventions (see ``docs/conventions.md``):

* World frame: ENU metres, x east, y north, z up; the ground and the platform top
  are the plane z = 0.
* UAV yaw: degrees counter-clockwise from world +x (REP 103). The gimbal follows the
  body yaw, so the camera's yaw is the UAV's.
* Gimbal pitch: DJI convention, degrees, 0 = level, -90 = straight down.
* Camera optical frame: OpenCV, x right, y down, z along the optical axis.
* Pixels: (u, v) with u to the right and v downwards, origin at the top-left corner,
  pixel centres at integer + 0.5 (so the image centre is exactly (W/2, H/2)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.core.errors import CameraProfileError

__all__ = [
    "MAVIC_AIR_LIVE",
    "PROFILES",
    "CameraProfile",
    "camera_rotation",
    "ground_homography",
    "ground_point_of_pixel",
    "profile_by_name",
    "project_points",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class CameraProfile:
    """An ideal pinhole camera: image size and fields of view.

    Attributes:
        name: Short name used in scenario files (``[camera] profile``).
        width: Image width in pixels.
        height: Image height in pixels.
        hfov_deg: Horizontal field of view, degrees.
        vfov_deg: Vertical field of view, degrees.
    """

    name: str
    width: int
    height: int
    hfov_deg: float
    vfov_deg: float

    def __post_init__(self) -> None:
        if not isinstance(self.width, int) or self.width < 16:
            raise CameraProfileError("width", self.width, "an integer of at least 16 pixels")
        if not isinstance(self.height, int) or self.height < 16:
            raise CameraProfileError("height", self.height, "an integer of at least 16 pixels")
        for field in ("hfov_deg", "vfov_deg"):
            value = getattr(self, field)
            if not (isinstance(value, float | int) and 1.0 <= value <= 170.0):
                raise CameraProfileError(field, value, "degrees in [1, 170]")

    @classmethod
    def from_diagonal_fov(
        cls,
        name: str,
        width: int,
        height: int,
        diagonal_fov_deg: float,
        sensor_aspect: tuple[int, int] = (4, 3),
    ) -> CameraProfile:
        """Build a profile from a lens's diagonal FOV on a sensor, cropped to the image.

        The crop keeps the full sensor width when the image is wider than the sensor
        (a 16:9 video crop of a 4:3 sensor) and the full height otherwise.

        Args:
            name: Profile name.
            width: Image width in pixels.
            height: Image height in pixels.
            diagonal_fov_deg: Diagonal FOV of the full sensor, degrees.
            sensor_aspect: Sensor aspect ratio (width, height).

        Returns:
            The profile.
        """
        if not 1.0 <= diagonal_fov_deg <= 170.0:
            raise CameraProfileError("diagonal_fov_deg", diagonal_fov_deg, "degrees in [1, 170]")
        sw, sh = sensor_aspect
        half_diag = math.tan(math.radians(diagonal_fov_deg) / 2.0)
        diag = math.hypot(sw, sh)
        tan_half_w = half_diag * sw / diag
        tan_half_h = half_diag * sh / diag
        if width / height >= sw / sh:
            tan_half_h = tan_half_w * height / width
        else:
            tan_half_w = tan_half_h * width / height
        return cls(
            name=name,
            width=width,
            height=height,
            hfov_deg=math.degrees(2.0 * math.atan(tan_half_w)),
            vfov_deg=math.degrees(2.0 * math.atan(tan_half_h)),
        )

    @property
    def fx(self) -> float:
        """Horizontal focal length in pixels."""
        return (self.width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy(self) -> float:
        """Vertical focal length in pixels."""
        return (self.height / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def cx(self) -> float:
        """Principal point, u."""
        return self.width / 2.0

    @property
    def cy(self) -> float:
        """Principal point, v."""
        return self.height / 2.0

    def intrinsics(self) -> FloatArray:
        """Return the 3x3 intrinsic matrix K."""
        return np.array(
            [[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]],
            dtype=np.float64,
        )


#: DJI Mavic Air live view: 85 deg diagonal FOV on a 4:3 sensor, 16:9 crop, 1280x720.
MAVIC_AIR_LIVE = CameraProfile.from_diagonal_fov("mavic-air-live", 1280, 720, 85.0, (4, 3))

#: DJI Mavic Air, full 4:3 sensor at 960x720 (for logs recorded in 4:3 mode).
MAVIC_AIR_4_3 = CameraProfile.from_diagonal_fov("mavic-air-4x3", 960, 720, 85.0, (4, 3))

PROFILES: dict[str, CameraProfile] = {p.name: p for p in (MAVIC_AIR_LIVE, MAVIC_AIR_4_3)}


def profile_by_name(name: str) -> CameraProfile:
    """Look up a built-in camera profile.

    Args:
        name: A key of `PROFILES`.

    Returns:
        The profile.

    Raises:
        CameraProfileError: The name is unknown.
    """
    try:
        return PROFILES[name]
    except KeyError:
        raise CameraProfileError("name", name, f"one of {sorted(PROFILES)}") from None


def camera_rotation(yaw_deg: float, gimbal_pitch_deg: float) -> FloatArray:
    """World-from-camera rotation; columns are the camera's x, y, z axes in world.

    Args:
        yaw_deg: Camera (= UAV) yaw, degrees CCW from world +x.
        gimbal_pitch_deg: Gimbal pitch, 0 level, -90 straight down.

    Returns:
        A 3x3 rotation matrix R with ``p_world = R @ p_camera + position``.
    """
    psi = math.radians(yaw_deg)
    p = math.radians(gimbal_pitch_deg)
    forward = np.array([math.cos(psi), math.sin(psi), 0.0])
    up = np.array([0.0, 0.0, 1.0])
    right = np.array([math.sin(psi), -math.cos(psi), 0.0])
    z_c = math.cos(p) * forward + math.sin(p) * up
    y_c = math.sin(p) * forward - math.cos(p) * up
    return np.column_stack([right, y_c, z_c])


def project_points(
    profile: CameraProfile,
    position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    points: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Project world points through the exact pinhole camera.

    Args:
        profile: Camera profile.
        position: Camera centre in world metres.
        yaw_deg: Camera yaw.
        gimbal_pitch_deg: Gimbal pitch.
        points: (N, 3) world points.

    Returns:
        ``(uv, depth)``: (N, 2) pixel coordinates and (N,) depths along the optical
        axis. Points with depth <= 0 are behind the camera and their uv is meaningless.
    """
    rot = camera_rotation(yaw_deg, gimbal_pitch_deg)
    rel = np.asarray(points, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    cam = rel @ rot  # (R^T rel^T)^T
    depth = cam[:, 2]
    safe = np.where(np.abs(depth) < 1e-12, 1e-12, depth)
    u = profile.fx * cam[:, 0] / safe + profile.cx
    v = profile.fy * cam[:, 1] / safe + profile.cy
    return np.column_stack([u, v]), depth


def ground_homography(
    profile: CameraProfile,
    position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
) -> FloatArray:
    """Homography from ground-plane points (x, y, 1) at z = 0 to pixels (u, v, 1).

    Args:
        profile: Camera profile.
        position: Camera centre in world metres.
        yaw_deg: Camera yaw.
        gimbal_pitch_deg: Gimbal pitch.

    Returns:
        A 3x3 matrix H with ``[u, v, 1] ~ H @ [x, y, 1]``.
    """
    rt = camera_rotation(yaw_deg, gimbal_pitch_deg).T
    c = np.asarray(position, dtype=np.float64)
    h = np.column_stack([rt[:, 0], rt[:, 1], -rt @ c])
    return profile.intrinsics() @ h


def ground_point_of_pixel(
    profile: CameraProfile,
    position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    u: float,
    v: float,
) -> tuple[float, float] | None:
    """Intersect the ray through pixel (u, v) with the ground plane z = 0.

    Args:
        profile: Camera profile.
        position: Camera centre in world metres (z > 0).
        yaw_deg: Camera yaw.
        gimbal_pitch_deg: Gimbal pitch.
        u: Pixel column.
        v: Pixel row.

    Returns:
        The world (x, y) of the ground point, or None when the ray does not go down.
    """
    rot = camera_rotation(yaw_deg, gimbal_pitch_deg)
    ray = rot @ np.array([(u - profile.cx) / profile.fx, (v - profile.cy) / profile.fy, 1.0])
    if ray[2] >= -1e-12:
        return None
    t = -position[2] / ray[2]
    return (position[0] + t * ray[0], position[1] + t * ray[1])
