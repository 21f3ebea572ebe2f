"""One reader for MCAP files, ROS 1 ``.bag`` files and ROS 2 bag folders.

`open_log` looks at what the path holds (not at its name) and returns a
`LogReader` that yields `LogMessage` objects in log-time order, with ``data`` as
ROS 2 CDR (encapsulation header included) whatever the format: ROS 1 payloads are
converted with the typestore's ``ros1_to_cdr``.

MCAP is read record by record with hil's own scanner over `mcap`'s record layout
(not `mcap`'s reader, which stops at the first damage), so that:

* a truncated file (recorder killed) reads up to its last whole record;
* a chunk whose CRC does not match, or that does not decompress, is skipped and
  counted, and the chunks around it still read;
* a channel whose schema is missing, not ``ros2msg``/``ros2idl`` or not ``cdr``
  is counted (with its message count) and skipped.

Bags are read with `rosbags`; their containers have no record-level recovery, so
a damaged bag is a `LogReadError`.

Types a log carries that hil's typestore lacks are registered into it (process
wide) from the log's own definitions: the MCAP schema text, the bag connection's
message definition. Types hil already knows are decoded with hil's definition; an
MCAP or ROS 2 schema that defines them differently is a ``schema-mismatch``
problem and its messages are skipped rather than decoded wrongly.

Nothing is dropped silently: every message that is skipped is counted in
`LogReader.problems`; with ``strict=True`` the first problem raises
`LogProblemError` instead.
"""

from __future__ import annotations

import heapq
import importlib
import re
import struct
import threading
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Self

from mcap.opcode import Opcode

from hil.log.errors import LogError, LogProblemError, LogReadError, NotALogError
from hil.msgs.cdr import decode
from hil.msgs.errors import MessageDecodeError, UnknownTypeError
from hil.msgs.typestore import get_typestore, has_type

__all__ = [
    "FORMATS",
    "PROBLEM_KINDS",
    "LogMessage",
    "LogProblem",
    "LogReader",
    "detect_format",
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
)

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_REGISTER_LOCK = threading.Lock()
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
_SEPARATOR = "=" * 80 + "\n"


# --- public data -------------------------------------------------------------------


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


# --- types from a log's own definitions ------------------------------------------


def _parse_definitions(text: str, typename: str, fmt: str) -> dict[str, Any]:
    """Parse a ``.msg`` (concatenated, rosbag2 style) or IDL definition."""
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if fmt == "msg":
        return dict(get_types_from_msg(text, typename))
    types: dict[str, Any] = {}
    if text.startswith(f"{_SEPARATOR}IDL: "):
        for part in text.split(_SEPARATOR)[1:]:
            _, idl = part.split("\n", 1)
            types.update(get_types_from_idl(idl))
    else:
        types.update(get_types_from_idl(text))
    return types


def _learn_type(typename: str, text: str, fmt: str, *, compare: bool) -> tuple[str, str] | None:
    """Make ``typename`` decodable, registering it from the log's definition.

    Args:
        typename: The type the log names.
        text: The log's definition of it (may be empty).
        fmt: ``msg`` or ``idl``.
        compare: Check that a type hil knows has the same fields in the log
            (not for ROS 1, whose standard types differ from ROS 2's by design).

    Returns:
        None when the type is usable, else ``(problem kind, reason)``.
    """
    known = has_type(typename)
    if known and not (compare and text):
        return None
    if not text:
        return ("unknown-schema", f"type {typename} is not known to hil and has no definition")
    try:
        types = _parse_definitions(text, typename, fmt)
    except Exception as exc:  # untrusted text: any parser failure means unusable
        if known:
            return None  # nothing to compare against; hil's definition decides
        return ("unknown-schema", f"the definition of {typename} does not parse: {exc}")
    store = get_typestore()
    if known:
        mine = store.fielddefs[typename]
        theirs = types.get(typename)
        if theirs is not None and _fields_of(theirs) != _fields_of(mine):
            return (
                "schema-mismatch",
                f"the log defines {typename} with other fields than hil does",
            )
        return None
    with _REGISTER_LOCK:
        missing = {k: v for k, v in types.items() if k not in store.fielddefs}
        try:
            store.register(missing)
        except Exception as exc:  # a conflicting or broken definition
            return ("unknown-schema", f"cannot register {typename}: {exc}")
    if not has_type(typename):
        return ("unknown-schema", f"the definition does not define {typename}")
    return None


def _fields_of(fielddef: Any) -> Any:
    """Return a type's fields (names and types), without constants, for comparison."""
    return tuple((name, repr(desc)) for name, desc in fielddef[1])


# --- MCAP --------------------------------------------------------------------------


class _BadRecordError(Exception):
    """A record whose bytes do not parse."""


class _Cursor:
    """Bounds-checked little-endian reads over one record's bytes."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = 0

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if n < 0 or end > len(self.buf):
            raise _BadRecordError(f"needs {n} bytes at {self.pos}, the record has {len(self.buf)}")
        out = self.buf[self.pos : end]
        self.pos = end
        return out

    def u16(self) -> int:
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        return int.from_bytes(self.take(8), "little")

    def string(self) -> str:
        raw = self.take(self.u32())
        try:
            return raw.decode()
        except UnicodeDecodeError as exc:
            raise _BadRecordError(f"a string is not UTF-8: {exc.reason}") from None

    def string_map(self) -> dict[str, str]:
        inner = _Cursor(self.take(self.u32()))
        out: dict[str, str] = {}
        while inner.pos < len(inner.buf):
            key = inner.string()
            out[key] = inner.string()
        return out


@dataclass
class _Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


@dataclass
class _Unit:
    """A whole chunk, or one message record outside chunks, that reads."""

    offset: int  # of the record
    length: int  # of its body
    chunk: bool
    start_ns: int
    end_ns: int  # inclusive
    channels: set[int]
    count: int


@dataclass
class _Damaged:
    """A chunk that does not read, and what its message indexes say it held."""

    offset: int
    kind: str
    detail: str
    indexed: int = 0


@dataclass
class _McapScan:
    """What a pass over an MCAP file's records found."""

    profile: str = ""
    library: str = ""
    schemas: dict[int, _Schema] = field(default_factory=dict)
    channels: dict[int, _Channel] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: list[tuple[int, int, str, str, bytes]] = field(default_factory=list)
    units: list[_Unit] = field(default_factory=list)
    damaged: list[_Damaged] = field(default_factory=list)
    problems: list[LogProblem] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    statistics_count: int | None = None
    truncated: bool = False
    truncated_messages: int | None = 0  # lost in the cut record; None = unknown


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        lz4_frame: Any = importlib.import_module("lz4.frame")  # untyped
        return bytes(lz4_frame.decompress(data))
    raise _BadRecordError(f"unsupported compression {compression!r}")


def _records(buf: bytes) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(offset, opcode, body)`` of the records packed in ``buf``."""
    pos = 0
    while pos < len(buf):
        if pos + 9 > len(buf):
            raise _BadRecordError(f"a record header at {pos} is cut")
        opcode, length = _RECORD_HEAD.unpack_from(buf, pos)
        if pos + 9 + length > len(buf):
            raise _BadRecordError(
                f"a record at {pos} needs {length} bytes, {len(buf) - pos - 9} remain"
            )
        yield pos, opcode, buf[pos + 9 : pos + 9 + length]
        pos += 9 + length


def _parse_message(body: bytes) -> tuple[int, int, int, int, bytes]:
    if len(body) < _MESSAGE_HEAD.size:
        raise _BadRecordError(f"a message record of {len(body)} bytes, expected at least 22")
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
    return channel_id, sequence, log_time, publish_time, body[_MESSAGE_HEAD.size :]


def _parse_schema(body: bytes) -> _Schema:
    c = _Cursor(body)
    return _Schema(c.u16(), c.string(), c.string(), c.take(c.u32()))


def _parse_channel(body: bytes) -> _Channel:
    c = _Cursor(body)
    channel_id, schema_id = c.u16(), c.u16()
    return _Channel(channel_id, schema_id, c.string(), c.string(), c.string_map())


def _chunk_payload(body: bytes) -> tuple[int, int, str, bytes]:
    """Return ``(uncompressed size, crc, compression, compressed records)``."""
    c = _Cursor(body)
    c.u64()  # message start time: recomputed from the messages themselves
    c.u64()
    size, crc = c.u64(), c.u32()
    compression = c.string()
    return size, crc, compression, c.take(c.u64())


def chunk_records(body: bytes) -> list[tuple[int, int, bytes]]:
    """Decompress and CRC-check a chunk record's body; return its inner records.

    Raises:
        _BadRecordError: The chunk is damaged (message names bad CRC or why).
    """
    size, crc, compression, data = _chunk_payload(body)
    try:
        raw = _decompress(compression, data, size)
    except _BadRecordError:
        raise
    except Exception as exc:  # corrupt compressed data: any codec failure
        raise _BadRecordError(f"does not decompress ({compression}): {exc}") from None
    if len(raw) != size:
        raise _BadRecordError(f"decompresses to {len(raw)} bytes, its header says {size}")
    if crc != 0 and zlib.crc32(raw) != crc:
        raise _BadCrcError(
            f"CRC {zlib.crc32(raw):08x} of the uncompressed data, expected {crc:08x}"
        )
    return list(_records(raw))


class _BadCrcError(_BadRecordError):
    """A chunk whose data does not match its CRC."""


def _opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def scan_mcap(path: Path, file: IO[bytes]) -> _McapScan:
    """Read every top-level record of an MCAP file once, checking every chunk.

    Args:
        path: For messages.
        file: The file, open for binary reading.

    Returns:
        What was found: schemas, channels, readable units, damage.

    Raises:
        NotALogError: The file does not start with the MCAP magic.
    """
    scan = _McapScan()
    file.seek(0, 2)
    size = file.tell()
    file.seek(0)
    if file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise NotALogError(str(path), "no MCAP magic")
    pos = len(MCAP_MAGIC)
    last_chunk: _Damaged | None = None
    while True:
        head = file.read(9)
        if len(head) < 9:
            scan.truncated = True
            what = "without a footer" if not head else "inside a record header"
            scan.problems.append(
                LogProblem("truncated", f"the file ends at byte {size} {what}", None, pos, None, 0)
            )
            break
        opcode, length = _RECORD_HEAD.unpack(head)
        if length > size - pos - 9:
            scan.truncated = True
            lost: int | None = 0
            if opcode == Opcode.MESSAGE:
                lost = 1
            elif opcode == Opcode.CHUNK:
                lost = None
            scan.truncated_messages = lost
            scan.problems.append(
                LogProblem(
                    "truncated",
                    f"a {_opname(opcode)} record needs {length} bytes, "
                    f"the file ends {size - pos - 9} bytes into it",
                    None,
                    pos,
                    None,
                    lost,
                )
            )
            break
        body = file.read(length)
        try:
            if opcode == Opcode.MESSAGE_INDEX:
                # The indexes after a chunk say how many messages a damaged one held.
                if last_chunk is not None:
                    c = _Cursor(body)
                    c.u16()
                    last_chunk.indexed += c.u32() // 16
                pos += 9 + length
                continue
            last_chunk = None
            if opcode == Opcode.FOOTER:
                if file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                    scan.truncated = True
                    scan.problems.append(
                        LogProblem(
                            "truncated",
                            "the footer is not followed by the magic",
                            None,
                            pos,
                            None,
                            0,
                        )
                    )
                break
            last_chunk = _scan_record(scan, pos, opcode, body)
        except _BadRecordError as exc:
            scan.problems.append(
                LogProblem("bad-record", f"a {_opname(opcode)} record: {exc}", None, pos, None, 0)
            )
        pos += 9 + length
    return scan


def _scan_record(scan: _McapScan, pos: int, opcode: int, body: bytes) -> _Damaged | None:
    """Take in one top-level record; return the damaged chunk its indexes may follow."""
    if opcode == Opcode.HEADER:
        c = _Cursor(body)
        scan.profile, scan.library = c.string(), c.string()
    elif opcode == Opcode.SCHEMA:
        schema = _parse_schema(body)
        scan.schemas.setdefault(schema.id, schema)
    elif opcode == Opcode.CHANNEL:
        channel = _parse_channel(body)
        scan.channels.setdefault(channel.id, channel)
    elif opcode == Opcode.METADATA:
        c = _Cursor(body)
        name = c.string()
        scan.metadata.append((name, c.string_map()))
    elif opcode == Opcode.ATTACHMENT:
        c = _Cursor(body)
        log_time, create_time = c.u64(), c.u64()
        name, media_type = c.string(), c.string()
        scan.attachments.append((log_time, create_time, name, media_type, c.take(c.u64())))
    elif opcode == Opcode.STATISTICS:
        scan.statistics_count = _Cursor(body).u64()
    elif opcode == Opcode.MESSAGE:
        channel_id, _, log_time, _, _ = _parse_message(body)
        scan.units.append(_Unit(pos, len(body), False, log_time, log_time, {channel_id}, 1))
        scan.counts[channel_id] = scan.counts.get(channel_id, 0) + 1
    elif opcode == Opcode.CHUNK:
        return _scan_chunk(scan, pos, body)
    return None


def _scan_chunk(scan: _McapScan, pos: int, body: bytes) -> _Damaged | None:
    try:
        inner = chunk_records(body)
        channels: set[int] = set()
        counts: dict[int, int] = {}
        start, end, count = 2**64, -1, 0
        for _, opcode, rec in inner:
            if opcode == Opcode.SCHEMA:
                schema = _parse_schema(rec)
                scan.schemas.setdefault(schema.id, schema)
            elif opcode == Opcode.CHANNEL:
                channel = _parse_channel(rec)
                scan.channels.setdefault(channel.id, channel)
            elif opcode == Opcode.MESSAGE:
                channel_id, _, log_time, _, _ = _parse_message(rec)
                channels.add(channel_id)
                counts[channel_id] = counts.get(channel_id, 0) + 1
                start, end, count = min(start, log_time), max(end, log_time), count + 1
    except _BadRecordError as exc:
        kind = "bad-crc" if isinstance(exc, _BadCrcError) else "bad-chunk"
        damaged = _Damaged(pos, kind, f"a chunk {exc}")
        scan.damaged.append(damaged)
        return damaged
    if count:
        scan.units.append(_Unit(pos, len(body), True, start, end, channels, count))
        for channel_id, n in counts.items():
            scan.counts[channel_id] = scan.counts.get(channel_id, 0) + n
    return None


def unit_messages(file: IO[bytes], unit: _Unit) -> Iterator[tuple[int, int, int, int, bytes]]:
    """Yield ``(channel id, sequence, log time, publish time, data)`` of a unit.

    Raises:
        _BadRecordError: The unit no longer reads as it did when scanned.
    """
    file.seek(unit.offset + 9)
    body = file.read(unit.length)
    if len(body) != unit.length:
        raise _BadRecordError("the file changed since it was opened")
    if not unit.chunk:
        yield _parse_message(body)
        return
    for _, opcode, rec in chunk_records(body):
        if opcode == Opcode.MESSAGE:
            yield _parse_message(rec)


class _McapReader(LogReader):
    format = "mcap"

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        self._file: IO[bytes] | None = path.open("rb")
        try:
            self.scan = scan_mcap(path, self._file)
            self._take_in(self.scan)
        except BaseException:
            self.close()
            raise

    def _take_in(self, scan: _McapScan) -> None:
        self.truncated = scan.truncated
        for name, mapping in scan.metadata:
            self.metadata.setdefault(name, {}).update(mapping)
        problems = list(scan.problems)
        for d in scan.damaged:
            problems.append(LogProblem(d.kind, d.detail, None, d.offset, None, d.indexed or None))
        self._types: dict[int, str] = {}
        self._readable: set[int] = set()
        for channel in sorted(scan.channels.values(), key=lambda c: c.id):
            schema = scan.schemas.get(channel.schema_id)
            typename = schema.name if schema is not None else ""
            self.topics[channel.topic] = typename
            self._types[channel.id] = typename
            count = scan.counts.get(channel.id, 0)
            trouble = self._channel_trouble(channel, schema)
            if trouble is None:
                self._readable.add(channel.id)
                self.message_counts[channel.topic] = (
                    self.message_counts.get(channel.topic, 0) + count
                )
            else:
                kind, reason = trouble
                problems.append(LogProblem(kind, reason, channel.topic, None, None, count))
        for unit in scan.units:
            for channel_id in unit.channels - set(scan.channels):
                problems.append(
                    LogProblem(
                        "unknown-schema",
                        f"messages on channel {channel_id}, which has no channel record",
                        None,
                        unit.offset,
                        None,
                        None,
                    )
                )
        problems.sort(key=lambda p: -1 if p.offset is None else p.offset)
        for problem in problems:
            self._problem(problem)
        units = [u for u in scan.units if u.channels & self._readable]
        if units:
            self.start_ns = min(u.start_ns for u in units)
            self.end_ns = max(u.end_ns for u in units) + 1

    @staticmethod
    def _channel_trouble(channel: _Channel, schema: _Schema | None) -> tuple[str, str] | None:
        if channel.encoding != "cdr":
            return (
                "unknown-schema",
                f"message encoding {channel.encoding!r}, expected 'cdr'",
            )
        if schema is None:
            what = "no schema" if channel.schema_id == 0 else f"schema {channel.schema_id} missing"
            return ("unknown-schema", f"the channel has {what}")
        if schema.encoding not in ("ros2msg", "ros2idl"):
            return (
                "unknown-schema",
                f"schema encoding {schema.encoding!r}, expected 'ros2msg' or 'ros2idl'",
            )
        try:
            text = schema.data.decode()
        except UnicodeDecodeError:
            text = ""
        fmt = "msg" if schema.encoding == "ros2msg" else "idl"
        return _learn_type(schema.name, text, fmt, compare=True)

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Yield messages in log-time order; see `LogReader.messages`."""
        return self._messages(topics, start_ns, end_ns, ordered=True)

    def messages_stored(self, topics: Collection[str] | None = None) -> Iterator[LogMessage]:
        """Yield messages in the order they are stored in the file (for `log_info`)."""
        return self._messages(topics, None, None, ordered=False)

    def _messages(
        self,
        topics: Collection[str] | None,
        start_ns: int | None,
        end_ns: int | None,
        *,
        ordered: bool,
    ) -> Iterator[LogMessage]:
        if self._file is None:
            raise LogError(f"{self.path}: the reader is closed")
        file = self._file
        wanted_topics = self._select(topics)
        wanted = {cid for cid in self._readable if self.scan.channels[cid].topic in wanted_topics}
        lo = -1 if start_ns is None else start_ns
        hi = 2**64 if end_ns is None else end_ns
        units = [
            u for u in self.scan.units if u.channels & wanted and u.end_ns >= lo and u.start_ns < hi
        ]
        if ordered:
            units.sort(key=lambda u: (u.start_ns, u.offset))
        heap: list[tuple[int, int, int, LogMessage]] = []
        for order, unit in enumerate(units):
            while ordered and heap and heap[0][0] < unit.start_ns:
                yield heapq.heappop(heap)[3]
            for index, message in enumerate(self._load(file, unit, wanted, lo, hi)):
                if message is None:
                    continue
                if ordered:
                    heapq.heappush(heap, (message.log_time_ns, order, index, message))
                else:
                    yield message
        while heap:
            yield heapq.heappop(heap)[3]

    def _load(
        self, file: IO[bytes], unit: _Unit, wanted: set[int], lo: int, hi: int
    ) -> Iterator[LogMessage | None]:
        try:
            records = list(unit_messages(file, unit))
        except _BadRecordError as exc:
            self._problem(
                LogProblem("bad-chunk", str(exc), None, unit.offset, None, unit.count),
                ("unit", unit.offset),
            )
            return
        for index, (channel_id, sequence, log_time, publish_time, data) in enumerate(records):
            if channel_id not in wanted or not lo <= log_time < hi:
                yield None
                continue
            message = LogMessage(
                self.scan.channels[channel_id].topic,
                self._types[channel_id],
                log_time,
                publish_time,
                data,
                sequence,
            )
            yield self._validated(message, (unit.offset, index))

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None


# --- bags --------------------------------------------------------------------------


class _BagReader(LogReader):
    """Common part of the rosbags-backed readers."""

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        self._reader: Any = None
        self._connections: dict[str, list[Any]] = {}
        self._unusable: set[str] = set()

    def _setup(self, reader: Any, *, ros1: bool) -> None:
        self._reader = reader
        for conn in reader.connections:
            self._connections.setdefault(conn.topic, []).append(conn)
            self.topics[conn.topic] = conn.msgtype
        for topic, conns in self._connections.items():
            conn = conns[0]
            fmt = "idl" if conn.msgdef.format.name == "IDL" else "msg"
            trouble = _learn_type(conn.msgtype, conn.msgdef.data or "", fmt, compare=not ros1)
            count = sum(int(c.msgcount) for c in conns)
            if trouble is not None:
                self._unusable.add(topic)
                self._problem(LogProblem(trouble[0], trouble[1], topic, None, None, count))
            else:
                self.message_counts[topic] = count
        if reader.message_count:
            self.start_ns = int(reader.start_time)
            self.end_ns = int(reader.end_time)

    def _payload(self, raw: bytes, typename: str) -> bytes:
        return raw

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Yield messages in log-time order; see `LogReader.messages`."""
        if self._reader is None:
            raise LogError(f"{self.path}: the reader is closed")
        wanted = self._select(topics) - self._unusable
        conns = [c for t in sorted(wanted) for c in self._connections[t]]
        if not conns:
            return
        index = 0
        iterator = self._reader.messages(connections=conns, start=start_ns, stop=end_ns)
        while True:
            try:
                conn, timestamp, raw = next(iterator)
            except StopIteration:
                return
            except Exception as exc:  # rosbags' readers fail in many ways on damage
                self._problem(
                    LogProblem(
                        "unreadable", f"the bag reader failed: {exc}", None, None, None, None
                    ),
                    ("unreadable", index),
                )
                return
            index += 1
            try:
                data = self._payload(raw, conn.msgtype)
            except Exception as exc:  # untrusted bytes: any conversion failure
                self._problem(
                    LogProblem(
                        "undecodable",
                        f"cannot convert the ROS 1 message to CDR: {exc}",
                        conn.topic,
                        None,
                        int(timestamp),
                    ),
                    ("convert", index),
                )
                continue
            message = LogMessage(conn.topic, conn.msgtype, int(timestamp), int(timestamp), data)
            checked = self._validated(message, ("decode", index))
            if checked is not None:
                yield checked

    def close(self) -> None:
        """Close the bag."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None


class _Rosbag1Reader(_BagReader):
    format = "rosbag1"

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        from rosbags.rosbag1 import Reader

        reader = Reader(path)
        try:
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError and others on damage
            raise LogReadError(
                str(path), f"{exc} (a truncated ROS 1 bag can be repaired with `rosbag reindex`)"
            ) from None
        try:
            self._setup(reader, ros1=True)
        except BaseException:
            reader.close()
            raise

    def _payload(self, raw: bytes, typename: str) -> bytes:
        return bytes(get_typestore().ros1_to_cdr(raw, typename))


_STORAGE = re.compile(r"^\s*storage_identifier:\s*['\"]?(\w+)", re.MULTILINE)
_CUSTOM_SPLIT = "/"


class _Rosbag2Reader(_BagReader):
    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        from rosbags.rosbag2 import Reader

        meta = (path / "metadata.yaml").read_text(encoding="utf-8", errors="replace")
        match = _STORAGE.search(meta)
        storage = match[1] if match else "sqlite3"
        self.format = f"rosbag2-{storage}"
        try:
            reader = Reader(path)
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError and others on damage
            raise LogReadError(str(path), str(exc)) from None
        try:
            custom = reader.storage.metadata.custom or {}
            for key, value in custom.items():
                name, sep, sub = str(key).partition(_CUSTOM_SPLIT)
                if not sep:
                    name, sub = "custom_data", str(key)
                self.metadata.setdefault(name, {})[sub] = str(value)
            self._setup(reader, ros1=False)
        except BaseException:
            reader.close()
            raise


# --- opening -----------------------------------------------------------------------


def detect_format(path: str | Path) -> str:
    """Return which of `FORMATS` the path holds.

    Args:
        path: An MCAP file, a ``.bag`` file or a ROS 2 bag folder (or its
            ``metadata.yaml``).

    Returns:
        The format.

    Raises:
        NotALogError: It is none of them (missing, empty, text, ...).
    """
    p = Path(path)
    if p.name == "metadata.yaml" and p.is_file():
        p = p.parent
    if p.is_dir():
        meta = p / "metadata.yaml"
        if not meta.is_file():
            raise NotALogError(str(path), "a folder without metadata.yaml")
        match = _STORAGE.search(meta.read_text(encoding="utf-8", errors="replace"))
        storage = match[1] if match else "sqlite3"
        if storage not in ("sqlite3", "mcap"):
            raise NotALogError(str(path), f"a ROS 2 bag with storage {storage!r}")
        return f"rosbag2-{storage}"
    if not p.exists():
        raise NotALogError(str(path), "no such file or folder")
    with p.open("rb") as f:
        head = f.read(16)
    if not head:
        raise NotALogError(str(path), "an empty file")
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ROSBAG1_MAGIC[: len(head)]) and len(head) >= len(ROSBAG1_MAGIC):
        return "rosbag1"
    if head.startswith(SQLITE_MAGIC):
        raise NotALogError(
            str(path), "an SQLite file; open the ROS 2 bag folder that holds it instead"
        )
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        raise NotALogError(str(path), f"{len(head)} bytes, too short for the MCAP magic")
    return _not_a_log(path, head)


def _not_a_log(path: str | Path, head: bytes) -> str:
    try:
        head.decode("ascii")
        what = "a text file"
    except UnicodeDecodeError:
        what = f"unknown bytes {head[:8].hex(' ')}"
    raise NotALogError(str(path), what)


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
    fmt = detect_format(path)
    p = Path(path)
    if p.name == "metadata.yaml" and p.is_file():
        p = p.parent
    if fmt == "mcap":
        return _McapReader(p, strict=strict, validate=validate)
    if fmt == "rosbag1":
        return _Rosbag1Reader(p, strict=strict, validate=validate)
    return _Rosbag2Reader(p, strict=strict, validate=validate)
