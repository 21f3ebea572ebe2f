"""The DJI Onboard SDK ROS wrapper (dji_sdk) on a ROS 1 master, flying hil's aircraft.

An unchanged ROS 1 controller written against the ``dji_sdk`` wrapper (3.x, its
default subscription path) flies hil's simulated aircraft through this node. It runs
under Debian's Python (rospy) with the venv's site-packages appended (zenoh is an
abi3 wheel, the venv's CPython is the same 3.11: docs/decisions.md), so one process
speaks both: a rospy node ``/dji_sdk`` on the ROS 1 master, and a Zenoh session in
the run of ``hil up --ros1 --external jetson-runner`` under the runner's identity
from the join file (its GID key: the bridge obeys exactly these GIDs, so the same
command gate applies as to any runner).

On the master it publishes ``/dji_sdk/main_camera_images`` (raw ``rgb8``, and
``.../compressed`` when hil's camera sends JPEG or, as image_transport, while
subscribed) and the wrapper's telemetry at its
packages' rates on the simulation clock (the scenario's start time plus the
sample's stamp; ``/clock`` too, for ``use_sim_time``): ``imu`` at 400 Hz and
``attitude``, ``angular_velocity_fused``, ``acceleration_ground_fused`` at 100 Hz
(the points between two 50 Hz states interpolated), ``gps_position``, ``gps_health``,
``velocity``, ``height_above_takeoff``, ``gimbal_angle``, ``flight_status``,
``display_mode`` and, once ``set_local_pos_ref`` was called, ``local_position`` at
50 Hz. It serves ``sdk_control_authority``, ``drone_task_control`` (answered as
`hil_adapters.ros1_convert.task_answer`) and ``set_local_pos_ref`` with the
wrapper's types (`hil_adapters.ros1_types`) and takes
``flight_control_setpoint_generic``, ``flight_control_setpoint_ENUvelocity_yawrate``
and ``gimbal_angle_cmd``. A setpoint without control authority is dropped, as the
flight controller drops it (the wrapper forwards it unchecked), and counted; one in
a mode hil's aircraft does not fly is refused, counted by reason and logged once.

It announces ``jetson_runner`` on Zenoh only once a ROS node subscribes the camera:
the run's join timeout is the ROS controller's. With ``--lockstep`` it follows the
lockstep clock for the controller (`hil_adapters.ros1_lockstep`). Its report's
``digest`` is over the commands it forwarded, in order.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

from hil_adapters.common import NodeParser, node_description, write_report
from hil_adapters.ros1_convert import (
    CONTROL_ID,
    CONTROL_SET,
    FLAG_ENU_VELOCITY_YAWRATE,
    OBTAIN_OK,
    RELEASE_OK,
    TASK_ID,
    RateGate,
    Refused,
    Setpoint,
    between,
    display_mode,
    enu_to_gps,
    gimbal_angles,
    lerp_yaw,
    motion,
    quaternion_from_yaw,
    setpoint,
    task_answer,
)
from hil_adapters.ros1_lockstep import (
    FLIGHT_TYPE,
    GIMBAL_TYPE,
    Lockstep,
    flight_bytes,
    gimbal_bytes,
)
from hil_adapters.ros1_master import on_master

from hil import topics
from hil.errors import UsageError

__all__ = ["add_arguments", "cli"]

NODE = "ros1_bridge"
RUNNER = "jetson_runner"
IN_AIR, ON_GROUND = 2, 1  # A3/N3 flight status (dji_sdk.h)
GPS_HEALTH = 5  # gps_health's best (0-5): the simulation's position is exact
JPEG_QUALITY = 80  # image_transport's compressed plugin's default (compressed_image_transport)
#: The wrapper's packages on its subscription path (dji_sdk_node.cpp, initDataSubscribeFromFC;
#: imu from the 400 Hz hard-sync package).
RATE_IMU_HZ, RATE_FAST_HZ, RATE_SLOW_HZ = 400, 100, 50
#: What the LAND task sends at 10 Hz: zero body velocities, and ``land``.
_HOVER = Setpoint(0.0, 0.0, 0.0, 0.0, 1, 1, 0, 1)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the ROS 1 bridge's options to ``p``."""
    p.add_argument("--join", type=Path, required=True, help="hil up's join file")
    p.add_argument("--report", type=Path, help="write the JSON summary here at exit")
    p.add_argument("--exit-with", type=int, help="stop when this process is gone")
    p.add_argument("--start-master", action="store_true", help="start roscore at ROS_MASTER_URI")
    p.add_argument("--types-dir", type=Path, help="where to generate the dji_sdk classes")
    p.add_argument("--lockstep", action="store_true", help="step with the lockstep clock")


def _rates(prev: tuple[int, Any] | None, ns: int, s: Any) -> tuple[float, Any, Any]:
    """`motion` between the state before (``(stamp_ns, state)``) and ``s`` at ``ns``."""
    if prev is None:
        return motion(0.0, 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    p, v = prev[1], s.velocity
    v0, v1 = (p.velocity.x, p.velocity.y, p.velocity.z), (v.x, v.y, v.z)
    return motion((ns - prev[0]) / 1e9, p.yaw_deg, s.yaw_deg, v0, v1)


class Wrapper:
    """The ``/dji_sdk`` node: telemetry out, services and setpoints in, forwarded on Zenoh."""

    def __init__(self, bus: Any, join: dict[str, Any], start_ns: int) -> None:
        import rospy
        from dji_sdk.msg import Gimbal
        from dji_sdk.srv import DroneTaskControl, SDKControlAuthority, SetLocalPosRef
        from geometry_msgs.msg import PointStamped, QuaternionStamped, Vector3Stamped
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import CompressedImage, Image, Imu, Joy, NavSatFix
        from std_msgs.msg import Float32, UInt8

        self.bus, self.start_ns, self.lock = bus, start_ns, threading.Lock()
        self.me = join["nodes"][RUNNER]
        self.peer_gids = {
            topic: {bytes.fromhex(g)}
            for gids in self.me.get("peer_gids", {}).values()
            for topic, g in gids.items()
        }
        self.authority = False
        self.landing = False
        self.touched = False
        self.local_ref: tuple[float, float, float] | None = None
        self.state: Any = None
        self.last_state: tuple[int, Any] | None = None
        self.frame_seq = 0
        self.pending: Any = None  # the newest frame not yet published (`on_frame`)
        self.frame_ready = threading.Event()
        self.gimbal_deg = -90.0
        self.sink: Lockstep | None = None  # lockstep: the answers go there (ros1_lockstep)
        self.digest = hashlib.sha256()  # over the commands forwarded, in order
        self.published_ns = -1  # the stamp of the last state whose telemetry went out
        self.counts: Counter[str] = Counter()
        self.refused: Counter[str] = Counter()
        self.tasks: list[dict[str, Any]] = []
        self.modes: Counter[str] = Counter()  # forwarded setpoints by mode
        self.rate100, self.rate50 = RateGate(RATE_FAST_HZ), RateGate(RATE_SLOW_HZ)
        self.rate400 = RateGate(RATE_IMU_HZ)
        self.joined_at: float | None = None
        self.t0 = time.monotonic()
        self.flight = bus.publisher(topics.FLIGHT_CONTROL, FLIGHT_TYPE)
        self.gimbal = bus.publisher(topics.GIMBAL_ROTATION, GIMBAL_TYPE)
        ns = "dji_sdk/"
        self.pub = {
            "clock": rospy.Publisher("/clock", Clock, queue_size=10),
            "attitude": rospy.Publisher(ns + "attitude", QuaternionStamped, queue_size=10),
            "imu": rospy.Publisher(ns + "imu", Imu, queue_size=10),
            "velocity": rospy.Publisher(ns + "velocity", Vector3Stamped, queue_size=10),
            "height": rospy.Publisher(ns + "height_above_takeoff", Float32, queue_size=10),
            "gimbal": rospy.Publisher(ns + "gimbal_angle", Vector3Stamped, queue_size=10),
            "status": rospy.Publisher(ns + "flight_status", UInt8, queue_size=10),
            "gps": rospy.Publisher(ns + "gps_position", NavSatFix, queue_size=10),
            "gps_health": rospy.Publisher(ns + "gps_health", UInt8, queue_size=10),
            "display_mode": rospy.Publisher(ns + "display_mode", UInt8, queue_size=10),
            "rate": rospy.Publisher(ns + "angular_velocity_fused", Vector3Stamped, queue_size=10),
            "accel": rospy.Publisher(
                ns + "acceleration_ground_fused", Vector3Stamped, queue_size=10
            ),
            "local": rospy.Publisher(ns + "local_position", PointStamped, queue_size=10),
            "ref": rospy.Publisher(ns + "local_frame_ref", NavSatFix, queue_size=1, latch=True),
            "raw": rospy.Publisher(ns + "main_camera_images", Image, queue_size=2),
            "jpeg": rospy.Publisher(
                ns + "main_camera_images/compressed", CompressedImage, queue_size=2
            ),
        }
        kinds = (QuaternionStamped, Vector3Stamped, PointStamped, Float32, UInt8, Imu)
        self.msg = {k.__name__: k for k in (*kinds, NavSatFix, Image, CompressedImage, Clock)}
        self.services = [
            rospy.Service(ns + "sdk_control_authority", SDKControlAuthority, self.on_authority),
            rospy.Service(ns + "drone_task_control", DroneTaskControl, self.on_task),
            rospy.Service(ns + "set_local_pos_ref", SetLocalPosRef, self.on_local_ref),
        ]
        self.Resp = {
            "authority": SDKControlAuthority._response_class,
            "task": DroneTaskControl._response_class,
            "ref": SetLocalPosRef._response_class,
        }
        self.subs = [
            rospy.Subscriber(ns + "flight_control_setpoint_generic", Joy, self.on_generic),
            rospy.Subscriber(
                ns + "flight_control_setpoint_ENUvelocity_yawrate", Joy, self.on_enu_velocity
            ),
            rospy.Subscriber(ns + "gimbal_angle_cmd", Gimbal, self.on_gimbal),
        ]

    def stamp(self, header_ns: int) -> Any:
        """A ROS time on the simulation clock: the scenario's start plus ``header_ns``."""
        import genpy

        ns = self.start_ns + header_ns
        return genpy.Time(ns // 1_000_000_000, ns % 1_000_000_000)

    def _trusted(self, sample: Any) -> bool:
        wanted = self.peer_gids.get(sample.topic)
        ok = wanted is None or (sample.attachment is not None and sample.attachment.gid in wanted)
        if not ok:
            self.counts["samples_ignored"] += 1
        return ok

    # --- from hil ---
    def on_state(self, sample: Any) -> None:
        """One UavState: ``/clock``, and each topic whose package rate is due.

        The 100 and 400 Hz packages' points between two 50 Hz states are
        interpolated and sent with the later state (up to 17.5 ms after their
        stamps): hil's states are the camera's clock, so they cannot come faster.
        """
        from hil.msgs.cdr import decode, stamp_ns

        if not self._trusted(sample):
            return
        s = decode(sample.data, "hil_msgs/msg/UavState")
        ns = stamp_ns(s.header)
        with self.lock:
            prev, self.last_state, self.state = self.last_state, (ns, s), s
        self.pub["clock"].publish(self.msg["Clock"](self.stamp(ns)))
        self.touched = self.touched or bool(s.landed)
        moved = _rates(prev, ns, s)
        t0, yaw0 = (ns, s.yaw_deg) if prev is None else (prev[0], prev[1].yaw_deg)
        # The 400 Hz grid holds the 100 Hz one: each point is published by each due gate.
        for t in [*between(t0, ns, self.rate400.period_ns), ns]:
            now = self.stamp(t)
            yaw = s.yaw_deg if t == ns else lerp_yaw(yaw0, s.yaw_deg, (t - t0) / (ns - t0))
            if self.rate100.due(t):
                self._publish_100hz(now, yaw, moved)
                self.counts["samples_interpolated"] += t != ns
            if self.rate400.due(t):
                self._publish_imu(now, yaw, moved)
        if self.rate50.due(ns):
            self._publish_50hz(self.stamp(ns), s)
        self.counts["states"] += 1
        self.published_ns = ns

    def _vector(self, now: Any, frame: str, x: float, y: float, z: float) -> Any:
        v = self.msg["Vector3Stamped"]()
        v.header.stamp, v.header.frame_id = now, frame
        v.vector.x, v.vector.y, v.vector.z = x, y, z
        return v

    def _publish_100hz(self, now: Any, yaw_deg: float, moved: tuple[float, Any, Any]) -> None:
        """The 100 Hz package's topics: attitude and the fused rates."""
        att = self.msg["QuaternionStamped"]()
        att.header.stamp, att.header.frame_id = now, "body_FLU"
        q = att.quaternion
        q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw_deg)
        self.pub["attitude"].publish(att)
        rate, acc_enu, _ = moved
        self.pub["rate"].publish(self._vector(now, "body_FLU", 0.0, 0.0, rate))
        self.pub["accel"].publish(self._vector(now, "ground_ENU", *acc_enu))

    def _publish_imu(self, now: Any, yaw_deg: float, moved: tuple[float, Any, Any]) -> None:
        """``imu``: the hard-sync package's (dji_sdk_node_publisher.cpp, ``publish400HzData``)."""
        q = quaternion_from_yaw(yaw_deg)
        rate, _, acc_flu = moved
        imu = self.msg["Imu"]()
        imu.header.stamp, imu.header.frame_id = now, "body_FLU"
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = q
        imu.angular_velocity.z = rate
        acc, (ax, ay, az) = imu.linear_acceleration, acc_flu
        acc.x, acc.y, acc.z = ax, ay, az + 9.81  # an accelerometer reads gravity as up
        self.pub["imu"].publish(imu)

    def _publish_50hz(self, now: Any, s: Any) -> None:
        """The 50 Hz package's topics (dji_sdk_node_publisher.cpp, ``publish50HzData``)."""
        m, p = self.msg, s.position
        fix = m["NavSatFix"]()
        fix.header.stamp, fix.header.frame_id = now, "/gps"
        fix.latitude, fix.longitude, fix.altitude = enu_to_gps(p.x, p.y, p.z)
        self.pub["gps"].publish(fix)
        if self.local_ref is not None:
            loc = m["PointStamped"]()
            loc.header.stamp, loc.header.frame_id = now, "/local"
            rx, ry, rz = self.local_ref
            loc.point.x, loc.point.y, loc.point.z = p.x - rx, p.y - ry, p.z - rz
            self.pub["local"].publish(loc)
        self.pub["height"].publish(m["Float32"](s.altitude_m))
        self.pub["status"].publish(m["UInt8"](ON_GROUND if s.landed else IN_AIR))
        v = s.velocity
        self.pub["velocity"].publish(self._vector(now, "ground_ENU", v.x, v.y, v.z))
        self.pub["gps_health"].publish(m["UInt8"](GPS_HEALTH))
        gimbal = self._vector(now, "", *gimbal_angles(s.gimbal_pitch_deg, s.yaw_deg))
        self.pub["gimbal"].publish(gimbal)
        mode = display_mode(self.authority, self.landing, bool(s.landed))
        self.pub["display_mode"].publish(m["UInt8"](mode))

    def on_frame(self, sample: Any) -> None:
        """One camera frame in: the newest, for `publish_frames` (a live camera's rule).

        One not yet sent when the next comes is dropped and counted: else a bridge
        slower than the camera would hand the controller ever older frames.
        """
        if not self._trusted(sample):
            return
        with self.lock:
            self.counts["frames_dropped_behind"] += self.pending is not None
            self.pending = sample
        self.frame_ready.set()

    def publish_frames(self, stop: threading.Event) -> None:
        """Publish the newest frame as it comes (`on_frame`), until ``stop``."""
        while not stop.is_set():
            if not self.frame_ready.wait(0.1):
                continue
            with self.lock:
                sample, self.pending = self.pending, None
                self.frame_ready.clear()
            if sample is not None:
                self.publish_frame(sample)

    def publish_frame(self, sample: Any) -> None:
        """One camera frame: ``main_camera_images`` (raw rgb8), and its JPEG as it came."""
        import cv2
        from hil_adapters.ros1_convert import rgb8_pixels

        from hil.msgs.cdr import decode, stamp_ns

        img, m, jpeg = (
            decode(sample.data, sample.typename),
            self.msg,
            sample.topic == topics.CAMERA_IMAGE,
        )
        now = self.stamp(stamp_ns(img.header))
        if jpeg:
            self._publish_jpeg(now, bytes(img.data))
        pixels = rgb8_pixels(img, jpeg)
        raw = m["Image"]()
        raw.header.stamp, raw.header.frame_id = now, "MAIN_CAMERA"
        raw.height, raw.width = pixels.shape[:2]
        raw.encoding, raw.is_bigendian, raw.step = "rgb8", 0, raw.width * 3
        raw.data = pixels.tobytes()
        self.pub["raw"].publish(raw)
        if not jpeg and self.pub["jpeg"].get_num_connections():
            # As image_transport's compressed plugin: encoded only while subscribed (a
            # rosbag of raw 1280x720 frames is 83 MB/s), after the raw frame goes out.
            ok, data = cv2.imencode(
                ".jpg", pixels[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
            )
            if ok:
                self._publish_jpeg(now, data.tobytes())
                self.counts["jpeg_encoded"] += 1
        with self.lock:
            self.frame_seq += 1
        self.counts["frames"] += 1

    def _publish_jpeg(self, now: Any, data: bytes) -> None:
        jpeg = self.msg["CompressedImage"]()
        jpeg.header.stamp, jpeg.header.frame_id = now, "MAIN_CAMERA"
        jpeg.format, jpeg.data = "rgb8; jpeg compressed bgr8", data
        self.pub["jpeg"].publish(jpeg)

    def join_runner(self) -> None:
        """Announce ``jetson_runner``: the ROS controller has subscribed the camera."""
        from hil.bus.keys import node_token

        self.joined_at = time.monotonic() - self.t0
        if self.sink is None:  # in lockstep the session itself is the runner's
            token = node_token(self.bus.zid, RUNNER)
            self.runner_token = self.bus.session.liveliness().declare_token(token)

    # --- from the ROS controller ---
    def on_generic(self, joy: Any) -> None:
        """``flight_control_setpoint_generic``: axes x, y, z, yaw and the flag."""
        self._setpoint(list(joy.axes), None, joy.header.stamp)

    def on_enu_velocity(self, joy: Any) -> None:
        """``flight_control_setpoint_ENUvelocity_yawrate``: the flag is the topic's."""
        self._setpoint(list(joy.axes), FLAG_ENU_VELOCITY_YAWRATE, joy.header.stamp)

    def _setpoint(self, axes: list[float], flag: int | None, stamp: Any = None) -> None:
        self.counts["setpoints"] += 1
        if not self.authority:  # the flight controller ignores a stick it has not given
            self._refuse("no_authority", "a setpoint without control authority")
            return
        if self.landing:
            self._refuse("landing", "a setpoint during the LAND task")
            return
        try:
            sp = setpoint(axes, flag)
        except Refused as exc:
            self._refuse(exc.reason, str(exc))
            return
        self._send(sp, stamp)
        self.modes[sp.mode] += 1
        self.counts["setpoints_forwarded"] += 1
        if not sp.stable:
            self.counts["setpoints_stable_off"] += 1

    def _refuse(self, reason: str, detail: str) -> None:
        """Count a refused setpoint; say it on the node's log the first time per reason."""
        import rospy

        if not self.refused[reason]:
            rospy.logwarn("dji_sdk: setpoint refused (%s): %s; counted", reason, detail)
        self.refused[reason] += 1

    def _send(self, sp: Setpoint, stamp: Any = None) -> None:
        """Forward ``sp`` (in lockstep: to `Lockstep`, which forwards frame by frame)."""
        if self.sink is not None:
            self.sink.take_flight(sp, stamp)
            return
        with self.lock:
            seq, ns = self.frame_seq, (0 if self.last_state is None else self.last_state[0])
        self.forward(self.flight, flight_bytes(sp, seq, ns, self.landing))

    def forward(self, pub: Any, data: bytes) -> None:
        """Publish one command to hil, counted into the digest."""
        self.digest.update(data)
        pub.publish(data, time.time_ns())

    def on_gimbal(self, cmd: Any) -> None:
        """``gimbal_angle_cmd`` (dji_sdk/Gimbal, rad; mode bit 0: absolute)."""
        self.counts["gimbal_commands"] += 1
        if not math.isfinite(cmd.pitch):
            self.refused["gimbal_not_finite"] += 1
            return
        # float32 rad: -90 deg comes as -90.0000025, outside the gimbal's range at the
        # gate; to 1e-4 deg (float32's precision here) it is -90 again.
        pitch = round(math.degrees(cmd.pitch), 4)
        with self.lock:
            self.gimbal_deg = pitch if cmd.mode & 1 else self.gimbal_deg + pitch
            seq, ns, deg = self.frame_seq, (self.last_state or (0, None))[0], self.gimbal_deg
        if self.sink is not None:
            self.sink.take_gimbal(deg, cmd.header.stamp)
            return
        self.forward(self.gimbal, gimbal_bytes(seq, ns, deg))

    def on_authority(self, req: Any) -> Any:
        """``sdk_control_authority``: obtain (nonzero) or release, answered as the FC acks."""
        self.counts["authority_requests"] += 1
        self.authority = bool(req.control_enable)
        ack = OBTAIN_OK if self.authority else RELEASE_OK
        return self.Resp["authority"](True, CONTROL_SET, CONTROL_ID, ack)

    def on_task(self, req: Any) -> Any:
        """``drone_task_control``: answered as `task_answer` says; LAND lands."""
        with self.lock:
            landed = bool(self.state is not None and self.state.landed)
        answer = task_answer(int(req.task), self.authority, landed, self.landing)
        if answer.result:
            self.landing = True
        self.tasks.append({"task": int(req.task), "result": answer.result})
        if not answer.known:
            return self.Resp["task"](False, 0, 0, 0)
        return self.Resp["task"](answer.result, CONTROL_SET, TASK_ID, answer.ack_data)

    def on_local_ref(self, req: Any) -> Any:
        """``set_local_pos_ref``: ``local_position`` from here on (GPS health is 5)."""
        with self.lock:
            s = self.state
        if s is None:
            return self.Resp["ref"](False)
        self.local_ref = (s.position.x, s.position.y, s.position.z)
        fix = self.msg["NavSatFix"]()
        fix.latitude, fix.longitude, fix.altitude = enu_to_gps(*self.local_ref)
        self.pub["ref"].publish(fix)
        return self.Resp["ref"](True)

    def tick(self) -> None:
        """Join once the controller subscribes the camera; while landing, LAND at 10 Hz.

        The join waits for no frame: hil's camera starts only once the runner is seen.
        """
        if self.joined_at is None and self.pub["raw"].get_num_connections() > 0:
            self.join_runner()
        if self.landing:
            self._send(_HOVER)

    def last_words(self) -> None:
        """Before the node goes (hil up stops it at the touchdown): on ground, said again.

        rospy publishes from a queue: the last state's ``flight_status`` could be lost
        at shutdown, and a controller waiting for "on ground" would wait for ever.
        """
        if self.touched:
            self.pub["status"].publish(self.msg["UInt8"](ON_GROUND))
            time.sleep(0.3)

    def report(self) -> dict[str, Any]:
        """The node's JSON summary."""
        return {
            "node": NODE,
            "joined_after_s": self.joined_at,
            "authority": self.authority,
            "landing": self.landing,
            **{k: int(v) for k, v in self.counts.items()},
            "setpoints_refused": dict(self.refused),
            "setpoints_by_mode": dict(self.modes),
            "tasks": self.tasks,
            "digest": self.digest.hexdigest(),
            **({} if self.sink is None else self.sink.report()),
        }


def _serve(args: Any, join: dict[str, Any], start_ns: int, stop: threading.Event) -> dict[str, Any]:
    import rospy
    from hil_adapters.ros1_types import generate

    from hil.bus import ZenohConfig, ZenohTransport

    types_dir = args.types_dir or Path(tempfile.mkdtemp(prefix="hil-dji-sdk-"))
    if not (types_dir / "dji_sdk" / "srv" / "__init__.py").is_file():  # hil up made them
        generate(types_dir)
    sys.path.insert(0, str(types_dir))
    me = join["nodes"][RUNNER]
    config = ZenohConfig(listen=tuple(me["listen"]), connect=tuple(me["connect"]))
    # In lockstep the session is the runner's: its subscriptions are those the others
    # wait for before the clock starts (hil.bus.clock, missing_subscribers).
    node = RUNNER if args.lockstep else NODE
    with ZenohTransport(config, node=node, gid_key=bytes.fromhex(me["gid_key"])) as bus:
        if args.lockstep:  # hil up waits for the node by its own name too
            from hil.bus.keys import node_token

            own = bus.session.liveliness().declare_token(node_token(bus.zid, NODE))  # noqa: F841
        rospy.init_node("dji_sdk", anonymous=False, disable_signals=True)
        wrapper = Wrapper(bus, join, start_ns)
        frames_done = threading.Event()  # set at the end, before rospy shuts down
        sink = wrapper.sink = Lockstep(wrapper, bus, me) if args.lockstep else None
        loop = wrapper.publish_frames if sink is None else sink.run
        frames = threading.Thread(target=loop, args=(frames_done,), daemon=True)
        frames.start()
        typ = topics.TOPIC_TYPES
        for topic in (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW):
            bus.subscribe(topic, typ[topic], wrapper.on_frame if sink is None else sink.on_frame)
        bus.subscribe(topics.UAV_STATE, typ[topics.UAV_STATE], wrapper.on_state)
        # A second after the touchdown (the first state on ground): the controller sees
        # the last states on ground; hil up's own end is SIGTERM, as for any node.
        touched_at: float | None = None
        while not stop.wait(0.1) and not rospy.is_shutdown():
            wrapper.tick()
            if wrapper.touched:
                touched_at = touched_at or time.monotonic()
                if time.monotonic() - touched_at >= 1.0:
                    break
        frames_done.set()
        frames.join(timeout=2.0)
        wrapper.last_words()
        rospy.signal_shutdown("hil up stopped")
        return wrapper.report()


def cli(argv: list[str] | None = None, prog: str = "hil node ros1-bridge") -> int:
    """Run the node until the touchdown report, SIGTERM or the master's end."""
    from hil.signals import exit_with_parent, stop_on_signals
    from hil.sim.scenario import load_scenario

    parser = NodeParser(prog=prog, description=node_description(sys.modules[__name__]))
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        join = json.loads(args.join.read_text(encoding="utf-8"))
        if RUNNER not in join["nodes"]:
            raise KeyError(RUNNER)
    except (OSError, ValueError, KeyError) as exc:
        raise UsageError(f"{prog}: --join {args.join}: no {RUNNER} entry ({exc})") from None
    start_ns = load_scenario(join["scenario"]).start_time_ns
    if args.exit_with is not None:
        exit_with_parent(args.exit_with)

    def serve() -> None:
        with stop_on_signals() as stop:
            report = _serve(args, join, start_ns, stop)
        write_report(args.report, report)

    return on_master(prog, args.start_master, serve)
