"""The lockstep clock: a multi-process run that advances exactly like ``hil land``.

`hil.land.run_landing` runs, for each decision tick ``k`` (``t_k = k * 125 ms``):
the world stops at every camera frame stamp up to the newest frame ``n_k`` at ``t_k``
(a touchdown there ends the run), frame ``n_k`` is rendered from the state at its
stamp, the world advances to ``t_k`` (a touchdown ends the run), the pipeline steps
on frame ``n_k`` with the telemetry of its capture and its flight then gimbal
command are applied at ``t_k``. ``hil up --lockstep`` reproduces that order across
the three node processes with this protocol over Zenoh:

* **Clock.** The launcher (``hil up``, node ``hil_up``) owns stream time. It
  publishes ``rosgraph_msgs/msg/Clock`` on `CLOCK_TOPIC` (``/clock``) with
  ``clock = t_k``, one sample per decision tick, and publishes tick ``k + 1`` only
  after tick ``k`` is acknowledged. No node runs on its own timers. With a
  scenario's ``[pipeline]`` knobs, tick ``k`` is decision ``k`` of the run's
  `hil.sim.pipeline_timing.LoopSchedule` (which every node computes from the
  scenario and seed): ``t_k`` is its decided instant, ``n_k`` its frame (no longer the
  newest at ``t_k``), the camera renders the schedule's frames, and the bridge steps
  the world with `hil.sim.loop_events.LoopEvents`, queues the commands to act at the
  decision's act time and acks ``applied`` with it (``act_ns``); what follows is the
  plain schedule, the rule's special case.
* **Acks.** Every node acknowledges on `ACK_TOPIC` (``/hil/clock_ack``,
  ``std_msgs/msg/String`` holding a JSON `Ack`). Per tick:

  1. ``dji_bridge``: for ``n`` from the last frame + 1 to ``n_k``: ``advance_to``
     frame ``n``'s stamp and publish state ``n`` on ``/uav/state``; then
     ``advance_to(t_k)``; then ack ``advanced`` (tick ``k``, frame ``n_k``). At a
     touchdown (or, after the last tick, the scenario's timeout) it publishes the
     touchdown report on ``/hil/touchdown`` and acks ``end`` with that report instead.
  2. ``virtual_camera``: renders each *decision frame* (`is_decision_frame`: the newest
     frame at some tick; the frames ``hil land`` renders) from the state it receives,
     with ``hil.capture.frame_rng(seed, n)``, encoded as in process, publishes it, acks
     ``frame`` (frame ``n``). Other states are not rendered (they change no output).
  3. ``jetson_runner``: once it holds the bridge's ``advanced`` ack for tick ``k``,
     frame ``n_k`` and state ``n_k``, steps the pipeline on that frame with that
     state's telemetry, publishes its outputs (flight and gimbal commands among
     them) and acks ``step`` (tick ``k``, frame ``n_k``, ``outputs`` = 4).
  4. ``dji_bridge``: once it holds both commands of frame ``n_k`` (matched by
     ``frame_seq``), applies the flight command, then the gimbal command, at
     ``t_k``, and acks ``applied`` — or ``end`` (timed out) when ``t_{k+1}`` is past
     the scenario's timeout.

  The launcher publishes the next tick after the runner's ``step`` and the bridge's
  ``applied`` acks; it stops at ``end``.
* **Readiness.** Zenoh delivers a sample only to subscribers known when it is put,
  so before anything moves every participant checks, over liveliness, that the
  subscriptions its samples must reach are declared (`SUBSCRIBERS`,
  `missing_subscribers`); each node then acks ``ready`` (tick -1) every 0.5 s until
  the first tick arrives; the launcher publishes tick 0 only after all three
  ``ready`` acks. A missing node therefore stops the run before tick 0, and a node
  that stops answering stalls it at the tick it owes: the launcher fails with one
  line naming the node and the ack it is waiting for.
* **Reliability.** `hil.bus.ZenohTransport` publishers are RELIABLE with BLOCK
  congestion control, so no sample is dropped or reordered per publisher; where two
  publishers' samples must be combined (state and frame, flight and gimbal) the
  receiver waits for both and orders them itself.

Wall-clock time is never used for a decision: it is measured (timings, latency
figures) and bounds the waits only.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from hil import topics
from hil.core.schedule import (
    CAMERA_FPS,
    PROCESSED_FPS,
    decision_period_ns,
    frame_stamp_ns,
    newest_frame_index,
)
from hil.derived import derived
from hil.msgs import CLOCK, decode, encode, new, time_msg, time_ns
from hil.node_specs import lockstep_subscribers

__all__ = [
    "ACK_KINDS",
    "ACK_TOPIC",
    "ACK_TYPE",
    "CLOCK_TOPIC",
    "CLOCK_TYPE",
    "LAUNCHER_NODE",
    "SUBSCRIBERS",
    "Ack",
    "AckBoard",
    "clock_message",
    "decision_frame",
    "decode_ack",
    "decode_clock",
    "encode_ack",
    "is_decision_frame",
    "missing_subscribers",
    "tick_of",
    "tick_time_ns",
]

#: The launcher's clock topic and type.
CLOCK_TOPIC = topics.CLOCK
CLOCK_TYPE = CLOCK
#: The acknowledgement topic and type (a JSON `Ack` in ``data``).
ACK_TOPIC = topics.CLOCK_ACK
ACK_TYPE = "std_msgs/msg/String"
#: The launcher's ROS 2 node name.
LAUNCHER_NODE = "hil_up"
#: Camera frame rate and processed frame rate of the lockstep schedule (as ``hil land``).
#: The acknowledgement kinds, in the order they occur within a tick.
ACK_KINDS = ("ready", "advanced", "frame", "step", "applied", "end")

#: Which nodes must subscribe each topic before a lockstep run starts (the catalog's
#: ``lockstep_subscribes``, `hil.node_specs.lockstep_subscribers`).
SUBSCRIBERS: Mapping[str, frozenset[str]] = derived(lockstep_subscribers)


def tick_time_ns(k: int, processed_fps: int = PROCESSED_FPS) -> int:
    """Stream time of decision tick ``k``."""
    return k * decision_period_ns(processed_fps)


def tick_of(t_ns: int, processed_fps: int = PROCESSED_FPS) -> int:
    """The decision tick at stream time ``t_ns`` (which must be one)."""
    period = decision_period_ns(processed_fps)
    if t_ns < 0 or t_ns % period:
        raise ValueError(f"t_ns={t_ns} is not a decision tick of {processed_fps} FPS")
    return t_ns // period


def decision_frame(k: int, camera_fps: int = CAMERA_FPS, processed_fps: int = PROCESSED_FPS) -> int:
    """The frame the runner processes at tick ``k``: the newest at ``t_k``."""
    return newest_frame_index(tick_time_ns(k, processed_fps), camera_fps)


def is_decision_frame(
    n: int, camera_fps: int = CAMERA_FPS, processed_fps: int = PROCESSED_FPS
) -> bool:
    """Whether frame ``n`` is the newest frame at some decision tick.

    The first tick at or after frame ``n``'s stamp is the only one where it can be
    the newest; it is, when frame ``n + 1`` comes later than that tick.
    """
    period = decision_period_ns(processed_fps)
    k = -(-frame_stamp_ns(n, camera_fps) // period)
    return decision_frame(k, camera_fps, processed_fps) == n


def clock_message(t_ns: int) -> bytes:
    """The CDR bytes of a ``rosgraph_msgs/msg/Clock`` at stream time ``t_ns``."""
    return encode(new(CLOCK_TYPE, clock=time_msg(t_ns)), CLOCK_TYPE)


def decode_clock(data: bytes) -> int:
    """The stream time of a ``Clock`` sample."""
    return time_ns(decode(data, CLOCK_TYPE).clock)


@dataclass(frozen=True)
class Ack:
    """One acknowledgement.

    Attributes:
        node: The node acknowledging.
        kind: One of `ACK_KINDS`.
        tick: The decision tick (-1 for ``ready``).
        frame: The camera frame concerned (-1: none).
        outputs: Messages published for this tick (the runner's ``step``).
        report: The touchdown report (``end`` only).
        act_ns: The bridge's ``applied`` (or last ``end``): the stream time the
            frame's commands act on the aircraft, ``[pipeline]`` latencies
            included (-1: none).
    """

    node: str
    kind: str
    tick: int = -1
    frame: int = -1
    outputs: int = 0
    report: dict[str, Any] = field(default_factory=dict)
    act_ns: int = -1


def encode_ack(ack: Ack) -> bytes:
    """The CDR bytes of an ack (``std_msgs/String`` with the JSON object)."""
    return encode(new(ACK_TYPE, data=json.dumps(asdict(ack), sort_keys=True)), ACK_TYPE)


def decode_ack(data: bytes) -> Ack:
    """Decode an ack.

    Raises:
        ValueError: Not a JSON ack.
    """
    obj = json.loads(decode(data, ACK_TYPE).data)
    if not isinstance(obj, dict) or obj.get("kind") not in ACK_KINDS:
        raise ValueError(f"not a clock ack: {obj!r}")
    return Ack(
        node=str(obj["node"]),
        kind=str(obj["kind"]),
        tick=int(obj.get("tick", -1)),
        frame=int(obj.get("frame", -1)),
        outputs=int(obj.get("outputs", 0)),
        report=dict(obj.get("report") or {}),
        act_ns=int(obj.get("act_ns", -1)),
    )


class AckBoard:
    """The acks received so far, and waits on them (thread-safe).

    An ack names its node in its payload, which any peer can write; so for each node
    whose publisher GID is known (`hil.bus.transport.derived_gid` of the node's key and
    `ACK_TOPIC`) an ack naming that node from any other publisher is ignored and
    counted in ``forged``.

    Args:
        trusted: Node name -> the GID of its ack publisher.

    Attributes:
        bad: Malformed acks.
        forged: Acks naming a trusted node from another publisher (or none).
    """

    def __init__(self, trusted: Mapping[str, bytes] | None = None) -> None:
        self._cond = threading.Condition()
        self._acks: list[Ack] = []
        self._trusted = dict(trusted or {})
        self.bad = 0
        self.forged = 0

    def put(self, ack: Ack) -> None:
        """Record an ack (on a Zenoh thread)."""
        with self._cond:
            self._acks.append(ack)
            self._cond.notify_all()

    def on_sample(self, data: bytes, gid: bytes | None) -> None:
        """Decode and record an ack; a malformed or forged one is counted.

        Args:
            data: The sample's CDR bytes.
            gid: Its publisher's GID (from the attachment; None: no attachment).
        """
        try:
            ack = decode_ack(data)
        except (ValueError, KeyError, TypeError):
            with self._cond:
                self.bad += 1
            return
        expected = self._trusted.get(ack.node)
        if expected is not None and gid != expected:
            with self._cond:
                self.forged += 1
            return
        self.put(ack)

    def find(self, node: str, kinds: Iterable[str], tick: int) -> Ack | None:
        """The first ack of ``node`` of one of ``kinds`` for ``tick``, if any."""
        wanted = set(kinds)
        with self._cond:
            for ack in self._acks:
                if ack.node == node and ack.kind in wanted and ack.tick == tick:
                    return ack
        return None

    def find_frame(self, node: str, kind: str, frame: int) -> Ack | None:
        """The first ack of ``node`` of ``kind`` for camera frame ``frame``, if any."""
        with self._cond:
            for ack in self._acks:
                if ack.node == node and ack.kind == kind and ack.frame == frame:
                    return ack
        return None

    def nodes(self, kind: str) -> set[str]:
        """The nodes that sent an ack of ``kind``."""
        with self._cond:
            return {ack.node for ack in self._acks if ack.kind == kind}

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until ``predicate()`` holds (re-checked on every ack), or time out."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate():
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return False
                self._cond.wait(min(remaining, 0.2))
        return True

    def forget_before(self, tick: int) -> None:
        """Drop acks of ticks before ``tick`` (keeps memory bounded)."""
        with self._cond:
            self._acks = [a for a in self._acks if a.tick >= tick or a.kind == "ready"]


def _subscriptions(bus: Any, timeout_s: float) -> set[tuple[str, str]]:
    """(node, topic) of every subscription token visible to ``bus``."""
    from hil.bus.keys import demangle, liveliness_pattern

    found: set[tuple[str, str]] = set()
    pattern = liveliness_pattern(bus.domain_id, "MS")
    for reply in bus.session.liveliness().get(pattern, timeout=timeout_s):
        sample = reply.ok
        if sample is None:
            continue
        parts = str(sample.key_expr).split("/")
        if len(parts) > 9:
            found.add((parts[8], demangle(parts[9])))
    return found


def missing_subscribers(
    bus: Any, published: Iterable[str], timeout_s: float = 0.5
) -> dict[str, set[str]]:
    """The subscriptions (`SUBSCRIBERS`) not yet visible for the topics one publishes.

    Args:
        bus: A `hil.bus.ZenohTransport`.
        published: The topics whose samples must reach their subscribers.
        timeout_s: How long the liveliness query waits for replies.

    Returns:
        Topic -> the nodes whose subscription is not visible yet (empty when ready).
    """
    seen = _subscriptions(bus, timeout_s)
    missing: dict[str, set[str]] = {}
    for topic in published:
        lacking = {node for node in SUBSCRIBERS.get(topic, ()) if (node, topic) not in seen}
        if lacking:
            missing[topic] = lacking
    return missing
