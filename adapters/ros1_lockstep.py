"""The ROS 1 bridge in lockstep: a rospy controller steps the world frame by frame.

Under ``hil up --ros1 --lockstep`` the ``dji_sdk`` bridge (`hil_adapters.ros1_bridge`)
takes the runner's part of the lockstep protocol (`hil.bus.clock`) for the ROS
controller behind it. Per tick ``k`` (frame ``n``, stamp ``S``):

1. once the world bridge acked ``advanced`` and the bridge holds frame ``n`` and
   has published the telemetry (and ``/clock``) of every state up to ``n``, it
   publishes frame ``n`` on ``main_camera_images``; nothing newer goes out until
   the frame is answered;
2. it waits for the controller's Joy (``flight_control_setpoint_*``) and
   ``gimbal_angle_cmd`` both stamped ``S`` (the frame's capture stamp on the
   simulation clock), forwards them as frame ``n``'s flight then gimbal command
   and acks ``step``; the world bridge applies them as for any runner (the
   schedule's act time).

A controller in lockstep answers every frame it gets: a frame left unanswered
stalls the run, and the launcher ends it after ``ready_timeout_s`` of wall time
naming ``jetson_runner (step on frame n)``. Setpoints stamped otherwise are counted
(``setpoints_unmatched``) and not forwarded. The bridge acks ``ready`` only once
the controller subscribes the camera and its Joy and gimbal publishers are
connected, so the first frame's answer cannot be lost to a link not yet up.
"""

from __future__ import annotations

import threading
from typing import Any

from hil_adapters.common import LockstepLink
from hil_adapters.ros1_convert import Setpoint

from hil import topics

__all__ = ["FLIGHT_TYPE", "GIMBAL_TYPE", "JoinPeers", "Lockstep", "flight_bytes", "gimbal_bytes"]

RUNNER = "jetson_runner"
FLIGHT_TYPE, GIMBAL_TYPE = "hil_msgs/msg/FlightControl", "hil_msgs/msg/GimbalRotation"


def flight_bytes(sp: Setpoint, seq: int, ns: int, landing: bool) -> bytes:
    """Hil's FlightControl for ``sp``, answering frame ``seq`` (stamp ``ns``), as CDR."""
    from hil.msgs.cdr import encode, header, new

    msg = new(
        FLIGHT_TYPE,
        header=header(ns),
        frame_seq=seq,
        pitch=sp.pitch,
        roll=sp.roll,
        yaw=sp.yaw,
        vertical_throttle=sp.vertical,
        roll_pitch_mode=sp.roll_pitch_mode,
        yaw_mode=sp.yaw_mode,
        vertical_mode=sp.vertical_mode,
        coordinate_system=sp.coordinate_system,
        land=landing,
        phase=5 if landing else 0,
    )
    return encode(msg, FLIGHT_TYPE)


def gimbal_bytes(seq: int, ns: int, pitch_deg: float) -> bytes:
    """Hil's GimbalRotation (absolute pitch, deg) answering frame ``seq``, as CDR."""
    from hil.msgs.cdr import encode, header, new

    msg = new(GIMBAL_TYPE, header=header(ns), frame_seq=seq, mode=1, pitch=pitch_deg)
    return encode(msg, GIMBAL_TYPE)


class JoinPeers:
    """`LockstepLink`'s peers from the join file: their publishers' GIDs, no keys.

    Args:
        me: The join file's ``jetson_runner`` entry (``peer_gids``: peer -> topic -> hex).
    """

    def __init__(self, me: dict[str, Any]) -> None:
        self._gids: dict[str, dict[str, str]] = me.get("peer_gids", {})
        self.peer_keys = tuple(self._gids)

    def peer_gid(self, peer: str, topic: str) -> bytes | None:
        """The GID of ``peer``'s publisher of ``topic`` (None: not in the join file)."""
        gid = self._gids.get(peer, {}).get(topic)
        return None if gid is None else bytes.fromhex(gid)


class Lockstep:
    """The runner's side of the lockstep clock for the ROS controller (module doc).

    Args:
        wrapper: The ``/dji_sdk`` node (`hil_adapters.ros1_bridge.Wrapper`); it hands
            its setpoints and gimbal commands here (`take_flight`, `take_gimbal`).
        bus: The bridge's Zenoh session, opened as ``jetson_runner``.
        me: The join file's ``jetson_runner`` entry.
    """

    def __init__(self, wrapper: Any, bus: Any, me: dict[str, Any]) -> None:
        self.wrapper = wrapper
        published = (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION)
        self.link = LockstepLink(bus, RUNNER, published, JoinPeers(me))  # type: ignore[arg-type]
        self.lock = threading.Lock()
        self.frames: dict[int, Any] = {}  # capture stamp (ns) -> the frame's sample
        self.flights: dict[int, Setpoint] = {}  # stamp (ns) -> the first setpoint so stamped
        self.gimbals: dict[int, float] = {}  # stamp (ns) -> absolute pitch, deg
        self.awaited: int | None = None  # the stamp of the frame out, not yet answered
        self.steps = 0
        self.unmatched = 0

    def on_frame(self, sample: Any) -> None:
        """A camera frame (a decision frame: the camera renders only those), by stamp."""
        from hil.msgs.cdr import decode, stamp_ns

        img = decode(sample.data, sample.typename)
        with self.lock:
            self.frames[stamp_ns(img.header)] = sample
        self.link.notify()

    def _stamp_ns(self, stamp: Any) -> int | None:
        return None if stamp is None else int(stamp.to_nsec()) - self.wrapper.start_ns

    def take_flight(self, sp: Setpoint, stamp: Any) -> None:
        """A forwardable setpoint, stamped ``stamp`` (ROS time): kept if it answers the frame."""
        self._take(self.flights, sp, stamp)

    def take_gimbal(self, pitch_deg: float, stamp: Any) -> None:
        """A gimbal command's absolute pitch, stamped ``stamp``: kept as `take_flight`."""
        self._take(self.gimbals, pitch_deg, stamp)

    def _take(self, kept: dict[int, Any], value: Any, stamp: Any) -> None:
        # The first answer stamped as the frame out is kept; any other is counted.
        ns = self._stamp_ns(stamp)
        with self.lock:
            if ns is None or ns != self.awaited or ns in kept:
                self.unmatched += 1
                return
            kept[ns] = value
        self.link.notify()

    def _ready_to_start(self) -> bool:
        """The controller is there: camera subscribed, Joy and gimbal links up."""
        w = self.wrapper
        generic, enu, gimbal = (sub.get_num_connections() > 0 for sub in w.subs)
        return w.joined_at is not None and (generic or enu) and gimbal

    def run(self, stop: threading.Event) -> None:
        """Tick after tick, until stopped or the world bridge's ``end``."""
        from hil.core.schedule import CAMERA_FPS, frame_stamp_ns

        link, acks, k = self.link, self.link.acks, 0
        while not stop.is_set():
            if self._ready_to_start():
                link.poll_ready()

            def due(k: int = k) -> bool:
                if acks.find("dji_bridge", ("end",), k) is not None:
                    return True
                adv = acks.find("dji_bridge", ("advanced",), k)
                if adv is None:
                    return False
                ns = frame_stamp_ns(adv.frame, CAMERA_FPS)
                with self.lock:
                    return ns in self.frames and self.wrapper.published_ns >= ns

            if not link.wait(due, 0.1):
                continue
            end = acks.find("dji_bridge", ("end",), k)
            if end is not None:
                self.wrapper.touched = self.wrapper.touched or bool(end.report.get("landed"))
                return
            adv = acks.find("dji_bridge", ("advanced",), k)
            assert adv is not None
            if not self._step(adv.frame, frame_stamp_ns(adv.frame, CAMERA_FPS), stop):
                return
            link.ack("step", k, adv.frame, outputs=2)
            acks.forget_before(k + 1)
            k += 1

    def _step(self, n: int, ns: int, stop: threading.Event) -> bool:
        """Frame ``n`` out, its answer in and forwarded; False when stopped first."""
        with self.lock:
            sample = self.frames.pop(ns)
            for old in [s for s in self.frames if s < ns]:
                del self.frames[old]
            self.awaited = ns
        self.wrapper.publish_frame(sample)

        def answered() -> bool:
            with self.lock:
                return ns in self.flights and ns in self.gimbals

        while not self.link.wait(answered, 0.1):
            if stop.is_set():
                return False
        with self.lock:
            sp, pitch = self.flights.pop(ns), self.gimbals.pop(ns)
            self.awaited = None
        w = self.wrapper
        w.forward(w.flight, flight_bytes(sp, n, ns, w.landing))
        w.forward(w.gimbal, gimbal_bytes(n, ns, pitch))
        self.steps += 1
        return True

    def report(self) -> dict[str, Any]:
        """For the bridge's report."""
        return {"lockstep_steps": self.steps, "setpoints_unmatched": self.unmatched}
