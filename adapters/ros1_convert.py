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
* **telemetry**: attitude as a quaternion body FLU -> ground ENU, gimbal angles in
  degrees (x pitch, y roll, z yaw clockwise from north), flight status and display
  mode as the A3/N3 values, GPS from a local tangent plane, rates and accelerations
  by difference (`motion`), each topic at its package's rate (`RateGate`, with
  `between` and `lerp_yaw` for the 100 Hz point between two 50 Hz states).
* **tasks** (`task_answer`): ``drone_task_control`` answered with the OSDK's ack
  codes as hil's aircraft (in the air from the start, no home point) would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ACK_ALREADY_RUNNING",
    "ACK_IN_AIR",
    "ACK_MOTOR_OFF",
    "ACK_NOT_IN_AIR",
    "ACK_NO_HOMEPOINT",
    "ACK_NO_RIGHTS",
    "ACK_SUCCESS",
    "CONTROL_ID",
    "CONTROL_SET",
    "FILL_MAX_NS",
    "FLAG_ENU_VELOCITY_YAWRATE",
    "GPS_ORIGIN",
    "OBTAIN_OK",
    "REFUSALS",
    "RELEASE_OK",
    "TASK_ID",
    "RateGate",
    "Refused",
    "Setpoint",
    "TaskAnswer",
    "between",
    "display_mode",
    "enu_to_gps",
    "gimbal_angles",
    "lerp_yaw",
    "motion",
    "quaternion_from_yaw",
    "setpoint",
    "task_answer",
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
        roll: VELOCITY: forward (BODY) or north (GROUND), m/s; ANGLE: roll, deg right.
        pitch: VELOCITY: right (BODY) or east (GROUND), m/s; ANGLE: pitch, deg nose up.
        vertical: Up, m/s (VELOCITY) or the height, m (POSITION).
        yaw: RATE: deg/s clockwise seen from above; ANGLE: the heading, deg
            clockwise from north (-180..180).
        roll_pitch_mode: hil's ROLL_PITCH_ANGLE (0) or ROLL_PITCH_VELOCITY (1).
        yaw_mode: hil's YAW_ANGLE (0) or YAW_ANGULAR_VELOCITY (1).
        vertical_mode: hil's VERTICAL_VELOCITY (0) or VERTICAL_POSITION (1).
        coordinate_system: hil's COORDINATE_GROUND (0) or COORDINATE_BODY (1).
        stable: The flag's STABLE bit (hil's aircraft always brakes: counted only).
    """

    roll: float
    pitch: float
    vertical: float
    yaw: float
    roll_pitch_mode: int
    yaw_mode: int
    vertical_mode: int
    coordinate_system: int
    stable: bool = True

    @property
    def mode(self) -> str:
        """The mode in words, the report's key: ``horizontal/vertical/yaw/frame``."""
        return "/".join(
            (
                ("angle", "velocity")[self.roll_pitch_mode],
                ("velocity", "position")[self.vertical_mode],
                ("angle", "rate")[self.yaw_mode],
                ("ground", "body")[self.coordinate_system],
            )
        )


#: Why a generic setpoint is refused: the count's key, and what hil cannot fly.
REFUSALS: dict[str, str] = {
    "axes": "too few axes",
    "not_finite": "an axis is not finite",
    "horizontal_position": "horizontal position (0x80): hil's aircraft flies no position offset",
    "horizontal_rate": "horizontal angular rate (0xc0): hil's aircraft flies no body rates",
    "vertical_thrust": "vertical thrust (0x20): hil's aircraft flies no thrust",
    "vertical_mode": "vertical bits 0x30: no such mode",
    "frame": "frame bits 0x04/0x06: no such frame",
}


def setpoint(axes: list[float] | tuple[float, ...], flag: int | None = None) -> Setpoint:
    """A ``sensor_msgs/Joy`` setpoint as the wrapper hands it to the flight controller.

    The wrapper's ``flightControl`` (dji_sdk_node_control.cpp): VELOCITY x, y are
    FLU (BODY) or ENU (GROUND), swapped to forward-right or north-east; ANGLE x, y
    are roll and pitch about FLU's axes in rad, to degrees with pitch negated (FRD),
    and in the body frame whatever the frame bit says; z goes as it is; yaw RATE
    is negated (clockwise), yaw ANGLE turned from ENU to a heading from north.

    Args:
        axes: The Joy's axes: x, y, z, yaw (REP 103), and the control flag as the
            fifth when ``flag`` is None (``flight_control_setpoint_generic``).
        flag: The topic's fixed flag (``..._ENUvelocity_yawrate``), else None.

    Returns:
        The setpoint in DJI's axes.

    Raises:
        Refused: Too few axes, a value that is not finite, or a mode hil's
            aircraft does not fly (`REFUSALS`: horizontal position or rate, thrust).
    """
    need = 4 if flag is not None else 5
    if len(axes) < need:
        raise Refused("axes", f"{len(axes)} axes; the wrapper reads {need}")
    x, y, z, yaw = (float(a) for a in axes[:4])
    if not all(math.isfinite(v) for v in (x, y, z, yaw)):
        raise Refused("not_finite", "a setpoint axis is not finite")
    if flag is None:
        if not math.isfinite(float(axes[4])):
            raise Refused("not_finite", "the flag axis is not finite")
        flag = int(axes[4]) & 0xFF  # the wrapper's (uint8_t) cast
    hori, vert, yaw_kind, frame = flag & 0xC0, flag & 0x30, flag & 0x08, flag & 0x06
    reason = {HORIZONTAL_POSITION: "horizontal_position", HORIZONTAL_RATE: "horizontal_rate"}.get(
        hori
    ) or {VERTICAL_THRUST: "vertical_thrust", 0x30: "vertical_mode"}.get(vert)
    if reason is None and frame not in (HORIZONTAL_GROUND, HORIZONTAL_BODY):
        reason = "frame"
    if reason is not None:
        raise Refused(reason, f"flag 0x{flag:02x}: {REFUSALS[reason]}")
    body = frame == HORIZONTAL_BODY
    if hori == HORIZONTAL_ANGLE:  # the FC reads angles in the body frame
        roll, pitch, body = math.degrees(x), math.degrees(-y), True
    elif body:
        roll, pitch = x, -y  # FLU -> forward-right
    else:
        roll, pitch = y, x  # ENU -> north-east
    if yaw_kind == YAW_RATE:
        yaw_out = -math.degrees(yaw)  # counter-clockwise rad/s -> clockwise deg/s
    else:  # ENU yaw (from east, counter-clockwise) -> heading from north, clockwise
        yaw_out = (90.0 - math.degrees(yaw) + 180.0) % 360.0 - 180.0
    return Setpoint(
        roll=roll,
        pitch=pitch,
        vertical=z,
        yaw=yaw_out,
        roll_pitch_mode=0 if hori == HORIZONTAL_ANGLE else 1,
        yaw_mode=1 if yaw_kind == YAW_RATE else 0,
        vertical_mode=1 if vert == VERTICAL_POSITION else 0,
        coordinate_system=1 if body else 0,
        stable=bool(flag & STABLE_ENABLE),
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


# drone_task_control's tasks (DroneTaskControl.srv) and the OSDK's ack codes it
# answers with (``ErrorCode::ControlACK::Task``, ``CommonACK``: the OSDK's dji_error.cpp).
TASK_GOHOME, TASK_TAKEOFF, TASK_LAND = 1, 4, 6
ACK_SUCCESS, ACK_MOTOR_OFF, ACK_IN_AIR, ACK_NOT_IN_AIR = 0, 2, 3, 4
ACK_NO_HOMEPOINT, ACK_ALREADY_RUNNING = 5, 8
CONTROL_SET, CONTROL_ID, TASK_ID = 1, 0, 1  # the ack's cmd_set/cmd_id (OSDK Control set)
OBTAIN_OK, RELEASE_OK = 2, 1  # OSDK ControlACK::SetControl
ACK_NO_RIGHTS = 0xFF02  # CommonACK::NO_RIGHTS_ERROR: the SDK holds no control authority


@dataclass(frozen=True)
class TaskAnswer:
    """``drone_task_control``'s response as hil's aircraft answers ``task``.

    Attributes:
        result: Whether the flight controller took the task (the wrapper: no ack error).
        ack_data: The ack's code (0 success; `task_answer` lists the others).
        known: Whether the wrapper knows the task (1, 4, 6); an unknown one is
            answered false with a zero ack, as the wrapper sends no command.
    """

    result: bool
    ack_data: int
    known: bool = True


def task_answer(task: int, authority: bool, landed: bool, landing: bool) -> TaskAnswer:
    """What hil's aircraft answers to ``drone_task_control``, by the wrapper's semantics.

    The wrapper (dji_sdk_node_services.cpp, ``droneTaskCallback``) calls the OSDK's
    ``takeoff``/``land``/``goHome`` and answers ``result`` true exactly when the
    flight controller's ack carries no error. hil's aircraft starts in the air
    and its flight ends at the touchdown, so it flies LAND only:

    * any task without control authority: false, ``NO_RIGHTS_ERROR`` (0xFF02);
    * TAKEOFF in the air: false, ``IN_AIR`` (3), as the flight controller answers;
      on the ground: false, ``MOTOR_OFF`` (2): the run is over, hil flies no take-off;
    * GOHOME: false, ``NO_HOMEPOINT`` (5): hil's aircraft recorded no home point
      (it never took off);
    * LAND in the air: true (0); again while landing: false, ``ALREADY_RUNNING``
      (8); on the ground: false, ``NOT_IN_AIR`` (4).

    Args:
        task: The request's task.
        authority: Whether the SDK holds control authority.
        landed: Whether the aircraft is on the ground.
        landing: Whether a LAND task is running.

    Returns:
        The answer.
    """
    if task not in (TASK_GOHOME, TASK_TAKEOFF, TASK_LAND):
        return TaskAnswer(False, 0, known=False)
    if not authority:
        return TaskAnswer(False, ACK_NO_RIGHTS)
    if task == TASK_TAKEOFF:
        return TaskAnswer(False, ACK_MOTOR_OFF if landed else ACK_IN_AIR)
    if task == TASK_GOHOME:
        return TaskAnswer(False, ACK_NO_HOMEPOINT)
    if landed:
        return TaskAnswer(False, ACK_NOT_IN_AIR)
    if landing:
        return TaskAnswer(False, ACK_ALREADY_RUNNING)
    return TaskAnswer(True, ACK_SUCCESS)


# display_mode (dji_sdk.h's DisplayMode, the OSDK's VehicleStatus values) hil presents.
MODE_P_GPS, MODE_AUTO_LANDING, MODE_NAVI_SDK_CTRL = 6, 12, 17


def display_mode(authority: bool, landing: bool, landed: bool) -> int:
    """``display_mode``: AUTO_LANDING during LAND, NAVI_SDK_CTRL under SDK control, else P_GPS."""
    if landing and not landed:
        return MODE_AUTO_LANDING
    if authority and not landed:
        return MODE_NAVI_SDK_CTRL
    return MODE_P_GPS


class RateGate:
    """At most one sample per period of the simulation clock: a package's rate.

    The wrapper publishes each topic from the flight controller's package of its
    rate (100 Hz: attitude; 50 Hz: position, velocity, status). hil's states come
    at the bridge's state rate; a topic publishes a state when its stamp enters a
    period of the topic's rate not yet published, so it runs at the lower of the
    two rates and its stamps stay on the simulation clock's grid.

    Args:
        hz: The topic's rate.
    """

    def __init__(self, hz: int) -> None:
        self.period_ns = 1_000_000_000 // hz
        self.next_ns: int | None = None

    def due(self, stamp_ns: int) -> bool:
        """Whether the sample stamped ``stamp_ns`` is published (then it is counted)."""
        if self.next_ns is not None and stamp_ns < self.next_ns:
            return False
        self.next_ns = (stamp_ns // self.period_ns + 1) * self.period_ns
        return True


Vec3 = tuple[float, float, float]


def motion(
    dt_s: float, yaw0_deg: float, yaw1_deg: float, v0: Vec3, v1: Vec3
) -> tuple[float, Vec3, Vec3]:
    """Yaw rate and acceleration by difference of two states ``dt_s`` apart.

    Returns:
        The yaw rate (rad/s, counter-clockwise: FLU's z), the acceleration in
        ground ENU (``acceleration_ground_fused``: kinematic, no gravity) and the
        same in body FLU at the second state's yaw (``imu``'s, before gravity;
        hil's aircraft is level).
    """
    if not dt_s > 0.0:
        return 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    dyaw = (yaw1_deg - yaw0_deg + 180.0) % 360.0 - 180.0
    ex, ey, ez = ((b - a) / dt_s for a, b in zip(v0, v1, strict=True))
    yaw = math.radians(yaw1_deg)
    fwd = math.cos(yaw) * ex + math.sin(yaw) * ey
    left = -math.sin(yaw) * ex + math.cos(yaw) * ey
    return math.radians(dyaw) / dt_s, (ex, ey, ez), (fwd, left, ez)


#: The longest gap between two states that `between` fills: beyond it states were lost.
FILL_MAX_NS = 50_000_000


def between(t0_ns: int, t1_ns: int, period_ns: int) -> list[int]:
    """The grid points ``k * period_ns`` strictly between two states' stamps.

    hil's states come at 50 Hz (the camera renders each: a faster state stream
    would be a faster camera); the wrapper's 100 Hz package needs the point
    between two. None when the states are further apart than `FILL_MAX_NS`.
    """
    if not 0 < t1_ns - t0_ns <= FILL_MAX_NS:
        return []
    first = t0_ns // period_ns + 1
    return [k * period_ns for k in range(first, -(-t1_ns // period_ns))]


def lerp_yaw(yaw0_deg: float, yaw1_deg: float, f: float) -> float:
    """The yaw a fraction ``f`` of the way from ``yaw0_deg`` to ``yaw1_deg`` (shortest turn)."""
    dyaw = (yaw1_deg - yaw0_deg + 180.0) % 360.0 - 180.0
    return (yaw0_deg + f * dyaw + 180.0) % 360.0 - 180.0


def rgb8_pixels(img: Any, jpeg: bool) -> Any:
    """Hil's camera image (``sensor_msgs/Image`` rgb8/bgr8, or its JPEG) as rgb8 pixels."""
    import cv2
    import numpy as np

    if jpeg:
        bgr = cv2.imdecode(np.asarray(img.data, np.uint8), cv2.IMREAD_COLOR)
        return np.ascontiguousarray(bgr[:, :, ::-1])
    pixels = np.asarray(img.data, np.uint8).reshape(img.height, img.width, 3)
    return np.ascontiguousarray(pixels[:, :, ::-1]) if img.encoding == "bgr8" else pixels
