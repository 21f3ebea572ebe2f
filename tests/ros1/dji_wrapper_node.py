"""rospy nodes publishing a simulated landing as the DJI Onboard SDK ROS wrapper does.

Run by Debian's Python (rospy, the message packages; no numpy):
``dji_wrapper_node.py TIMELINE.pickle FRAMES.raw RECORDERS JITTER_MS SEED``. The timeline is
`tests/ros1/dji_landing.py`'s. Two nodes in one process's thread of events, as
on the aircraft: ``dji_sdk`` (the wrapper, subscription path: attitude at 100 Hz;
velocity, height above take-off, gimbal angle, flight status and local position at
50 Hz; the main camera at 30 Hz, raw and through image_transport's compressed
topic) and the controller's Joy setpoint at 8 Hz. It waits until the recorders
have subscribed to every topic, publishes in real time, and exits.

**Stamps.** The wrapper stamps each message with ``ros::Time::now()`` in its
callback, a moment after the flight controller sampled it. Here each stamp is its
instant in the flight plus a latency drawn uniformly from 0 to ``JITTER_MS``
(seeded); a Joy is stamped after the frame it answers (the runner sends it once it
has the frame). The ROS graph runs on simulated time (``/use_sim_time``, as a
recording of a simulation does): this node publishes ``/clock`` at each message's
stamp just before the message, so ``rosbag record``'s receive time, the log time
that places the messages without a header (height, flight status), is that stamp
however loaded the machine. On wall time the log would carry this machine's
scheduling: measured on a loaded 2-core machine, the sends fell 43 ms behind
their instants (std), up to 150 ms, and the receive times up to 0.75 s with the raw
camera. It keeps to real time where the machine can.
"""

import math
import pickle
import random
import sys
import time
from types import SimpleNamespace

import rospy
from geometry_msgs.msg import PointStamped, QuaternionStamped, Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CompressedImage, Image, Joy
from std_msgs.msg import Float32, UInt8

IN_AIR, ON_GROUND = 2, 1  # A3/N3/M600 flight status (dji_sdk.h)
EPOCH_S = 1_700_000_000  # the simulated clock's start: a dated log, as a field log is


def main():
    plan, raw_path, recorders = sys.argv[1], sys.argv[2], int(sys.argv[3])
    jitter_ns, rng = float(sys.argv[4]) * 1e6, random.Random(int(sys.argv[5]))
    with open(plan, "rb") as f:
        tl = SimpleNamespace(**pickle.load(f))
    rospy.init_node("dji_sdk", anonymous=False, disable_signals=True)
    clock = rospy.Publisher("/clock", Clock, queue_size=1000)
    pub = {
        "attitude": rospy.Publisher("dji_sdk/attitude", QuaternionStamped, queue_size=100),
        "velocity": rospy.Publisher("dji_sdk/velocity", Vector3Stamped, queue_size=100),
        "height": rospy.Publisher("dji_sdk/height_above_takeoff", Float32, queue_size=100),
        "gimbal": rospy.Publisher("dji_sdk/gimbal_angle", Vector3Stamped, queue_size=100),
        "status": rospy.Publisher("dji_sdk/flight_status", UInt8, queue_size=100),
        "local": rospy.Publisher("dji_sdk/local_position", PointStamped, queue_size=100),
        "joy": rospy.Publisher("dji_sdk/flight_control_setpoint_generic", Joy, queue_size=100),
        "truth": rospy.Publisher("sim/platform", PointStamped, queue_size=100),
    }
    cams = {
        "raw": rospy.Publisher("dji_sdk/main_camera_images", Image, queue_size=60),
        "jpeg": rospy.Publisher(
            "dji_sdk/main_camera_images/compressed", CompressedImage, queue_size=60
        ),
    }
    start = rospy.Time(EPOCH_S)
    deadline = time.monotonic() + 60.0
    while any(p.get_num_connections() < recorders for p in pub.values()) or any(
        p.get_num_connections() < 1 for p in cams.values()
    ):
        if time.monotonic() > deadline:
            sys.exit("the recorders did not subscribe within 60 s")
        clock.publish(Clock(start))
        time.sleep(0.1)
    time.sleep(0.5)

    events = []
    for i, s in enumerate(tl.samples):
        events.append((s[0], 0, "attitude", s))
        if i % 2 == 0:
            events.append((s[0], 1, "state50", s))
    for i, fr in enumerate(tl.frames):
        events.append((fr[0], 2, "frame", i))
    for t, axes in tl.joys:
        events.append((t, 3, "joy", axes))
    events.sort(key=lambda e: (e[0], e[1]))
    # Each event's stamp: its instant plus the wrapper's latency; a Joy after its frame.
    stamped = []
    last_frame = 0
    for t_ns, order, kind, payload in events:
        stamp = t_ns + round(rng.uniform(0.0, jitter_ns))
        if kind == "frame":
            last_frame = stamp
        elif kind == "joy":
            stamp = max(stamp, last_frame + 100_000)
        stamped.append((stamp, order, kind, payload))
    stamped.sort(key=lambda e: (e[0], e[1]))
    size = tl.width * tl.height * 3
    with open(raw_path, "rb") as raw:
        base = start.to_nsec() + 200_000_000 - stamped[0][0]
        wall0 = time.monotonic() - stamped[0][0] / 1e9
        for t_ns, _, kind, payload in stamped:
            wait = wall0 + t_ns / 1e9 - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            now = rospy.Time(0, base + t_ns)
            clock.publish(Clock(now))
            if kind == "attitude":
                h = math.radians(payload[7]) / 2.0
                m = QuaternionStamped()
                m.header.stamp, m.header.frame_id = now, "body_FLU"
                m.quaternion.w, m.quaternion.z = math.cos(h), math.sin(h)
                pub["attitude"].publish(m)
            elif kind == "state50":
                _, x, y, z, vx, vy, vz, yaw, pitch, down = payload
                v = Vector3Stamped()
                v.header.stamp, v.header.frame_id = now, "ground_ENU"
                v.vector.x, v.vector.y, v.vector.z = vx, vy, vz
                pub["velocity"].publish(v)
                pub["height"].publish(Float32(z))
                g = Vector3Stamped()
                g.header.stamp = now
                # TOPIC_GIMBAL_ANGLES: x pitch, y roll, z yaw (deg, yaw clockwise from north)
                g.vector.x, g.vector.y, g.vector.z = (
                    pitch,
                    0.0,
                    (90.0 - yaw + 180.0) % 360.0 - 180.0,
                )
                pub["gimbal"].publish(g)
                pub["status"].publish(UInt8(ON_GROUND if down else IN_AIR))
                p = PointStamped()
                p.header.stamp, p.header.frame_id = now, "/local"
                p.point.x, p.point.y, p.point.z = x, y, z
                pub["local"].publish(p)
            elif kind == "frame":
                _stamp_ns, _index, px, py = tl.frames[payload]
                raw.seek(payload * size)
                img = Image()
                img.header.stamp, img.header.frame_id = now, "MAIN_CAMERA"
                img.height, img.width, img.encoding = tl.height, tl.width, "rgb8"
                img.is_bigendian, img.step, img.data = 0, tl.width * 3, raw.read(size)
                cams["raw"].publish(img)
                c = CompressedImage()
                c.header = img.header
                c.format, c.data = "rgb8; jpeg compressed bgr8", tl.jpegs[payload]
                cams["jpeg"].publish(c)
                truth = PointStamped()
                truth.header.stamp, truth.header.frame_id = now, "world"
                truth.point.x, truth.point.y = px, py
                pub["truth"].publish(truth)
            else:
                j = Joy()
                j.header.stamp = now
                j.axes = payload
                pub["joy"].publish(j)
    end = rospy.Time(0, base + stamped[-1][0] + 500_000_000)
    for _ in range(10):  # the last messages leave the queues; the clock moves on
        clock.publish(Clock(end))
        time.sleep(0.1)
    rospy.signal_shutdown("done")


if __name__ == "__main__":
    main()
