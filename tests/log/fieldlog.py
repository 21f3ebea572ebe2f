"""A field log hil did not shape for itself: the committed landing as an aircraft logs it.

`write_field_log` takes the hil-native landing (fixtures/logs/landing.mcap) and writes
what a DJI aircraft running hil's runner would record (the DJI Onboard SDK ROS
wrapper's topics and standard types, `hil/log/presets/dji-osdk.toml`):

* the camera on ``/dji_sdk/main_camera_images``, each frame logged 20-35 ms after
  its capture stamp (seeded jitter), with a burst of `DROPPED` frames missing;
* the state at 50 Hz on the wrapper's own clock (7 ms off the camera's, +-2 ms of
  jitter), the truth between two native states taken as the straight line between
  them; with it (``position=True``) the local position on ``/dji_sdk/local_position``
  (``PointStamped``, ENU metres from the reference `LOCAL_REF` that
  ``set_local_pos_ref`` would have set at take-off); `LATE` samples logged 50 ms
  late (their stamps out of order in the log); `GAP_S` with no telemetry at all;
* the runner's outputs on hil's own topics, as ``hil up --record`` records them
  beside the wrapper's; or (``outputs="joy"``) only its flight commands as the
  wrapper receives them, ``sensor_msgs/Joy`` on
  ``/dji_sdk/flight_control_setpoint_generic`` (axes x, y, z, yaw in REP 103 and
  the control flag, written here from the wrapper's documented convention), each
  stamped as a sender stamps it: when it was sent, which for hil's runner is the
  decision tick the command took effect at (the native log's ``/dji/flight_control``
  log time in stream time; its header carries the frame's capture instead), on the
  aircraft's clock, and logged `JOY_LATENCY_NS` later.

Everything is shifted by `SHIFT_NS` so the wrapper's first samples can come before
the first frame. The file is an MCAP written by `McapWriter`; `hil.log.convert` makes
its ROS 1 and ROS 2 bags.
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import numpy as np

from hil.log import McapWriter, open_log
from hil.msgs import decode, encode, new

NATIVE = Path(__file__).resolve().parents[2] / "fixtures" / "logs" / "landing.mcap"
CAMERA = "/dji_sdk/main_camera_images"
OUTPUTS = ("/hil/detection", "/hil/target_estimate", "/dji/flight_control", "/dji/gimbal_rotation")
SHIFT_NS = 1_000_000_000
DROPPED = range(20, 25)  # frame indexes missing from the log
GAP_S = (4.0, 5.0)  # no telemetry, stamps in the shifted time
LATE = (30, 90, 150)  # telemetry samples logged 50 ms late
RATE_HZ = 50
LOCAL_POSITION = "/dji_sdk/local_position"
#: Where the local position's zero is in the simulator's world (x, y), m.
LOCAL_REF = (-3.0, 2.0)


def _stamp(d):
    return d.header.stamp.sec * 10**9 + d.header.stamp.nanosec


def _time(ns):
    return new("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)


def _shifted(d, typename):
    d.header.stamp = _time(_stamp(d) + SHIFT_NS)
    return encode(d, typename)


def _truth(states, t):
    """The native state at ``t``: the straight line between the two around it."""
    stamps = [s for s, _ in states]
    if t <= stamps[0]:
        return states[0][1], states[0][1], 0.0
    if t >= stamps[-1]:
        return states[-1][1], states[-1][1], 0.0
    i = next(k for k in range(1, len(stamps)) if stamps[k] > t)
    (t0, a), (t1, b) = states[i - 1], states[i]
    return a, b, (t - t0) / (t1 - t0)


def _lerp(a, b, f):
    return a + (b - a) * f


def _yaw(a, b, f):
    d = (b - a + 180.0) % 360.0 - 180.0
    return a + d * f


JOY = "/dji_sdk/flight_control_setpoint_generic"
#: From sending a setpoint to the wrapper's logging it (one hop on the aircraft).
JOY_LATENCY_NS = 2_000_000
#: Horizontal velocity 0x40, vertical velocity 0x00, yaw rate 0x08, body 0x02, stable 0x01.
JOY_FLAG = 0x4B


def _joy(fc, stamp):
    """The setpoint the wrapper receives for a VELOCITY/BODY/ANGULAR_VELOCITY command."""
    assert (fc.roll_pitch_mode, fc.coordinate_system, fc.yaw_mode) == (1, 1, 1)
    axes = [fc.roll, -fc.pitch, fc.vertical_throttle, -math.radians(fc.yaw), float(JOY_FLAG)]
    hdr = new("std_msgs/msg/Header", stamp=_time(stamp), frame_id="")
    msg = new("sensor_msgs/msg/Joy", header=hdr, axes=np.array(axes, dtype=np.float32))
    return encode(msg, "sensor_msgs/msg/Joy")


def write_field_log(
    path: Path, *, seed: int = 15, outputs: str = "hil", position: bool = True
) -> dict[str, object]:
    """Write the field log; return what it holds (for the tests' expectations)."""
    rng = random.Random(seed)
    frames, states, recorded = [], [], []
    native_to_log = None  # the native log's log time less its stream time
    with open_log(NATIVE) as log:
        for m in log.messages(topics=["/camera/image/compressed", "/uav/state", *OUTPUTS]):
            d = m.decode()
            if native_to_log is None and m.topic.startswith("/camera"):
                native_to_log = m.log_time_ns - _stamp(d)
            if m.topic == "/uav/state":
                states.append((_stamp(d) + SHIFT_NS, d))
            elif m.topic.startswith("/camera"):
                frames.append((_stamp(d) + SHIFT_NS, m))
            else:
                recorded.append((m.log_time_ns + SHIFT_NS, m.topic, m.typename, m.data))
    rows = []
    for i, (stamp, m) in enumerate(frames):
        if i in DROPPED:
            continue
        d = decode(m.data, m.typename)
        log_ns = stamp + 20_000_000 + rng.randrange(15_000_000)
        rows.append((log_ns, CAMERA, m.typename, _shifted(d, m.typename)))
    for log_ns, topic, typename, data in recorded:
        d = decode(data, typename)
        if outputs == "hil":
            rows.append((log_ns + 40_000_000, topic, typename, _shifted(d, typename)))
        elif topic == "/dji/flight_control":
            # Sent at the tick it took effect: the native log time, in stream time.
            sent = log_ns - native_to_log
            rows.append((sent + JOY_LATENCY_NS, JOY, "sensor_msgs/msg/Joy", _joy(d, sent)))
    end = frames[-1][0] + 100_000_000
    k = 0
    t = 7_000_000
    while t < end:
        stamp = t + rng.randrange(-2_000_000, 2_000_001)
        t += 1_000_000_000 // RATE_HZ
        k += 1
        if GAP_S[0] * 1e9 <= stamp < GAP_S[1] * 1e9:
            continue
        a, b, f = _truth(states, stamp)
        log_ns = stamp + 1_000_000 + (50_000_000 if k in LATE else 0)
        hdr = new("std_msgs/msg/Header", stamp=_time(stamp), frame_id="ground_ENU")
        yaw = math.radians(_yaw(a.yaw_deg, b.yaw_deg, f))
        q = new("geometry_msgs/msg/Quaternion", z=math.sin(yaw / 2), w=math.cos(yaw / 2))
        vel = new(
            "geometry_msgs/msg/Vector3",
            x=_lerp(a.velocity.x, b.velocity.x, f),
            y=_lerp(a.velocity.y, b.velocity.y, f),
            z=_lerp(a.velocity.z, b.velocity.z, f),
        )
        # TOPIC_GIMBAL_ANGLES on the subscription path: x pitch, y roll, z yaw.
        pitch = new("geometry_msgs/msg/Vector3", x=_lerp(a.gimbal_pitch_deg, b.gimbal_pitch_deg, f))
        if position:
            local = new(
                "geometry_msgs/msg/Point",
                x=_lerp(a.position.x, b.position.x, f) - LOCAL_REF[0],
                y=_lerp(a.position.y, b.position.y, f) - LOCAL_REF[1],
                z=_lerp(a.altitude_m, b.altitude_m, f),
            )
            lhdr = new("std_msgs/msg/Header", stamp=_time(stamp), frame_id="/local")
            msg = new("geometry_msgs/msg/PointStamped", header=lhdr, point=local)
            typename = "geometry_msgs/msg/PointStamped"
            rows.append((log_ns, LOCAL_POSITION, typename, encode(msg, typename)))
        landed = a.landed if f < 1.0 else b.landed
        for topic, typename, msg in (
            (
                "/dji_sdk/attitude",
                "geometry_msgs/msg/QuaternionStamped",
                new("geometry_msgs/msg/QuaternionStamped", header=hdr, quaternion=q),
            ),
            (
                "/dji_sdk/velocity",
                "geometry_msgs/msg/Vector3Stamped",
                new("geometry_msgs/msg/Vector3Stamped", header=hdr, vector=vel),
            ),
            (
                "/dji_sdk/gimbal_angle",
                "geometry_msgs/msg/Vector3Stamped",
                new("geometry_msgs/msg/Vector3Stamped", header=hdr, vector=pitch),
            ),
        ):
            rows.append((log_ns, topic, typename, encode(msg, typename)))
        # Header-less: placed at their log time by the map's rule.
        height = new("std_msgs/msg/Float32", data=_lerp(a.altitude_m, b.altitude_m, f))
        status = new("std_msgs/msg/UInt8", data=1 if landed else 2)
        rows.append(
            (
                log_ns,
                "/dji_sdk/height_above_takeoff",
                "std_msgs/msg/Float32",
                encode(height, "std_msgs/msg/Float32"),
            )
        )
        rows.append(
            (
                log_ns,
                "/dji_sdk/flight_status",
                "std_msgs/msg/UInt8",
                encode(status, "std_msgs/msg/UInt8"),
            )
        )
    rows.sort(key=lambda r: r[0])
    with McapWriter(path, metadata=None, chunk_log_s=None, chunk_wall_s=None, fsync=False) as w:
        for log_ns, topic, typename, data in rows:
            w.write_message(topic, typename, data, log_ns, log_ns)
    return {
        "frames": len(frames),
        "dropped": len(DROPPED),
        "frame_stamps": [s for s, _ in frames],
        "drop_from_ns": frames[DROPPED[0] - 1][0],
    }
