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

**When a setpoint was sent.** A sender stamps its setpoint when it sends it: for
hil's runner that is the decision tick at which the command takes effect, not the
capture stamp of the frame it answers (hil's own ``FlightControl`` carries that),
and a real aircraft's runner is on no 125 ms grid. `setpoint_stamp` is that time on
the frames' stamp clock (the header stamp, taken on the same clock as every other
stamped stream; a zero stamp: the log time moved across, as a header-less
telemetry message is placed), and `answered_frames` names, from the send times
alone, the frame each setpoint answers.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from typing import Any

__all__ = ["FLAG_COMPARED", "answered_frames", "setpoint_axes", "setpoint_stamp"]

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


def setpoint_stamp(header_stamp_ns: int, log_time_ns: int, stamp_to_log_ns: int) -> int:
    """When a setpoint was sent, on the frames' stamp clock.

    Args:
        header_stamp_ns: The Joy's ``header.stamp`` (the sender's clock, taken as the
            frames' like every stamped stream's); 0 when the sender left it unset.
        log_time_ns: Its log time.
        stamp_to_log_ns: The log's first frame's log time less its stamp.

    Returns:
        The header stamp as it is, or for a zero stamp the log time less
        ``stamp_to_log_ns``.
    """
    return header_stamp_ns if header_stamp_ns != 0 else log_time_ns - stamp_to_log_ns


def answered_frames(sent_ns: Sequence[int], frame_stamps: Sequence[int]) -> list[int | None]:
    """The frame each setpoint answers: the newest captured at or before its sending.

    The runner decides on the newest frame it has; a frame answered by the setpoint
    before is not answered twice, so a setpoint whose frame is missing from the log
    (dropped) gets None rather than the frame before it. A sender whose latency
    exceeds a frame period names a frame too new (docs/field-logs.md).

    Args:
        sent_ns: The setpoints' send times, sorted.
        frame_stamps: The log's frames' capture stamps, sorted.

    Returns:
        The answered frame's stamp per setpoint, or None.
    """
    out: list[int | None] = []
    last: int | None = None
    for s in sent_ns:
        i = bisect.bisect_right(frame_stamps, s) - 1
        frame = frame_stamps[i] if i >= 0 else None
        out.append(None if frame is None or frame == last else frame)
        last = frame if frame is not None else last
    return out
