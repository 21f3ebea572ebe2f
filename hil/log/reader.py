"""The public reader API: `open_log`, `LogReader`, and the `LogMessage` s it yields.

`open_log` looks at what the path holds (not at its name: `hil.log.sniff`) and
returns a `LogReader` that yields `LogMessage` objects in log-time order, with
``data`` as ROS 2 CDR (encapsulation header included) whatever the format. The
backends: MCAP files are read by `hil.log.mcap_reader` over hil's own scanner
(`hil.log.mcap_scan`), which reads a truncated or damaged file up to and around
the damage; ROS 1 and ROS 2 bags by `hil.log.bag_reader` through `rosbags`. Types
a log carries that hil lacks are learnt from its own definitions
(`hil.log.type_learning`).

Nothing is dropped silently: every message that is skipped is counted in
`LogReader.problems`; with ``strict=True`` the first problem raises
`LogProblemError` instead.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Self

from hil.log.errors import LogProblemError
from hil.log.sniff import detect_format
from hil.msgs.cdr import decode
from hil.msgs.errors import MessageDecodeError, UnknownTypeError

__all__ = [
    "FORMATS",
    "PROBLEM_KINDS",
    "LogMessage",
    "LogProblem",
    "LogReader",
    "open_log",
]


#: The values of `LogReader.format`.
FORMATS: tuple[str, ...] = ("mcap", "rosbag1", "rosbag2-sqlite3", "rosbag2-mcap")

#: The kinds of `LogProblem`.
PROBLEM_KINDS: tuple[str, ...] = (
    "truncated",  # the file ends inside a record, or without its footer
    "bad-crc",  # a chunk whose uncompressed CRC does not match
    "bad-chunk",  # a chunk that does not decompress or whose records do not parse
    "bad-record",  # a top-level record that does not parse
    "unknown-schema",  # a channel whose type hil cannot learn
    "schema-mismatch",  # a log's definition of a type that differs from hil's
    "undecodable",  # a message whose bytes do not decode as its type
    "bad-payload",  # a message that decodes but whose content is unusable (image bytes)
    "unreadable",  # a bag reader failed part way
    "missing",  # fewer messages of a topic came back than its index or metadata counts
)


@dataclass(frozen=True, slots=True)
class LogMessage:
    """One message of a log.

    Attributes:
        topic: Its topic.
        typename: Its ROS 2 type, e.g. ``sensor_msgs/msg/CompressedImage``.
        log_time_ns: When it was recorded (received), ns.
        publish_time_ns: When it was sent, ns (the log time where the format has
            no publish time: ROS 1 and ROS 2 bags).
        data: ROS 2 CDR with the encapsulation header.
        sequence: The MCAP sequence number (0 where unknown).
        msg: The decoded message when the reader validated it, else None; use
            `decode`.
    """

    topic: str
    typename: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    sequence: int = 0
    msg: Any = field(default=None, compare=False, repr=False)

    def decode(self) -> Any:
        """Return the message (decoded once by a validating reader, else now).

        Raises:
            MessageDecodeError: The bytes do not decode as ``typename``.
        """
        return self.msg if self.msg is not None else decode(self.data, self.typename)


@dataclass(frozen=True)
class LogProblem:
    """Something wrong in a log, with how many messages it cost.

    Attributes:
        kind: One of `PROBLEM_KINDS`.
        detail: What was wrong, one line.
        topic: The topic concerned, if one is.
        offset: Byte offset of the damaged record in the file, if known.
        log_time_ns: Log time of the message concerned, if one is.
        messages: Messages lost to it; None when unknown (a damaged chunk whose
            message index did not survive).
    """

    kind: str
    detail: str
    topic: str | None = None
    offset: int | None = None
    log_time_ns: int | None = None
    messages: int | None = 1

    def describe(self) -> str:
        """Return the problem as one line: kind, where, what, and the cost."""
        where = []
        if self.topic is not None:
            where.append(f"topic {self.topic}")
        if self.offset is not None:
            where.append(f"byte {self.offset}")
        if self.log_time_ns is not None:
            where.append(f"log time {self.log_time_ns}")
        at = f" at {', '.join(where)}" if where else ""
        lost = "an unknown number of" if self.messages is None else str(self.messages)
        return f"{self.kind}{at}: {self.detail} ({lost} messages skipped)"

    def to_json(self) -> dict[str, Any]:
        """Return the problem as a JSON-ready dict."""
        return {
            "kind": self.kind,
            "detail": self.detail,
            "topic": self.topic,
            "offset": self.offset,
            "log_time_ns": self.log_time_ns,
            "messages": self.messages,
        }


class LogReader:
    """A log opened for reading; use `open_log` to make one.

    Attributes:
        path: The log.
        format: One of `FORMATS`.
        topics: Topic → ROS 2 type name (``""`` for an MCAP channel without schema).
        start_ns: Log time of the first message (0 for an empty log).
        end_ns: One past the log time of the last message: ``[start_ns, end_ns)``
            holds every message (0 for an empty log).
        message_counts: Topic → readable messages, as counted when the log opened.
        metadata: Metadata records by name (MCAP metadata; a ROS 2 bag's
            ``custom_data``, split on the first ``/`` of its keys).
        qos: Topic → the ``offered_qos_profiles`` text the log recorded for it
            (`hil.log.qos`; a latched ROS 1 topic's is transient-local); topics
            without one are left out.
        truncated: The file ends before its end (an MCAP without its footer).
        problems: What is wrong in the log so far: the container's problems are
            found when it opens, undecodable messages as they are read.
        strict: The first problem raises `LogProblemError`.
        validate: Messages are decoded as they are read, and those that do not
            decode are counted and skipped.
    """

    format: str = ""

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        self.path = path
        self.strict = strict
        self.validate = validate
        self.topics: dict[str, str] = {}
        self.message_counts: dict[str, int] = {}
        self.start_ns = 0
        self.end_ns = 0
        self.metadata: dict[str, dict[str, str]] = {}
        self.qos: dict[str, str] = {}
        self.truncated = False
        self.problems: list[LogProblem] = []
        self._seen: set[tuple[object, ...]] = set()

    @property
    def message_count(self) -> int:
        """Readable messages in the log, as counted when it opened."""
        return sum(self.message_counts.values())

    @property
    def problem_count(self) -> int:
        """Problems found so far."""
        return len(self.problems)

    def report_problem(self, problem: LogProblem) -> None:
        """Record a problem a consumer found in a message (fatal under ``strict``)."""
        self._problem(problem)

    def _problem(self, problem: LogProblem, key: tuple[object, ...] | None = None) -> None:
        """Record a problem once (reading twice does not count it twice)."""
        if key is not None:
            if key in self._seen:
                return
            self._seen.add(key)
        if self.strict:
            raise LogProblemError(str(self.path), problem.describe())
        self.problems.append(problem)

    def _validated(self, message: LogMessage, key: tuple[object, ...]) -> LogMessage | None:
        """Decode ``message`` when validating; count and drop it if it does not decode."""
        if not self.validate:
            return message
        try:
            msg = decode(message.data, message.typename)
        except (MessageDecodeError, UnknownTypeError) as exc:
            self._problem(
                LogProblem(
                    "undecodable",
                    str(exc),
                    topic=message.topic,
                    log_time_ns=message.log_time_ns,
                ),
                key,
            )
            return None
        return LogMessage(
            message.topic,
            message.typename,
            message.log_time_ns,
            message.publish_time_ns,
            message.data,
            message.sequence,
            msg,
        )

    def _select(self, topics: Collection[str] | None) -> set[str]:
        if topics is None:
            return set(self.topics)
        return {t for t in topics if t in self.topics}

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Yield messages in log-time order (ties in the order they were stored).

        Args:
            topics: Only these topics (unknown names yield nothing); None for all.
            start_ns: Only messages logged at or after this time.
            end_ns: Only messages logged before this time (the window is
                half-open, ``[start_ns, end_ns)``).

        Yields:
            The messages; skipped ones are counted in `problems`.

        Raises:
            LogProblemError: Under ``strict``, at the first problem.
        """
        raise NotImplementedError

    def close(self) -> None:
        """Close the log's files."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def open_log(path: str | Path, *, strict: bool = False, validate: bool = True) -> LogReader:
    """Open a log for reading, whatever its format.

    Args:
        path: An MCAP file, a ROS 1 ``.bag`` file, or a ROS 2 bag folder
            (sqlite3 or mcap storage).
        strict: Raise `LogProblemError` at the first problem instead of counting it.
        validate: Decode every message as it is read, counting (and skipping)
            those that do not decode. Off, messages are passed on unchecked.

    Returns:
        The open reader (a context manager).

    Raises:
        NotALogError: The path is not a log.
        LogReadError: A bag whose container cannot be read.
        LogProblemError: Under ``strict``, a problem found when opening.
    """
    # The backends subclass LogReader, so they are imported here, not at the top.
    from hil.log.bag_reader import Rosbag1Reader, Rosbag2Reader
    from hil.log.mcap_reader import McapReader

    fmt = detect_format(path)
    p = Path(path)
    if p.name == "metadata.yaml" and p.is_file():
        p = p.parent
    if fmt == "mcap":
        return McapReader(p, strict=strict, validate=validate)
    if fmt == "rosbag1":
        return Rosbag1Reader(p, strict=strict, validate=validate)
    return Rosbag2Reader(p, strict=strict, validate=validate)
