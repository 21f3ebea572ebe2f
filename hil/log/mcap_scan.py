"""The MCAP scanner: hil's own pass over `mcap`'s record layout, tolerant of damage.

MCAP is read record by record here (not with `mcap`'s reader, which stops at the
first damage), so that:

* a truncated file (recorder killed) reads up to its last whole record;
* a chunk whose CRC does not match, or that does not decompress, is recorded as
  damaged, and the chunks around it still read;
* the message index records after a damaged chunk say how many messages it held;
* a file cut inside a chunk says how many whole messages the chunk's readable
  part held (a zstd or lz4 stream decompresses up to the cut), a lower bound of
  what the cut lost;
* with ``salvage=True`` (`hil.log.recovery`), a damaged magic or header, or any
  record that cannot be one (an unknown opcode, a length past the end of the file),
  does not end the scan: it searches forward for the next chunk record (opcode
  0x06 whose fields add up to its length, whose body decompresses and whose CRC
  matches) or metadata record (0x0c whose name and entries add up to its length
  and read) and goes on from there, counting the bytes it skipped.

`scan_mcap` reads every top-level record once and returns a `McapScan`: schemas,
channels, metadata, attachments, the `Unit` s that read (whole chunks and loose
message records) and the damage. `unit_messages` reads one unit's messages back.
`hil.log.mcap_reader` reads logs through it, `hil.log.recovery` salvages them.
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
# A chunk body's fixed head: start, end, uncompressed size, CRC, compression length.
_CHUNK_HEAD = struct.Struct("<QQQII")
_CHUNK_MIN = _CHUNK_HEAD.size + 8  # with an empty compression name and records length
_COMPRESSIONS = (b"", b"zstd", b"lz4")
#: The largest opcode MCAP defines (0x10; data end is 0x0f, footer 0x02).
_MAX_OPCODE = 0x10
#: Bytes read at a time while salvage searches for a record.
_WINDOW = 1 << 20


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
            (None: unknown; for a cut chunk, the whole messages in its readable
            part, a lower bound).
        size: The file's size, bytes.
        magic: Whether the file starts with the MCAP magic.
        data_end: Whether the data end record was read: every chunk and message
            the writer wrote precedes it, so a cut after it loses no message.
        cut_offset: Where the last whole record ends when the file is cut
            (``size`` when it ends between records); None when not cut.
        cut_record: The kind of record the file was cut in (``chunk``,
            ``message``...), ``""`` when cut between records or not cut.
        skipped: ``(offset, length)`` of each damaged byte range that salvage
            scanned past.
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
    size: int = 0
    magic: bool = True
    data_end: bool = False
    cut_offset: int | None = None
    cut_record: str = ""
    skipped: list[tuple[int, int]] = field(default_factory=list)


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


def _partial_messages(prefix: bytes) -> int:
    """Whole message records in the readable start of a cut chunk body (0: none)."""
    if len(prefix) < _CHUNK_HEAD.size:
        return 0
    *_, clen = _CHUNK_HEAD.unpack_from(prefix)
    start = _CHUNK_HEAD.size + clen + 8
    if clen > 4 or len(prefix) <= start:
        return 0
    compression = prefix[_CHUNK_HEAD.size : _CHUNK_HEAD.size + clen]
    data = prefix[start:]
    try:
        if compression == b"zstd":
            import zstandard

            # A stream decompressor gives what the cut frame holds up to the cut.
            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == b"lz4":
            lz4_frame: Any = importlib.import_module("lz4.frame")  # untyped
            raw = bytes(lz4_frame.LZ4FrameDecompressor().decompress(data))
        elif compression == b"":
            raw = data
        else:
            return 0
    except Exception:  # the cut part does not decompress either: nothing known
        return 0
    count, pos = 0, 0
    while pos + 9 <= len(raw):
        opcode, length = _RECORD_HEAD.unpack_from(raw, pos)
        if pos + 9 + length > len(raw):
            break
        count += opcode == Opcode.MESSAGE
        pos += 9 + length
    return count


def _chunk_length(head: bytes, room: int) -> int | None:
    """The body length of a chunk record whose first bytes are ``head``, if they fit.

    ``room`` is how many bytes the file has after the record's 9-byte head. The
    test is the layout: opcode 0x06, a length that the chunk's own fields (the
    compression name, the records' length) add up to exactly, and that fits.
    """
    if len(head) < 9 + _CHUNK_MIN or head[0] != Opcode.CHUNK:
        return None
    length = int.from_bytes(head[1:9], "little")
    if not _CHUNK_MIN <= length <= room:
        return None
    start, end, _, _, clen = _CHUNK_HEAD.unpack_from(head, 9)
    if clen > 4 or start > end or len(head) < 9 + _CHUNK_MIN + clen:
        return None
    at = 9 + _CHUNK_HEAD.size
    if head[at : at + clen] not in _COMPRESSIONS:
        return None
    records = int.from_bytes(head[at + clen : at + clen + 8], "little")
    return length if _CHUNK_MIN + clen + records == length else None


def _metadata_length(head: bytes, room: int) -> int | None:
    """The body length of a metadata record starting ``head``, if its layout fits."""
    if len(head) < 9 + 8 or head[0] != Opcode.METADATA:
        return None
    length = int.from_bytes(head[1:9], "little")
    name = int.from_bytes(head[9:13], "little")
    if not 8 <= length <= room or name > length - 8 or len(head) < 13 + name + 4:
        return None
    entries = int.from_bytes(head[13 + name : 17 + name], "little")
    return length if 8 + name + entries == length else None


def _find_record(file: IO[bytes], start: int, size: int) -> tuple[int, int, bytes] | None:
    """The first readable chunk or metadata record at or after ``start``.

    Returns:
        Its offset, opcode and body; None when none is left in the file.
    """
    lookahead = 9 + _CHUNK_MIN + 4 + 512  # a metadata name may run up to 512 bytes
    window = start
    while window < size:
        file.seek(window)
        buf = file.read(_WINDOW + lookahead)
        for i in _candidates(buf, min(_WINDOW, len(buf))):
            head = buf[i : i + lookahead]
            room = size - (window + i) - 9
            chunk = head[0] == Opcode.CHUNK
            length = _chunk_length(head, room) if chunk else _metadata_length(head, room)
            if length is None:
                continue
            file.seek(window + i + 9)
            body = file.read(length)
            try:
                if chunk:
                    chunk_records(body)
                else:
                    c = _Cursor(body)
                    c.string()
                    c.string_map()
            except McapRecordError:
                continue
            return window + i, head[0], body
        window += _WINDOW
    return None


def _candidates(buf: bytes, end: int) -> Iterator[int]:
    """Offsets below ``end`` of the bytes 0x06 (chunk) and 0x0c (metadata), in order."""
    nxt = {op: buf.find(op, 0, end) for op in (b"\x06", b"\x0c")}
    while True:
        live = [(i, op) for op, i in nxt.items() if i >= 0]
        if not live:
            return
        i, op = min(live)
        yield i
        nxt[op] = buf.find(op, i + 1, end)


def _plausible(opcode: int, length: int, room: int) -> bool:
    """Whether a record head can be a record: a known opcode, a length that fits.

    Opcodes 0x80 and up are left to applications, so they count as known.
    """
    return (0 < opcode <= _MAX_OPCODE or opcode >= 0x80) and length <= room


def scan_mcap(path: Path, file: IO[bytes], *, salvage: bool = False) -> McapScan:
    """Read every top-level record of an MCAP file once, checking every chunk.

    Args:
        path: For messages.
        file: The file, open for binary reading.
        salvage: Scan past a damaged magic, header or record for the next chunk
            record instead of stopping (or raising) there.

    Returns:
        What was found: schemas, channels, readable units, damage.

    Raises:
        NotALogError: The file does not start with the MCAP magic (not salvaging).
    """
    scan = McapScan()
    file.seek(0, 2)
    size = scan.size = file.tell()
    file.seek(0)
    if file.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        if not salvage:
            raise NotALogError(str(path), "no MCAP magic")
        scan.magic = False
        scan.problems.append(
            LogProblem(
                "bad-record", "the file does not start with the MCAP magic", None, 0, None, 0
            )
        )
    pos = len(MCAP_MAGIC)
    last_chunk: DamagedChunk | None = None
    while True:
        file.seek(pos)
        head = file.read(9)
        opcode, length = _RECORD_HEAD.unpack(head) if len(head) == 9 else (0, 0)
        if salvage and (
            (len(head) == 9 and not _plausible(opcode, length, size - pos - 9))
            or (pos == len(MCAP_MAGIC) and not scan.magic and opcode != Opcode.HEADER)
        ):
            found = _find_record(file, pos + 1, size)
            if found is not None:
                at, found_op, found_body = found
                _skip(scan, pos, at - pos)
                last_chunk = _scan_record(scan, at, found_op, found_body)
                pos = at + 9 + len(found_body)
                continue
            if length <= size - pos - 9:  # not a cut record: damage to the end
                _skip(scan, pos, size - pos)
                scan.truncated, scan.cut_offset = True, pos
                break
        if len(head) < 9:
            scan.truncated, scan.cut_offset = True, pos
            what = "without a footer" if not head else "inside a record header"
            scan.problems.append(
                LogProblem("truncated", f"the file ends at byte {size} {what}", None, pos, None, 0)
            )
            break
        if length > size - pos - 9:
            scan.truncated, scan.cut_offset, scan.cut_record = True, pos, _opname(opcode)
            lost: int | None = 0
            if opcode == Opcode.MESSAGE:
                lost = 1
            elif opcode == Opcode.CHUNK:
                file.seek(pos + 9)  # a salvage search may have moved it
                lost = _partial_messages(file.read(size - pos - 9)) or None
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
        file.seek(pos + 9)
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
                    scan.truncated, scan.cut_offset = True, pos + 9 + length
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
            if opcode == Opcode.DATA_END:
                scan.data_end = True
            last_chunk = _scan_record(scan, pos, opcode, body)
        except McapRecordError as exc:
            scan.problems.append(
                LogProblem("bad-record", f"a {_opname(opcode)} record: {exc}", None, pos, None, 0)
            )
        pos += 9 + length
    return scan


def _skip(scan: McapScan, pos: int, length: int) -> None:
    """Count a damaged byte range that salvage scanned past."""
    scan.skipped.append((pos, length))
    scan.problems.append(
        LogProblem(
            "bad-record",
            f"{length} damaged bytes skipped (no record reads there)",
            None,
            pos,
            None,
            None,
        )
    )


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
