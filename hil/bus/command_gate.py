"""The bridge's gate on incoming commands: one publisher, one voice, sane values.

The DJI bridge applies a flight or gimbal command only when the gate lets it pass
(docs/nodes.md, "DJI bridge stub"; docs/wire.md). A command is refused, and counted by
reason and by publisher (``commands_by_publisher``), when:

``type_hash``
    Its key's type hash is neither the RIHS01 hash of hil's definition of the type
    nor ``TypeHashNotSupported`` (what rmw_zenoh ports without type hashes send,
    accepted: the bytes are then read as hil's definition): its bytes follow another
    definition of the message, so they are not decoded (`type_hash_problem`; the
    bridge subscribes on any hash, so such a command is counted, never lost unseen).
``intrusion``
    An intrusion was declared earlier (below): nothing more is taken from the
    runner on any topic. Only commands under the runner's GID count here; another
    publisher's are still ``publisher``.
``no_attachment``
    It carries no rmw_zenoh attachment, so neither its publisher nor its sequence
    number is known.
``publisher``
    Its publisher GID is not the runner's for that topic. The runner's GIDs are
    given (``hil up`` gives the runner a GID key and the bridge the GIDs it derives,
    `hil.bus.transport.derived_gid`), or else the gate locks, per topic, onto the
    publisher of the first command that passes every other check (trust on first
    use, for nodes started by hand; `PublisherLock`). A learned lock is learned
    again once its publisher has been silent for ``relearn_after_ns`` (1 s: twice
    the hover timeout), so a runner restarted by hand, with a new GID, is obeyed.
``sequence``
    Its sequence number, under the runner's GID, is not the next one: equal to the
    last seen (``duplicate``), below it (``out_of_order``: interleaved or replayed),
    or more than `SEQUENCE_WINDOW` above it (``jump``). rmw_zenoh numbers each publisher's samples
    1, 2, 3, ...; the runner sends one command per decision, so on a sound link each
    number is the last + 1, and a gap up to the window is commands lost on the way.
    Anything else means a second source is sending under the runner's GID: the
    first such conflict is an **intrusion** (`Intrusion`, `CommandGate.intrusion`).
    The conflicting command is refused, and so is every later command from the
    runner, on every topic (``intrusion``); the bridge hovers the aircraft and the
    run fails. A jump is refused, never adopted: a forged far-future number does not
    move the window, so the runner's own next numbers still fit it
    (`CommandGate.after_intrusion` counts them). One exception: after the runner's
    GID was silent for ``relearn_after_ns``, a number from 1 to the window is a
    restarted runner numbering afresh, not a conflict (the aircraft has hovered
    since its last command anyway). The first number heard from a GID is taken as
    it is (a bridge started after the runner hears it mid-count).
``non_finite``
    A value is NaN or infinite.
``limits``
    A value is outside what DJI's virtual stick accepts in the command's mode
    (docs/architecture.md §6): 15 m/s of horizontal speed, the roll/pitch vector's
    length ``sqrt(roll² + pitch²)`` (not each axis on its own: 15 m/s on both would
    be 21 m/s over the ground), ±4 m/s vertical velocity, ±100 °/s yaw rate, 30° of
    tilt in ANGLE mode (the total tilt of roll and pitch together, ``cos t = cos roll
    · cos pitch``), a heading in [-180, 180], an altitude in [0, 500] m in POSITION
    mode; the gimbal's pitch in [-90, 0] absolute, [-90, 90] relative, ±120 °/s in
    SPEED mode (the speed to a rounding of 1e-9 of it). A command refused for its
    values still counts in the sequence.

The gate refuses, it never clamps: clamping is the simulated aircraft's job. It only
filters what reaches the world, so the bridge's hover timeout still comes when the
runner goes quiet. Without secure mode any peer can copy the runner's GID: the gate
then catches the second voice (a copy must number its commands, and the runner goes
on numbering its own), but not a peer that silences the runner first and speaks
alone, and it cannot tell which voice was the runner's. Mutual TLS with access
control is what authenticates (docs/nodes.md, "Who can command the aircraft").
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from hil.bus.attachment import GID_SIZE, Attachment
from hil.core.command import (
    ALTITUDE_LIMIT_M,
    HORIZONTAL_LIMIT_MPS,
    VERTICAL_LIMIT_MPS,
    YAW_RATE_LIMIT_DPS,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    RollPitchMode,
    VerticalMode,
    YawMode,
    horizontal_within,
)

__all__ = [
    "CONFLICTS",
    "GIMBAL_RATE_LIMIT_DPS",
    "REASONS",
    "RELEARN_AFTER_NS",
    "SEQUENCE_WINDOW",
    "TILT_LIMIT_DEG",
    "CommandGate",
    "Intrusion",
    "PublisherLock",
    "command_problem",
    "publisher_name",
    "sequence_conflict",
    "type_hash_problem",
]

#: Why a command can be refused, in the order they are checked.
REASONS: tuple[str, ...] = (
    "type_hash",
    "intrusion",
    "no_attachment",
    "publisher",
    "sequence",
    "non_finite",
    "limits",
)
#: The kinds of sequence conflict, each an intrusion: a second source under one GID.
CONFLICTS: tuple[str, ...] = ("duplicate", "out_of_order", "jump")
#: How far above the last number a command may be: up to ``SEQUENCE_WINDOW - 1``
#: commands lost in a row (at the runner's 8 Hz, 0.875 s: past the 0.5 s hover timeout).
SEQUENCE_WINDOW = 8
#: DJI's tilt limit in roll/pitch ANGLE mode.
TILT_LIMIT_DEG = 30.0
#: The Mavic Air gimbal's pitch rate limit (SPEED mode).
GIMBAL_RATE_LIMIT_DPS = 120.0
#: A learned publisher lock is learned again after this long without its publisher.
RELEARN_AFTER_NS = 1_000_000_000
_COS_TILT = math.cos(math.radians(TILT_LIMIT_DEG))


def type_hash_problem(type_hash: str, typename: str) -> str | None:
    """``type_hash`` when a key's type hash is not hil's for ``typename`` (nor unsupported).

    Args:
        type_hash: The hash part of the command's key (``RIHS01_<hex>`` or
            ``TypeHashNotSupported``).
        typename: The command's type, e.g. ``hil_msgs/msg/FlightControl``.
    """
    from hil.bus.keys import TYPE_HASH_NOT_SUPPORTED
    from hil.msgs import rihs01

    return None if type_hash in (rihs01(typename), TYPE_HASH_NOT_SUPPORTED) else "type_hash"


#: The publisher name of a command that had no attachment (so no GID).
NO_GID = "none"


def publisher_name(attachment: Attachment | None) -> str:
    """The key of a command's publisher in ``commands_by_publisher``: its GID in hex."""
    return NO_GID if attachment is None else attachment.gid.hex()


def sequence_conflict(last: int, seq: int, window: int = SEQUENCE_WINDOW) -> str | None:
    """The conflict between the last sequence number of a publisher and the next one.

    Args:
        last: The last number seen from it.
        seq: The new number.
        window: How far above ``last`` a number may be (`SEQUENCE_WINDOW`).

    Returns:
        None when ``last < seq <= last + window``, else ``duplicate`` (equal),
        ``out_of_order`` (below) or ``jump`` (beyond the window).
    """
    if last < seq <= last + window:
        return None
    if seq == last:
        return "duplicate"
    return "out_of_order" if seq < last else "jump"


@dataclass(frozen=True)
class Intrusion:
    """The first sequence conflict under the runner's GID: a second voice.

    Attributes:
        topic: Where it showed.
        kind: ``duplicate``, ``out_of_order`` or ``jump`` (`CONFLICTS`).
        gid: The runner's GID that two sources used.
        seq: The conflicting sequence number.
        last_seq: The last number seen from that GID before it.
        at_ns: When the conflicting command arrived (the gate's clock: monotonic).
    """

    topic: str
    kind: str
    gid: bytes
    seq: int
    last_seq: int
    at_ns: int

    def describe(self) -> str:
        """In words: ``a second source under the runner's GID on T: KIND sequence N after M``."""
        return (
            f"a second source under the runner's GID on {self.topic}: "
            f"{self.kind.replace('_', '-')} sequence {self.seq} after {self.last_seq}"
        )

    def to_json(self) -> dict[str, object]:
        """The intrusion for a report (the GID in hex, no arrival clock)."""
        return {
            "topic": self.topic,
            "kind": self.kind,
            "gid": self.gid.hex(),
            "seq": self.seq,
            "last_seq": self.last_seq,
            "description": self.describe(),
        }


@dataclass
class PublisherLock:
    """Which publisher of a topic to believe: a given GID, or the first one heard.

    Attributes:
        gid: The publisher believed (None: none yet).
        given: Whether ``gid`` was given (never learned again) or learned.
        relearn_after_ns: A learned GID silent this long gives way to the next one.
        last_ns: When the believed publisher was last admitted.
    """

    gid: bytes | None = None
    given: bool = False
    relearn_after_ns: int = RELEARN_AFTER_NS
    last_ns: int | None = None

    def __post_init__(self) -> None:
        if self.gid is not None and len(self.gid) != GID_SIZE:
            raise ValueError(f"the GID is {len(self.gid)} bytes, expected {GID_SIZE}")
        self.given = self.given or self.gid is not None

    def believes(self, gid: bytes, now_ns: int) -> bool:
        """Whether ``gid`` is the publisher to believe now (no state change)."""
        if self.gid is None or gid == self.gid:
            return True
        stale = self.last_ns is not None and now_ns - self.last_ns > self.relearn_after_ns
        return not self.given and stale

    def admit(self, gid: bytes, now_ns: int) -> None:
        """Record that ``gid``'s message was taken at ``now_ns`` (learn it if new)."""
        self.gid = gid
        self.last_ns = now_ns


def _within(value: float, lo: float, hi: float) -> bool:
    return lo <= value <= hi


def _horizontal_ok(command: FlightControl) -> bool:
    """The roll/pitch pair together: its speed vector, or in ANGLE mode its total tilt."""
    roll, pitch = command.roll, command.pitch
    if command.roll_pitch_mode != RollPitchMode.ANGLE:
        return horizontal_within(roll, pitch, HORIZONTAL_LIMIT_MPS)
    if abs(roll) > TILT_LIMIT_DEG or abs(pitch) > TILT_LIMIT_DEG:
        return False
    # The thrust axis leans by t from the vertical where cos t = cos roll · cos pitch.
    return math.cos(math.radians(roll)) * math.cos(math.radians(pitch)) >= _COS_TILT


def command_problem(command: FlightControl | GimbalCommand) -> str | None:
    """``non_finite``, ``limits`` or None for a command's values (no publisher check)."""
    if isinstance(command, GimbalCommand):
        if not math.isfinite(command.pitch):
            return "non_finite"
        bounds = {
            GimbalMode.ABSOLUTE_ANGLE: (-90.0, 0.0),
            GimbalMode.RELATIVE_ANGLE: (-90.0, 90.0),
            GimbalMode.SPEED: (-GIMBAL_RATE_LIMIT_DPS, GIMBAL_RATE_LIMIT_DPS),
        }[command.mode]
        return None if _within(command.pitch, *bounds) else "limits"
    values = (command.pitch, command.roll, command.yaw, command.vertical_throttle)
    if not all(math.isfinite(v) for v in values):
        return "non_finite"
    if not _horizontal_ok(command):
        return "limits"
    if command.yaw_mode == YawMode.ANGLE:
        yaw_ok = _within(command.yaw, -180.0, 180.0)
    else:
        yaw_ok = abs(command.yaw) <= YAW_RATE_LIMIT_DPS
    if command.vertical_mode == VerticalMode.POSITION:
        vertical_ok = _within(command.vertical_throttle, 0.0, ALTITUDE_LIMIT_M)
    else:
        vertical_ok = abs(command.vertical_throttle) <= VERTICAL_LIMIT_MPS
    return None if (yaw_ok and vertical_ok) else "limits"


@dataclass
class CommandGate:
    """Decides which commands the bridge applies, and counts the rest.

    Not thread-safe: the bridge calls `check` under a lock of its own.

    Args:
        runner_gids: Per topic, the runner's publisher GID; a topic without one
            learns it from its first command that passes the other checks.
        window: `SEQUENCE_WINDOW`.

    Attributes:
        rejected: Refusals by reason (`REASONS`).
        accepted: Commands let through.
        intrusion: The first sequence conflict (None: none so far).
        after_intrusion: The runner's GID's commands after the intrusion, by whether
            their number still followed that GID's own count (``in_sequence``) or not
            (``out_of_sequence``): a forged jump leaves the runner's count in sequence.
        by_publisher: Per publisher (`publisher_name`: the GID in hex, ``none``
            without an attachment), its commands accepted (``accepted``) and refused
            (by reason); the topics it sent on are kept beside them.
            Its ``publisher`` refusals say who else commanded (``hil up`` names
            them, `hil.up.external.refused_by_publisher`).
    """

    runner_gids: dict[str, bytes] = field(default_factory=dict)
    window: int = SEQUENCE_WINDOW
    rejected: Counter[str] = field(default_factory=Counter)
    accepted: int = 0
    intrusion: Intrusion | None = None
    after_intrusion: Counter[str] = field(default_factory=Counter)
    by_publisher: dict[str, Counter[str]] = field(default_factory=dict)
    _locks: dict[str, PublisherLock] = field(default_factory=dict)
    _topics: dict[str, set[str]] = field(default_factory=dict)  # per publisher
    _last: dict[str, int] = field(default_factory=dict)  # per topic, the lock's last number

    def __post_init__(self) -> None:
        if self.window < 1:
            raise ValueError(f"window={self.window!r}, expected >= 1")
        self._locks = {t: PublisherLock(gid) for t, gid in self.runner_gids.items()}

    def check(
        self,
        topic: str,
        attachment: Attachment | None,
        command: FlightControl | GimbalCommand,
        now_ns: int = 0,
    ) -> str | None:
        """Let a command through (None) or refuse it (the reason, counted).

        Args:
            topic: The topic it came on (sequence numbers count per topic).
            attachment: Its rmw_zenoh attachment, None when it had none.
            command: The decoded command.
            now_ns: When it arrived (monotonic), for re-learning a silent publisher
                and for the intrusion's time.
        """
        reason = self._reason(topic, attachment, command, now_ns)
        self._count(topic, attachment, reason)
        if reason is None:
            assert attachment is not None  # no reason means it had one
            lock = self._locks[topic]
            if attachment.gid != lock.gid:
                self._last.pop(topic, None)  # a new publisher numbers afresh
            lock.admit(attachment.gid, now_ns)
            self.runner_gids[topic] = attachment.gid
            self._last[topic] = attachment.seq
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def refuse(self, topic: str, attachment: Attachment | None, reason: str) -> str:
        """Count a command refused before it could be decoded (``type_hash``); return it."""
        self._count(topic, attachment, reason)
        self.rejected[reason] += 1
        return reason

    def _count(self, topic: str, attachment: Attachment | None, reason: str | None) -> None:
        name = publisher_name(attachment)
        self.by_publisher.setdefault(name, Counter())["accepted" if reason is None else reason] += 1
        self._topics.setdefault(name, set()).add(topic)

    def _reason(
        self,
        topic: str,
        attachment: Attachment | None,
        command: FlightControl | GimbalCommand,
        now_ns: int,
    ) -> str | None:
        lock = self._locks.setdefault(topic, PublisherLock())
        if attachment is None:
            return "no_attachment"
        if not lock.believes(attachment.gid, now_ns):
            return "publisher"
        if attachment.gid == lock.gid:
            last = self._last.get(topic)
            conflict = None if last is None else self._conflict(lock, last, attachment, now_ns)
            if self.intrusion is not None:
                if last is not None:  # keep the runner's own count, to show it in report
                    self.after_intrusion["out_of_sequence" if conflict else "in_sequence"] += 1
                    if conflict is None:
                        self._last[topic] = attachment.seq
                return "intrusion"
            if conflict is not None:
                assert last is not None
                assert lock.gid is not None
                self.intrusion = Intrusion(topic, conflict, lock.gid, attachment.seq, last, now_ns)
                return "sequence"
            # In sequence: the number is the GID's whatever its values hold.
            self._last[topic] = attachment.seq
            lock.last_ns = now_ns if lock.last_ns is None else max(lock.last_ns, now_ns)
        elif self.intrusion is not None and not lock.given:
            return "intrusion"  # no learning a new runner after an intrusion
        return command_problem(command)

    def _conflict(
        self, lock: PublisherLock, last: int, attachment: Attachment, now_ns: int
    ) -> str | None:
        conflict = sequence_conflict(last, attachment.seq, self.window)
        silent = lock.last_ns is not None and now_ns - lock.last_ns > lock.relearn_after_ns
        if conflict is not None and silent and 1 <= attachment.seq <= self.window:
            return None  # the runner restarted after a silence: it numbers from 1
        return conflict

    def report(self) -> dict[str, object]:
        """The gate's part of the bridge's report: counts by reason, the runner's GIDs.

        ``commands_accepted``, ``commands_rejected`` (every reason of `REASONS`),
        ``commands_by_publisher`` (per publisher: ``accepted``, ``rejected`` by reason,
        ``runner``: whether it is the GID the gate obeys on some topic, and ``topics``),
        ``intrusion`` (`Intrusion.to_json`, or None), ``commands_after_intrusion``
        (``in_sequence``, ``out_of_sequence``) and ``runner_gids``.
        """
        return {
            "commands_accepted": self.accepted,
            "commands_rejected": {reason: self.rejected[reason] for reason in REASONS},
            "intrusion": None if self.intrusion is None else self.intrusion.to_json(),
            "commands_after_intrusion": {
                key: self.after_intrusion[key] for key in ("in_sequence", "out_of_sequence")
            },
            "runner_gids": {topic: gid.hex() for topic, gid in sorted(self.runner_gids.items())},
            "commands_by_publisher": self._by_publisher(),
        }

    def _by_publisher(self) -> dict[str, dict[str, object]]:
        runners = {gid.hex() for gid in self.runner_gids.values()}
        out: dict[str, dict[str, object]] = {}
        for name, counts in sorted(self.by_publisher.items()):
            rejected = {r: counts[r] for r in REASONS if counts[r]}
            out[name] = {
                "accepted": counts["accepted"],
                "rejected": rejected,
                "runner": name in runners,
                "topics": sorted(self._topics.get(name, ())),
            }
        return out
