"""hil's flight commands as the DJI Onboard SDK ROS wrapper's generic setpoint.

The wrapper takes commands as ``sensor_msgs/Joy`` on
``dji_sdk/flight_control_setpoint_generic``: ``axes = [x, y, z, yaw, flag]`` in
REP 103 frames (body FLU, ground ENU; yaw counter-clockwise, rad or rad/s), the
control-mode byte ``flag`` saying how to read them, and turns them into the flight
controller's frames itself (``dji_sdk/src/modules/dji_sdk_node_control.cpp``,
``flightControl``: body forward-right, ground north-east, yaw clockwise, degrees).
A field log that recorded those commands lets a replay compare the commands it
makes with the ones the aircraft received: `setpoint_axes` writes hil's
`FlightControl` in that convention.

The flag's bits (the same file, the OSDK's ``Control`` enums): horizontal 0xC0
(0x00 angle, 0x40 velocity, 0x80 position), vertical 0x30 (0x00 velocity, 0x10
position, 0x20 thrust), yaw 0x08 (0x00 angle, 0x08 rate), frame 0x06 (0x00 ground,
0x02 body), 0x01 stable (not compared: hil's commands do not carry it).
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["FLAG_COMPARED", "setpoint_axes"]

#: The flag bits a comparison looks at (all but "stable").
FLAG_COMPARED = 0xFE

_HORIZONTAL = {0: 0x00, 1: 0x40}  # hil roll_pitch_mode ANGLE, VELOCITY
_VERTICAL = {0: 0x00, 1: 0x10}  # hil vertical_mode VELOCITY, POSITION
_YAW = {0: 0x00, 1: 0x08}  # hil yaw_mode ANGLE, ANGULAR_VELOCITY
_FRAME = {0: 0x00, 1: 0x02}  # hil coordinate_system GROUND, BODY


def setpoint_axes(fc: Any) -> tuple[float, float, float, float, int] | None:
    """The generic setpoint ``(x, y, z, yaw, flag)`` the wrapper would need for ``fc``.

    hil's `FlightControl` follows DJI's virtual stick: in VELOCITY mode ``roll`` is
    forward (BODY) or north (GROUND) and ``pitch`` right or east; in ANGLE mode
    pitch is nose-up and roll right, degrees; yaw in ANGULAR_VELOCITY is deg/s
    clockwise; ``vertical_throttle`` m/s up (VELOCITY) or m (POSITION).

    Args:
        fc: A decoded ``hil_msgs/msg/FlightControl``.

    Returns:
        The axes, or None for a yaw ANGLE command (its zero is the flight
        controller's north, which the command does not say in REP 103 terms).
    """
    rp, body = int(fc.roll_pitch_mode), int(fc.coordinate_system) == 1
    if int(fc.yaw_mode) == 0:
        return None
    if rp == 1:  # velocity: FLU (forward, left) or ENU (east, north)
        x, y = (float(fc.roll), -float(fc.pitch)) if body else (float(fc.pitch), float(fc.roll))
    else:  # angle, radians, REP 103: roll about forward, pitch about left (nose down +)
        x, y = math.radians(float(fc.roll)), -math.radians(float(fc.pitch))
    yaw = -math.radians(float(fc.yaw))  # clockwise deg/s to counter-clockwise rad/s
    flag = (
        _HORIZONTAL.get(rp, 0)
        | _VERTICAL.get(int(fc.vertical_mode), 0)
        | _YAW[1]
        | _FRAME[1 if body else 0]
    )
    return (x, y, float(fc.vertical_throttle), yaw, flag)
