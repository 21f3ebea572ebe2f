"""The bridge's gate on incoming commands: one publisher, rising sequence, sane values.

The DJI bridge applies a flight or gimbal command only when the gate lets it pass
(docs/nodes.md, "DJI bridge stub"). A command is rejected, and counted by reason, when:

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
    Neither its sequence number nor its source timestamp is above the last
    accepted on that topic: a duplicate or a replay. A restarted runner numbers
    from 1 again, but its timestamps go on rising, so it passes.
``non_finite``
    A value is NaN or infinite.
``limits``
    A value is outside what DJI's virtual stick accepts in the command's mode
    (docs/architecture.md §6): ±15 m/s horizontal and ±4 m/s vertical velocity,
    ±100 °/s yaw rate, ±30° tilt in ANGLE mode, a heading in [-180, 180], an
    altitude in [0, 500] m in POSITION mode; the gimbal's pitch in [-90, 0] absolute,
    [-90, 90] relative, ±120 °/s in SPEED mode.

The gate refuses, it never clamps: clamping is the simulated aircraft's job. It only
filters what reaches the world, so the bridge's hover timeout still comes when the
runner goes quiet. Without secure mode any peer can copy the runner's GID, so the
gate stops a stray or careless peer, not a determined one; mutual TLS with access
control is what stops that.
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
)

__all__ = [
    "GIMBAL_RATE_LIMIT_DPS",
    "REASONS",
    "RELEARN_AFTER_NS",
    "TILT_LIMIT_DEG",
    "CommandGate",
    "PublisherLock",
    "command_problem",
]

#: Why a command can be rejected, in the order they are checked.
REASONS: tuple[str, ...] = ("no_attachment", "publisher", "sequence", "non_finite", "limits")
#: DJI's tilt limit in roll/pitch ANGLE mode.
TILT_LIMIT_DEG = 30.0
#: The Mavic Air gimbal's pitch rate limit (SPEED mode).
GIMBAL_RATE_LIMIT_DPS = 120.0
#: A learned publisher lock is learned again after this long without its publisher.
RELEARN_AFTER_NS = 1_000_000_000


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
    tilt = command.roll_pitch_mode == RollPitchMode.ANGLE
    horizontal = TILT_LIMIT_DEG if tilt else HORIZONTAL_LIMIT_MPS
    if abs(command.pitch) > horizontal or abs(command.roll) > horizontal:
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

    Args:
        runner_gids: Per topic, the runner's publisher GID; a topic without one
            learns it from its first command that passes the other checks.

    Attributes:
        rejected: Rejections by reason (`REASONS`).
        accepted: Commands let through.
    """

    runner_gids: dict[str, bytes] = field(default_factory=dict)
    rejected: Counter[str] = field(default_factory=Counter)
    accepted: int = 0
    _locks: dict[str, PublisherLock] = field(default_factory=dict)
    _last: dict[str, tuple[int, int]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._locks = {t: PublisherLock(gid) for t, gid in self.runner_gids.items()}

    def check(
        self,
        topic: str,
        attachment: Attachment | None,
        command: FlightControl | GimbalCommand,
        now_ns: int = 0,
    ) -> str | None:
        """Let a command through (None) or reject it (the reason, counted).

        Args:
            topic: The topic it came on (sequence numbers count per topic).
            attachment: Its rmw_zenoh attachment, None when it had none.
            command: The decoded command.
            now_ns: When it arrived (monotonic), for re-learning a silent publisher.
        """
        lock = self._locks.setdefault(topic, PublisherLock())
        reason = self._reason(topic, lock, attachment, command, now_ns)
        if reason is None:
            assert attachment is not None  # no reason means it had one
            if attachment.gid != lock.gid:
                self._last.pop(topic, None)  # a new publisher numbers afresh
            lock.admit(attachment.gid, now_ns)
            self.runner_gids[topic] = attachment.gid
            self._last[topic] = (attachment.seq, attachment.timestamp_ns)
            self.accepted += 1
        else:
            self.rejected[reason] += 1
        return reason

    def _reason(
        self,
        topic: str,
        lock: PublisherLock,
        attachment: Attachment | None,
        command: FlightControl | GimbalCommand,
        now_ns: int,
    ) -> str | None:
        if attachment is None:
            return "no_attachment"
        if not lock.believes(attachment.gid, now_ns):
            return "publisher"
        last = self._last.get(topic) if attachment.gid == lock.gid else None
        if last is not None and attachment.seq <= last[0] and attachment.timestamp_ns <= last[1]:
            return "sequence"
        return command_problem(command)

    def report(self) -> dict[str, object]:
        """The gate's part of the bridge's report: counts by reason, the runner's GIDs."""
        return {
            "commands_accepted": self.accepted,
            "commands_rejected": {reason: self.rejected[reason] for reason in REASONS},
            "runner_gids": {topic: gid.hex() for topic, gid in sorted(self.runner_gids.items())},
        }
