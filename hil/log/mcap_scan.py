"""The MCAP scanner: hil's own pass over `mcap`'s record layout, tolerant of damage.

MCAP is read record by record here (not with `mcap`'s reader, which stops at the
first damage), so that:

* a truncated file (recorder killed) reads up to its last whole record;
* a chunk whose CRC does not match, or that does not decompress, is recorded as
  damaged, and the chunks around it still read;
* the message index records after a damaged chunk say how many messages it held.

`scan_mcap` reads every top-level record once and returns a `McapScan`: schemas,
channels, metadata, attachments, the `Unit` s that read (whole chunks and loose
message records) and the damage. `unit_messages` reads one unit's messages back.
`hil.log.mcap_reader` reads logs through it, `hil.log.recover` salvages them.
"""

from __future__ import annotations

import importlib
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from mcap.opcode import Opcode

from hil.log.errors import McapCrcError, McapRecordError, NotALogError
from hil.log.reader import LogProblem
from hil.log.sniff import MCAP_MAGIC

__all__ = [
    "Channel",
    "DamagedChunk",
    "McapScan",
    "Schema",
    "Unit",
    "chunk_records",
    "scan_mcap",
    "unit_messages",
]

_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length


class _Cursor:
    """Bounds-checked little-endian reads over one record's bytes."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = 0

    def take(self, n: int) -> bytes:
        end = self.pos + n
        if n < 0 or end > len(self.buf):
            raise McapRecordError(f"needs {n} bytes at {self.pos}, the record has {len(self.buf)}")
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
            raise McapRecordError(f"a string is not UTF-8: {exc.reason}") from None

    def string_map(self) -> dict[str, str]:
        inner = _Cursor(self.take(self.u32()))
        out: dict[str, str] = {}
        while inner.pos < len(inner.buf):
            key = inner.string()
            out[key] = inner.string()
        return out


@dataclass
class Schema:
    """A schema record: a type's ``name`` and its definition ``data`` in ``encoding``."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Channel:
    """A channel record: a ``topic``, its schema's id (0: none) and message encoding."""

    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


@dataclass
class Unit:
    """A whole chunk, or one message record outside chunks, that reads."""

    offset: int  # of the record
    length: int  # of its body
    chunk: bool
    start_ns: int
    end_ns: int  # inclusive
    channels: set[int]
    count: int


@dataclass
class DamagedChunk:
    """A chunk that does not read, and what its message indexes say it held."""

    offset: int
    kind: str
    detail: str
    indexed: int = 0


@dataclass
class McapScan:
    """What a pass over an MCAP file's records found.

    Attributes:
        profile: The header's profile.
        library: The header's library.
        schemas: Schema id → the first schema record with that id.
        channels: Channel id → the first channel record with that id.
        metadata: ``(name, mapping)`` of each metadata record, in file order.
        attachments: ``(log time, create time, name, media type, data)`` of each.
        units: The chunks and loose message records that read, in file order.
        damaged: The chunks that do not read.
        problems: Truncation and records that do not parse.
        counts: Channel id → messages in the units.
        statistics_count: The statistics record's message count, if it survived.
        truncated: The file ends early.
        truncated_messages: Messages lost in the record the file was cut in
            (None: unknown).
    """

    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: list[tuple[int, int, str, str, bytes]] = field(default_factory=list)
    units: list[Unit] = field(default_factory=list)
    damaged: list[DamagedChunk] = field(default_factory=list)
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
    raise McapRecordError(f"unsupported compression {compression!r}")


def _records(buf: bytes) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(offset, opcode, body)`` of the records packed in ``buf``."""
    pos = 0
    while pos < len(buf):
        if pos + 9 > len(buf):
            raise McapRecordError(f"a record header at {pos} is cut")
        opcode, length = _RECORD_HEAD.unpack_from(buf, pos)
        if pos + 9 + length > len(buf):
            raise McapRecordError(
                f"a record at {pos} needs {length} bytes, {len(buf) - pos - 9} remain"
            )
        yield pos, opcode, buf[pos + 9 : pos + 9 + length]
        pos += 9 + length


def _parse_message(body: bytes) -> tuple[int, int, int, int, bytes]:
    if len(body) < _MESSAGE_HEAD.size:
        raise McapRecordError(f"a message record of {len(body)} bytes, expected at least 22")
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
    return channel_id, sequence, log_time, publish_time, body[_MESSAGE_HEAD.size :]


def _parse_schema(body: bytes) -> Schema:
    c = _Cursor(body)
    return Schema(c.u16(), c.string(), c.string(), c.take(c.u32()))


def _parse_channel(body: bytes) -> Channel:
    c = _Cursor(body)
    channel_id, schema_id = c.u16(), c.u16()
    return Channel(channel_id, schema_id, c.string(), c.string(), c.string_map())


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
        McapRecordError: The chunk is damaged (message names bad CRC or why).
    """
    size, crc, compression, data = _chunk_payload(body)
    try:
        raw = _decompress(compression, data, size)
    except McapRecordError:
        raise
    except Exception as exc:  # corrupt compressed data: any codec failure
        raise McapRecordError(f"does not decompress ({compression}): {exc}") from None
    if len(raw) != size:
        raise McapRecordError(f"decompresses to {len(raw)} bytes, its header says {size}")
    if crc != 0 and zlib.crc32(raw) != crc:
        raise McapCrcError(
            f"CRC {zlib.crc32(raw):08x} of the uncompressed data, expected {crc:08x}"
        )
    return list(_records(raw))


def _opname(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"opcode 0x{opcode:02x}"


def scan_mcap(path: Path, file: IO[bytes]) -> McapScan:
    """Read every top-level record of an MCAP file once, checking every chunk.

    Args:
        path: For messages.
        file: The file, open for binary reading.

    Returns:
        What was found: schemas, channels, readable units, damage.

    Raises:
        NotALogError: The file does not start with the MCAP magic.
    """
    scan = McapScan()
    file.seek(0, 2)
    size = file.tell()
    file.seek(0)
    if file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise NotALogError(str(path), "no MCAP magic")
    pos = len(MCAP_MAGIC)
    last_chunk: DamagedChunk | None = None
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
        except McapRecordError as exc:
            scan.problems.append(
                LogProblem("bad-record", f"a {_opname(opcode)} record: {exc}", None, pos, None, 0)
            )
        pos += 9 + length
    return scan


def _scan_record(scan: McapScan, pos: int, opcode: int, body: bytes) -> DamagedChunk | None:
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
        scan.units.append(Unit(pos, len(body), False, log_time, log_time, {channel_id}, 1))
        scan.counts[channel_id] = scan.counts.get(channel_id, 0) + 1
    elif opcode == Opcode.CHUNK:
        return _scan_chunk(scan, pos, body)
    return None


def _scan_chunk(scan: McapScan, pos: int, body: bytes) -> DamagedChunk | None:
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
    except McapRecordError as exc:
        kind = "bad-crc" if isinstance(exc, McapCrcError) else "bad-chunk"
        damaged = DamagedChunk(pos, kind, f"a chunk {exc}")
        scan.damaged.append(damaged)
        return damaged
    if count:
        scan.units.append(Unit(pos, len(body), True, start, end, channels, count))
        for channel_id, n in counts.items():
            scan.counts[channel_id] = scan.counts.get(channel_id, 0) + n
    return None


def unit_messages(file: IO[bytes], unit: Unit) -> Iterator[tuple[int, int, int, int, bytes]]:
    """Yield ``(channel id, sequence, log time, publish time, data)`` of a unit.

    Raises:
        McapRecordError: The unit no longer reads as it did when scanned.
    """
    file.seek(unit.offset + 9)
    body = file.read(unit.length)
    if len(body) != unit.length:
        raise McapRecordError("the file changed since it was opened")
    if not unit.chunk:
        yield _parse_message(body)
        return
    for _, opcode, rec in chunk_records(body):
        if opcode == Opcode.MESSAGE:
            yield _parse_message(rec)
