"""The DJI Onboard SDK ROS wrapper's conventions, as pure functions (no rospy).

`hil_adapters.ros1_bridge` presents hil's aircraft as the ``dji_sdk`` wrapper
(3.x, its subscription path) does; this module holds what it converts, so that
the venv's tests check it without ROS:

* **setpoints** (`setpoint`): the wrapper's ``flightControl`` (dji_sdk_node_control.cpp)
  takes REP 103 setpoints (body FLU, ground ENU, yaw rate counter-clockwise, rad/s)
  and hands the flight controller DJI's axes (body forward-right, ground
  north-east, yaw rate clockwise, deg/s). hil's ``FlightControl`` carries DJI's
  axes (roll = forward or north, pitch = right or east), so the result is the
  same message a Zenoh runner sends, checked by the same command gate.
* **telemetry** (`telemetry`): attitude as a quaternion body FLU -> ground ENU,
  gimbal angles in degrees (x pitch, y roll, z yaw clockwise from north), flight
  status as the A3/N3 values, GPS from a local tangent plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "FLAG_ENU_VELOCITY_YAWRATE",
    "GPS_ORIGIN",
    "Refused",
    "Setpoint",
    "enu_to_gps",
    "gimbal_angles",
    "quaternion_from_yaw",
    "setpoint",
]

# DJI OSDK Control flag bits (dji_control.hpp): horizontal, vertical, yaw, frame, stable.
HORIZONTAL_ANGLE, HORIZONTAL_VELOCITY, HORIZONTAL_POSITION, HORIZONTAL_RATE = 0x00, 0x40, 0x80, 0xC0
VERTICAL_VELOCITY, VERTICAL_POSITION, VERTICAL_THRUST = 0x00, 0x10, 0x20
YAW_ANGLE, YAW_RATE = 0x00, 0x08
HORIZONTAL_GROUND, HORIZONTAL_BODY = 0x00, 0x02
STABLE_ENABLE = 0x01
#: The flag the wrapper's ``flight_control_setpoint_ENUvelocity_yawrate`` topic applies.
FLAG_ENU_VELOCITY_YAWRATE = (
    VERTICAL_VELOCITY | HORIZONTAL_VELOCITY | YAW_RATE | HORIZONTAL_GROUND | STABLE_ENABLE
)

#: Where the simulated ENU origin is on the globe for ``gps_position`` (deg, deg, m):
#: a documented, arbitrary place (DJI's Shenzhen campus); the simulation has no globe.
GPS_ORIGIN = (22.5429, 113.9589, 0.0)
_EARTH_R = 6_378_137.0  # WGS-84 equatorial radius, m


class Refused(ValueError):  # noqa: N818 (a refusal, counted; not a fault)
    """A setpoint hil's aircraft does not take; ``reason`` is the count's key."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


@dataclass(frozen=True)
class Setpoint:
    """One setpoint in hil's ``FlightControl`` terms (DJI's axes and modes).

    Attributes:
        roll: Forward (BODY) or north (GROUND), m/s.
        pitch: Right (BODY) or east (GROUND), m/s.
        vertical: Up, m/s (VELOCITY) or the height, m (POSITION).
        yaw_rate: Deg/s, clockwise seen from above.
        vertical_mode: hil's VERTICAL_VELOCITY (0) or VERTICAL_POSITION (1).
        coordinate_system: hil's COORDINATE_GROUND (0) or COORDINATE_BODY (1).
    """

    roll: float
    pitch: float
    vertical: float
    yaw_rate: float
    vertical_mode: int
    coordinate_system: int


def setpoint(axes: list[float] | tuple[float, ...], flag: int | None = None) -> Setpoint:
    """A ``sensor_msgs/Joy`` setpoint as the wrapper hands it to the flight controller.

    Args:
        axes: The Joy's axes: x, y, z, yaw (REP 103), and the control flag as the
            fifth when ``flag`` is None (``flight_control_setpoint_generic``).
        flag: The topic's fixed flag (``..._ENUvelocity_yawrate``), else None.

    Returns:
        The setpoint in DJI's axes.

    Raises:
        Refused: Too few axes, a value that is not finite, or a mode hil's
            aircraft does not fly (horizontal angle, rate or position; thrust;
            yaw angle).
    """
    need = 4 if flag is not None else 5
    if len(axes) < need:
        raise Refused("axes", f"{len(axes)} axes; the wrapper reads {need}")
    x, y, z, yaw = (float(a) for a in axes[:4])
    if not all(math.isfinite(v) for v in (x, y, z, yaw)):
        raise Refused("not_finite", "a setpoint axis is not finite")
    flag = int(axes[4]) if flag is None else flag
    hori, vert, yaw_kind, frame = flag & 0xC0, flag & 0x30, flag & 0x08, flag & 0x06
    if hori != HORIZONTAL_VELOCITY:
        raise Refused("mode", f"horizontal mode 0x{hori:02x}: hil flies velocity (0x40) only")
    if vert not in (VERTICAL_VELOCITY, VERTICAL_POSITION):
        raise Refused("mode", f"vertical mode 0x{vert:02x}: velocity or position only")
    if yaw_kind != YAW_RATE:
        raise Refused("mode", "yaw angle: hil flies yaw rate (0x08) only")
    if frame == HORIZONTAL_BODY:
        forward, right = x, -y  # FLU -> forward-right
    elif frame == HORIZONTAL_GROUND:
        forward, right = y, x  # ENU -> north-east
    else:
        raise Refused("mode", f"frame bits 0x{frame:02x}")
    return Setpoint(
        roll=forward,
        pitch=right,
        vertical=z,
        yaw_rate=-math.degrees(yaw),  # counter-clockwise rad/s -> clockwise deg/s
        vertical_mode=1 if vert == VERTICAL_POSITION else 0,
        coordinate_system=1 if frame == HORIZONTAL_BODY else 0,
    )


def quaternion_from_yaw(yaw_deg: float) -> tuple[float, float, float, float]:
    """The attitude body FLU -> ground ENU of a level aircraft: (x, y, z, w)."""
    half = math.radians(yaw_deg) / 2.0
    return 0.0, 0.0, math.sin(half), math.cos(half)


def gimbal_angles(pitch_deg: float, yaw_deg: float) -> tuple[float, float, float]:
    """``gimbal_angle``: x pitch, y roll, z yaw (deg; yaw clockwise from north, ±180)."""
    return pitch_deg, 0.0, (90.0 - yaw_deg + 180.0) % 360.0 - 180.0


def enu_to_gps(
    x: float, y: float, z: float, origin: tuple[float, float, float] = GPS_ORIGIN
) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and altitude (m) of an ENU point, on a tangent plane."""
    lat0, lon0, alt0 = origin
    lat = lat0 + math.degrees(y / _EARTH_R)
    lon = lon0 + math.degrees(x / (_EARTH_R * math.cos(math.radians(lat0))))
    return lat, lon, alt0 + z
