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
`hil.log.mcap_reader` reads logs through it, `hil.log.recovery` salvages them. The
record layout is `hil.log.mcap_records`, the search past damage `hil.log.mcap_salvage`.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.opcode import Opcode

from hil.log.errors import McapCrcError, McapRecordError, NotALogError
from hil.log.mcap_records import (
    RECORD_HEAD,
    Channel,
    Cursor,
    Schema,
    chunk_records,
    opname,
    parse_channel,
    parse_message,
    parse_schema,
)
from hil.log.mcap_salvage import find_record, partial_messages, plausible
from hil.log.reader_base import LogProblem
from hil.log.sniff import MCAP_MAGIC

__all__ = [
    "DamagedChunk",
    "McapScan",
    "Unit",
    "scan_mcap",
    "unit_messages",
]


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
        opcode, length = RECORD_HEAD.unpack(head) if len(head) == 9 else (0, 0)
        if salvage and (
            (len(head) == 9 and not plausible(opcode, length, size - pos - 9))
            or (pos == len(MCAP_MAGIC) and not scan.magic and opcode != Opcode.HEADER)
        ):
            found = find_record(file, pos + 1, size)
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
            scan.truncated, scan.cut_offset, scan.cut_record = True, pos, opname(opcode)
            lost: int | None = 0
            if opcode == Opcode.MESSAGE:
                lost = 1
            elif opcode == Opcode.CHUNK:
                file.seek(pos + 9)  # a salvage search may have moved it
                lost = partial_messages(file.read(size - pos - 9)) or None
            scan.truncated_messages = lost
            scan.problems.append(
                LogProblem(
                    "truncated",
                    f"a {opname(opcode)} record needs {length} bytes, "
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
                    c = Cursor(body)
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
                LogProblem("bad-record", f"a {opname(opcode)} record: {exc}", None, pos, None, 0)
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
        c = Cursor(body)
        scan.profile, scan.library = c.string(), c.string()
    elif opcode == Opcode.SCHEMA:
        schema = parse_schema(body)
        scan.schemas.setdefault(schema.id, schema)
    elif opcode == Opcode.CHANNEL:
        channel = parse_channel(body)
        scan.channels.setdefault(channel.id, channel)
    elif opcode == Opcode.METADATA:
        c = Cursor(body)
        name = c.string()
        scan.metadata.append((name, c.string_map()))
    elif opcode == Opcode.ATTACHMENT:
        c = Cursor(body)
        log_time, create_time = c.u64(), c.u64()
        name, media_type = c.string(), c.string()
        scan.attachments.append((log_time, create_time, name, media_type, c.take(c.u64())))
    elif opcode == Opcode.STATISTICS:
        scan.statistics_count = Cursor(body).u64()
    elif opcode == Opcode.MESSAGE:
        channel_id, _, log_time, _, _ = parse_message(body)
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
                schema = parse_schema(rec)
                scan.schemas.setdefault(schema.id, schema)
            elif opcode == Opcode.CHANNEL:
                channel = parse_channel(rec)
                scan.channels.setdefault(channel.id, channel)
            elif opcode == Opcode.MESSAGE:
                channel_id, _, log_time, _, _ = parse_message(rec)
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
        yield parse_message(body)
        return
    for _, opcode, rec in chunk_records(body):
        if opcode == Opcode.MESSAGE:
            yield parse_message(rec)
