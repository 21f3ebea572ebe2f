"""A rospy node beside a controller: measures /dji_sdk's telemetry, asks the tasks hil refuses.

Run under Debian's Python with the ``dji_sdk`` classes on PYTHONPATH (``hil up --ros1``
names them), while a controller flies. It subscribes the wrapper's telemetry, keeps each
stamped topic's header stamps (the simulation clock: a rate measured on them does not
depend on how busy the machine is) and counts the header-less ones, until ``attitude``'s
stamps span ``argv[1]`` seconds; meanwhile it calls ``drone_task_control`` TAKEOFF and
GOHOME (the controller holds control authority) and publishes generic setpoints in modes
hil's aircraft does not fly. Prints one JSON line.
"""

import json
import sys
import threading
import time

import rospy
from dji_sdk.srv import DroneTaskControl
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from sensor_msgs.msg import Imu, Joy, NavSatFix
from std_msgs.msg import Float32, UInt8

STAMPED = {
    "attitude": QuaternionStamped,
    "imu": Imu,
    "angular_velocity_fused": Vector3Stamped,
    "acceleration_ground_fused": Vector3Stamped,
    "gps_position": NavSatFix,
    "velocity": Vector3Stamped,
    "gimbal_angle": Vector3Stamped,
}
HEADERLESS = {
    "height_above_takeoff": Float32,
    "flight_status": UInt8,
    "gps_health": UInt8,
    "display_mode": UInt8,
}
# Horizontal position + vertical position + yaw angle + ground (the PxPyPzYaw topic's),
# roll-pitch with thrust, and frame bits 0x04: none of them hil's aircraft flies.
REFUSED_FLAGS = (0x80 | 0x10 | 0x00 | 0x00 | 0x01, 0x00 | 0x20 | 0x08 | 0x02 | 0x01, 0x4D)


def main() -> int:
    """Measure, ask, print; 1 if the telemetry never spanned the window."""
    span_s = float(sys.argv[1])
    rospy.init_node("dji_probe", anonymous=True)
    lock = threading.Lock()
    stamps: dict[str, list[int]] = {name: [] for name in STAMPED}
    frames: dict[str, str] = {}
    counts = dict.fromkeys(HEADERLESS, 0)
    # Each subscription connects on its own: a loaded machine links one topic a second
    # after another. A header-less topic is counted against the gps_position messages
    # that came since its own first message, so a late link does not read as a low rate.
    first: dict[str, float] = {}
    gps_seen: list[float] = []
    values: dict[str, list[int]] = {"gps_health": [], "display_mode": []}
    measuring = threading.Event()
    measuring.set()

    def stamped(name: str):
        def cb(msg) -> None:
            if measuring.is_set():
                with lock:
                    stamps[name].append(msg.header.stamp.to_nsec())
                    frames[name] = msg.header.frame_id
                    if name == "gps_position":
                        gps_seen.append(time.monotonic())

        return cb

    def headerless(name: str):
        def cb(msg) -> None:
            if measuring.is_set():
                with lock:
                    first.setdefault(name, time.monotonic())
                    counts[name] += 1
                    if name in values:
                        values[name].append(int(msg.data))

        return cb

    subs = [rospy.Subscriber("/dji_sdk/" + n, t, stamped(n)) for n, t in STAMPED.items()]
    subs += [rospy.Subscriber("/dji_sdk/" + n, t, headerless(n)) for n, t in HEADERLESS.items()]
    rospy.wait_for_service("/dji_sdk/drone_task_control", timeout=60.0)
    task = rospy.ServiceProxy("/dji_sdk/drone_task_control", DroneTaskControl)
    joy = rospy.Publisher("/dji_sdk/flight_control_setpoint_generic", Joy, queue_size=10)
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:  # the run has started: states come
        with lock:
            if len(stamps["attitude"]) > 10:
                break
        time.sleep(0.1)
    tasks = {}
    for code in (DroneTaskControl._request_class.TASK_TAKEOFF, 1):
        answer = task(code)
        tasks[str(code)] = [answer.result, answer.cmd_set, answer.cmd_id, answer.ack_data]
    while joy.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    for flag in REFUSED_FLAGS:
        joy.publish(Joy(axes=[0.0, 0.0, 2.0, 0.0, float(flag)]))
        time.sleep(0.05)
    while time.monotonic() < deadline:
        with lock:
            got = stamps["attitude"]
            if len(got) > 1 and (got[-1] - got[0]) / 1e9 >= span_s:
                break
        time.sleep(0.1)
    measuring.clear()
    for sub in subs:
        sub.unregister()
    with lock:
        out = {
            "stamped": {name: sorted(set(s)) for name, s in stamps.items()},
            "received": {name: len(s) for name, s in stamps.items()},
            "frames": frames,
            "headerless": {
                name: [n, sum(t >= first[name] for t in gps_seen) if name in first else 0]
                for name, n in counts.items()
            },
            "values": {k: sorted(set(v)) for k, v in values.items()},
            "tasks": tasks,
        }
    print(json.dumps(out))
    got = out["stamped"]["attitude"]
    return 0 if len(got) > 1 and (got[-1] - got[0]) / 1e9 >= span_s else 1


if __name__ == "__main__":
    sys.exit(main())
