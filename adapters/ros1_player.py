"""A ROS 1 bag played to an unchanged ROS controller, frame by frame (``hil replay --ros1``).

The ``dji_sdk`` side of an open-loop replay: this process stands where the wrapper
stood when the bag was recorded. It runs under Debian's Python (rospy, rosbag) with
the venv's site-packages appended (cv2, numpy), as the ROS 1 bridge does. On the
master it sets ``/use_sim_time``, publishes ``/clock`` and every topic of the bag
but the controller's own (the wrapper's command topics, `CONTROLLER_TOPICS`), serves
``sdk_control_authority``, ``set_local_pos_ref`` and ``drone_task_control`` as the
wrapper answers them, and takes the controller's setpoints.

It plays in lockstep with the controller, not at the bag's pace: the frames it
sends are those the plan names (the frames the log's own controller answered), each
as ``sensor_msgs/Image`` rgb8 on the raw camera topic (a ``.../compressed`` frame
decoded), and each only once every stamped topic has been sent up to the frame's
capture stamp (its first message stamped at or after it, as message_filters pairs
by stamp), so the controller holds the telemetry it held then. It then waits for
the controller's Joy stamped with the frame's capture stamp before it goes on
(``answer_timeout_s`` of wall time: the frame counts as unanswered). Header-less
topics go out in the bag's order. The report holds each answer's axes by stamp.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Collection, Iterable, Iterator
from pathlib import Path
from typing import Any

from hil_adapters.common import NodeParser, node_description, write_report
from hil_adapters.ros1_convert import (
    CONTROL_ID,
    CONTROL_SET,
    OBTAIN_OK,
    RELEASE_OK,
    TASK_ID,
    task_answer,
)
from hil_adapters.ros1_master import on_master

from hil.errors import UsageError

__all__ = ["CONTROLLER_TOPICS", "add_arguments", "cli", "playlist"]

_NS = "/dji_sdk/"
#: What a controller publishes to the wrapper (dji_sdk_node.cpp's subscribers): never
#: played from the bag, the controller under test sends them.
CONTROLLER_TOPICS = frozenset(
    _NS + t
    for t in (
        "flight_control_setpoint_generic",
        "flight_control_setpoint_ENUvelocity_yawrate",
        "flight_control_setpoint_ENUposition_yaw",
        "flight_control_setpoint_rollpitch_yawrate_zposition",
        "flight_control_setpoint_rollpitch_yawrate_zvelocity",
        "gimbal_angle_cmd",
        "gimbal_speed_cmd",
    )
)
#: Answered setpoints are taken from these (Joy): the generic one and ENU velocity.
_ANSWER_TOPICS = (
    _NS + "flight_control_setpoint_generic",
    _NS + "flight_control_setpoint_ENUvelocity_yawrate",
)
_NOT_PLAYED = frozenset({"/clock", "/rosout", "/rosout_agg"})


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the player's options to ``p``."""
    p.add_argument("--plan", type=Path, required=True, help="the replay's plan (JSON)")
    p.add_argument("--report", type=Path, required=True, help="write the answers here")
    p.add_argument("--types-dir", type=Path, required=True, help="the dji_sdk classes")
    p.add_argument("--start-master", action="store_true", help="start roscore at ROS_MASTER_URI")
    p.add_argument("--exit-with", type=int, help="stop when this process is gone")


def _stamp(msg: Any) -> int | None:
    """A message's header stamp in ns, None when it has no header."""
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    return None if stamp is None else int(stamp.to_nsec())


class Player:
    """The wrapper's side of the replay: the bag out, the controller's answers in."""

    def __init__(self, plan: dict[str, Any]) -> None:
        import rospy
        from dji_sdk.msg import Gimbal
        from dji_sdk.srv import DroneTaskControl, SDKControlAuthority, SetLocalPosRef
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import Image, Joy

        self.plan = plan
        self.camera: str = plan["camera"]
        self.raw_topic = self.camera.removesuffix("/compressed")
        self.frames = {int(s) for s in plan["frames"]}
        self.answers: dict[int, list[float]] = {}
        self.unmatched = 0
        self.authority = False
        self.counts = {"authority_requests": 0, "local_ref_requests": 0}
        self.tasks: list[dict[str, Any]] = []
        self.cond = threading.Condition()
        self.pubs: dict[str, Any] = {}
        self.Image, self.Clock = Image, Clock
        # Synchronous publishing (queue_size None): nothing is dropped on the way out,
        # whatever the bag's rate, and each frame leaves after its telemetry.
        self.clock = rospy.Publisher("/clock", Clock, queue_size=None)
        self.raw = rospy.Publisher(self.raw_topic, Image, queue_size=None)
        self.subs = [rospy.Subscriber(t, Joy, self.on_setpoint) for t in _ANSWER_TOPICS]
        # The wrapper takes gimbal commands too: a controller may wait for that link.
        self.gimbal = rospy.Subscriber(_NS + "gimbal_angle_cmd", Gimbal, self.on_gimbal)
        self.gimbal_commands = 0
        self.Resp = {
            "authority": SDKControlAuthority._response_class,
            "task": DroneTaskControl._response_class,
            "ref": SetLocalPosRef._response_class,
        }
        self.services = [
            rospy.Service(_NS + "sdk_control_authority", SDKControlAuthority, self.on_authority),
            rospy.Service(_NS + "drone_task_control", DroneTaskControl, self.on_task),
            rospy.Service(_NS + "set_local_pos_ref", SetLocalPosRef, self.on_local_ref),
        ]
        self.clock_ns = -1

    def on_setpoint(self, joy: Any) -> None:
        """A setpoint: kept as the answer to the frame its stamp names."""
        ns = int(joy.header.stamp.to_nsec())
        with self.cond:
            if ns in self.frames and ns not in self.answers:
                self.answers[ns] = [float(a) for a in joy.axes]
            else:
                self.unmatched += 1
            self.cond.notify_all()

    def on_gimbal(self, cmd: Any) -> None:
        """A gimbal command: counted (the log's gimbal is played, not this one)."""
        with self.cond:
            self.gimbal_commands += 1

    def on_authority(self, req: Any) -> Any:
        """``sdk_control_authority``: granted, as the flight controller acks it."""
        self.counts["authority_requests"] += 1
        self.authority = bool(req.control_enable)
        ack = OBTAIN_OK if self.authority else RELEASE_OK
        return self.Resp["authority"](True, CONTROL_SET, CONTROL_ID, ack)

    def on_task(self, req: Any) -> Any:
        """``drone_task_control``: answered as the wrapper would in the air; not flown."""
        answer = task_answer(int(req.task), self.authority, False, False)
        self.tasks.append({"task": int(req.task), "result": answer.result})
        if not answer.known:
            return self.Resp["task"](False, 0, 0, 0)
        return self.Resp["task"](answer.result, CONTROL_SET, TASK_ID, answer.ack_data)

    def on_local_ref(self, req: Any) -> Any:
        """``set_local_pos_ref``: accepted (the log's ``local_position`` plays on)."""
        self.counts["local_ref_requests"] += 1
        return self.Resp["ref"](True)

    def advertise(self, bag: Any) -> None:
        """A publisher for each topic played, of the class the bag's messages have."""
        import rospy

        for topic in bag.get_type_and_topic_info().topics:
            if topic in CONTROLLER_TOPICS or topic in _NOT_PLAYED or topic == self.camera:
                continue
            first = next(bag.read_messages(topics=[topic]), None)
            if first is not None:
                latch = topic.endswith("local_frame_ref")
                self.pubs[topic] = rospy.Publisher(
                    topic, type(first[1]), queue_size=None, latch=latch
                )

    def controller_there(self) -> bool:
        """The controller subscribes the camera and its setpoint publisher is linked."""
        return self.raw.get_num_connections() > 0 and any(
            s.get_num_connections() > 0 for s in self.subs
        )

    def links_up(self) -> bool:
        """Every subscriber the master knows of a topic played is linked to us.

        A message published before its subscriber's link is up is lost, and a
        controller that misses its first telemetry may never decide.
        """
        import rosgraph
        import rospy

        me = rospy.get_name()
        _, subscribed, _ = rosgraph.Master(me).getSystemState()
        nodes = {topic: [n for n in who if n != me] for topic, who in subscribed}
        pubs = {**self.pubs, self.raw_topic: self.raw, "/clock": self.clock}
        return all(pub.get_num_connections() >= len(nodes.get(t, [])) for t, pub in pubs.items())

    def publish(self, topic: str, msg: Any) -> None:
        """One bag message on its topic."""
        self.pubs[topic].publish(msg)

    def tick_clock(self, ns: int) -> None:
        """``/clock`` forward to ``ns`` (never back)."""
        import genpy

        if ns > self.clock_ns:
            self.clock_ns = ns
            self.clock.publish(self.Clock(clock=genpy.Time(ns // 10**9, ns % 10**9)))

    def send_frame(self, msg: Any, timeout_s: float) -> bool:
        """Frame ``msg`` as rgb8, then its answer awaited; whether it came."""
        import numpy as np
        from hil_adapters.ros1_convert import rgb8_pixels

        ns = _stamp(msg)
        assert ns is not None
        jpeg = not hasattr(msg, "encoding")
        data = np.frombuffer(msg.data, np.uint8)  # rosbag gives bytes
        if jpeg:
            pixels = rgb8_pixels(argparse.Namespace(data=data), True)
        else:
            shaped = argparse.Namespace(
                data=data, height=msg.height, width=msg.width, encoding=msg.encoding
            )
            pixels = rgb8_pixels(shaped, False)
        img = self.Image()
        img.header = msg.header
        img.height, img.width = pixels.shape[:2]
        img.encoding, img.is_bigendian, img.step = "rgb8", 0, img.width * 3
        img.data = pixels.tobytes()
        self.tick_clock(ns)
        self.raw.publish(img)
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while ns not in self.answers:
                left = deadline - time.monotonic()
                if left <= 0 or not self.controller_there():
                    return False
                self.cond.wait(min(left, 0.1))
        return True


def _last_stamps(bag: Any, camera: str) -> dict[str, int]:
    """Each stamped topic's last stamp (the camera's and the controller's left out)."""
    last: dict[str, int] = {}
    skip = {camera} | CONTROLLER_TOPICS | _NOT_PLAYED
    played = [t for t in bag.get_type_and_topic_info().topics if t not in skip]
    for topic, msg, _ in bag.read_messages(topics=played):
        ns = _stamp(msg)
        if ns is not None:
            last[topic] = max(last.get(topic, ns), ns)
    return last


def _messages(bag: Any, camera: str) -> Iterator[tuple[str, Any]]:
    skip = CONTROLLER_TOPICS | _NOT_PLAYED
    for topic, msg, _ in bag.read_messages():
        if topic not in skip or topic == camera:
            yield topic, msg


#: One step of the play: ``("message", topic, msg)`` or ``("frame", camera, msg)``.
Step = tuple[str, str, Any]


def playlist(
    messages: Iterable[tuple[str, Any]],
    camera: str,
    wanted: Collection[int],
    last: dict[str, int],
    stamp: Callable[[Any], int | None] = _stamp,
) -> Iterator[Step]:
    """The order of the play: the bag's messages in order, each wanted frame held back.

    A frame goes out as soon as every stamped topic has gone out up to its capture
    stamp (a message stamped at or after it), or has no message left that late
    (``last``: each stamped topic's last stamp in the bag). Frames keep their order;
    header-less messages keep the bag's.

    Args:
        messages: ``(topic, message)`` in the bag's order, the camera's among them.
        camera: The camera topic.
        wanted: The capture stamps of the frames to send; other frames are not sent.
        last: Each stamped topic's last stamp.
        stamp: A message's header stamp in ns, None without a header.
    """
    sent: dict[str, int] = {}  # stamped topic -> the newest stamp sent
    frames: deque[tuple[int, Any]] = deque()

    def covered(ns: int) -> bool:
        return all(sent.get(t, -1) >= ns or end < ns for t, end in last.items())

    for topic, msg in messages:
        ns = stamp(msg)
        if topic == camera:
            if ns in wanted:
                frames.append((ns, msg))
        else:
            if ns is not None:
                sent[topic] = max(sent.get(topic, ns), ns)
            yield ("message", topic, msg)
        while frames and covered(frames[0][0]):
            yield ("frame", camera, frames.popleft()[1])
    for _, msg in frames:
        yield ("frame", camera, msg)


def play(player: Player, bag: Any, answer_timeout_s: float) -> dict[str, int]:
    """The bag out in `playlist`'s order, each frame answered before the next step."""
    camera = player.camera
    last = _last_stamps(bag, camera)
    tally = {"frames_sent": 0, "frames_unanswered": 0, "messages_played": 0}
    for kind, topic, msg in playlist(_messages(bag, camera), camera, player.frames, last):
        if kind == "message":
            ns = _stamp(msg)
            if ns is not None:
                player.tick_clock(ns)
            player.publish(topic, msg)
            tally["messages_played"] += 1
            continue
        tally["frames_sent"] += 1
        if not player.send_frame(msg, answer_timeout_s):
            tally["frames_unanswered"] += 1
            if not player.controller_there():
                break  # the controller left: the rest is unanswered too
    return tally


def _serve(args: argparse.Namespace, plan: dict[str, Any]) -> dict[str, Any]:
    import rosbag
    import rospy

    sys.path.insert(0, str(args.types_dir))
    rospy.init_node("dji_sdk", anonymous=False, disable_signals=True)
    # Set after our own init: this process keeps the wall clock, the controller sim time.
    rospy.set_param("/use_sim_time", True)
    player = Player(plan)
    with rosbag.Bag(plan["bag"]) as bag:
        player.advertise(bag)
        print("ready", flush=True)  # hil replay names the master to the user now
        deadline = time.monotonic() + float(plan["join_timeout_s"])
        while not (player.controller_there() and player.links_up()):
            if time.monotonic() > deadline:
                return {"joined": False, "answers": []}
            time.sleep(0.05)
        tally = play(player, bag, float(plan["answer_timeout_s"]))
    rospy.signal_shutdown("hil replay done")
    with player.cond:
        answers = sorted(player.answers.items())
    return {
        "joined": True,
        **tally,
        "setpoints_unmatched": player.unmatched,
        "gimbal_commands": player.gimbal_commands,
        "answers": [[ns, axes] for ns, axes in answers],
        **player.counts,
        "tasks": player.tasks,
    }


def cli(argv: list[str] | None = None, prog: str = "hil replay --ros1 (player)") -> int:
    """Play the plan's bag to the controller; its answers into the report."""
    from hil.signals import exit_with_parent

    parser = NodeParser(prog=prog, description=node_description(sys.modules[__name__]))
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        plan = json.loads(args.plan.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UsageError(f"{prog}: --plan {args.plan}: {exc}") from None
    if args.exit_with is not None:
        exit_with_parent(args.exit_with)
    return on_master(prog, args.start_master, lambda: write_report(args.report, _serve(args, plan)))


if __name__ == "__main__":
    sys.exit(cli())
