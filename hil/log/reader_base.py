"""What every log reader shares: `LogReader`, the `LogMessage` s it yields, `LogProblem`.

A backend (`hil.log.mcap_reader`, `hil.log.bag_reader`) subclasses `LogReader`
and yields `LogMessage` objects in log-time order, with ``data`` as ROS 2 CDR
(encapsulation header included) whatever the format. Nothing is dropped silently:
every message that is skipped is counted in `LogReader.problems`; with
``strict=True`` the first problem raises `LogProblemError` instead.

`hil.log.reader.open_log` picks the backend (`hil.log.formats`); the writers of
`hil.log.conversion` take a reader's `Messages`.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.closing import Closing
from hil.log.errors import LogError, LogProblemError
from hil.msgs.cdr import decode
from hil.msgs.errors import MessageDecodeError, UnknownTypeError
from hil.msgs.typestore import get_typestore

__all__ = [
    "PROBLEM_KINDS",
    "ROS1_DEFINITION_KEY",
    "ROS1_MD5_KEY",
    "LogMessage",
    "LogProblem",
    "LogReader",
    "Messages",
    "readable_topics",
]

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

#: MCAP channel metadata a conversion writes from a ROS 1 input: the connection's
#: ``message_definition`` (its full text, comments and all) and ``md5sum``, so that
#: the MCAP converted back to a bag carries the text ``rosbag check`` compares.
ROS1_DEFINITION_KEY = "ros1_message_definition"
ROS1_MD5_KEY = "ros1_md5sum"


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


class LogReader(Closing):
    """A log opened for reading; use `hil.log.reader.open_log` to make one.

    Attributes:
        path: The log.
        format: One of `hil.log.formats.FORMATS`.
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
        ros1_definitions: Topic → the ROS 1 ``(message_definition, md5sum)`` the log
            carries for it: a ROS 1 bag's connection record, an MCAP channel's
            `ROS1_DEFINITION_KEY` and `ROS1_MD5_KEY`; topics without one left out.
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
        self.ros1_definitions: dict[str, tuple[str, str]] = {}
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

    def messages_stored(self, topics: Collection[str] | None = None) -> Iterator[LogMessage]:
        """Yield messages in the order the file stores them (a bag: log-time order).

        `hil.log.info` reads MCAP in storage order to see log times written backwards.
        """
        return self.messages(topics)

    def close(self) -> None:
        """Close the log's files."""

    def _closed_error(self) -> Exception:
        return LogError(f"{self.path}: the reader is closed")


#: A reader's messages of the given topics, in the order the writers copy them.
Messages = Callable[[Iterable[str]], Iterator[LogMessage]]


def readable_topics(reader: LogReader) -> dict[str, str]:
    """Topics whose type the typestore knows (others are counted problems)."""
    store = get_typestore()
    return {t: ty for t, ty in reader.topics.items() if ty in store.fielddefs}
