"""`recover`: salvage a truncated or damaged MCAP file into a whole one.

Saved: every message of every whole chunk whose CRC matches and that
decompresses, every readable message record outside chunks, with the schemas,
channels (as they were: any encoding), metadata and attachments that read. A
channel whose schema record was lost (it sat in a damaged chunk and the summary
did not survive) keeps its messages, with no schema (id 0); a message whose
channel record was lost cannot be placed and counts as lost. The
output is a fresh chunked, zstd-compressed MCAP with its summary.

A damaged magic or header does not stop it: the input is scanned with
``salvage=True`` (`hil.log.mcap_scan`), which searches past damaged bytes for the
next chunk (or metadata) record that reads. An input that does not start with the
magic is taken as MCAP when that search finds one; else it is not a log.

Lost, estimated per damage:

* a damaged chunk (bad CRC, does not decompress): the entries of the message
  index records that follow it in the file, when they survive; else unknown;
* the record the file was cut in: 1 for a message record; for a chunk, the
  whole messages its readable part holds (at least 1); 0 for anything else;
* a file cut before its data end record (a recorder killed, or a disk full):
  besides the cut record, whatever the writer had not written yet — its open
  chunk — is lost, and nothing in the file says how much: unless the cut is in a
  chunk (being written, none open yet behind it) it is estimated as one
  chunk like the last whole ones before the cut (`OPEN_CHUNK_BASIS` of them: their
  mean message count, and their mean period of log time, the chunk's time bound
  for a time-bounded writer such as hil's recorder), counted in ``lost`` and given
  as ``open_chunk_messages`` and ``open_chunk_s``; the loss is not exact;
* damaged bytes scanned past: unknown;
* when the file's statistics record survived, its message count minus the saved
  ones instead (exact).

A cut after the data end record (inside the summary) loses no message. An
unknown damaged chunk or cut chunk counts as 1 in `RecoverReport.lost` (each held
a message at least), the open chunk as its estimate (0 when no whole chunk reads);
either makes ``exact`` false. Exit
codes follow ``mcap recover``: 0 nothing lost, 3 some lost or a loss that is not
known to be 0 (a cut file), 1 nothing could be read (no message saved, and some
lost or the file cut).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, cast

from mcap.writer import CompressionType, Writer

from hil import __version__
from hil.log.errors import LogExistsError, McapRecordError, NotALogError
from hil.log.formats import MCAP, detect_format
from hil.log.mcap_scan import McapScan, scan_mcap, unit_messages

__all__ = [
    "EXIT_LOST",
    "EXIT_NOTHING",
    "EXIT_OK",
    "OPEN_CHUNK_BASIS",
    "LastMessage",
    "RecoverReport",
    "recover",
]

EXIT_OK = 0
EXIT_NOTHING = 1
EXIT_LOST = 3
#: The open chunk's loss is estimated from this many whole chunks before the cut.
OPEN_CHUNK_BASIS = 5


@dataclass(frozen=True)
class LastMessage:
    """The saved message with the latest log time: where the kept part ends.

    Attributes:
        topic: Its topic.
        log_time_ns: Its log time, ns.
        publish_time_ns: Its publish time, ns.
    """

    topic: str
    log_time_ns: int
    publish_time_ns: int

    def to_json(self) -> dict[str, Any]:
        """Return the message's stamps as a JSON-ready dict."""
        return {
            "topic": self.topic,
            "log_time_ns": self.log_time_ns,
            "publish_time_ns": self.publish_time_ns,
        }


@dataclass(frozen=True)
class RecoverReport:
    """What `recover` saved and lost.

    Attributes:
        saved: Messages written to the output.
        lost: Messages that could not be saved (a lower bound when not ``exact``).
        exact: Whether ``lost`` is exact.
        damaged_chunks: Chunks that did not read.
        truncated: The input ended early.
        status: ``ok``, ``lost`` or ``nothing``.
        data_complete: The input's data end record was read: every message the
            writer wrote precedes it (a cut after it loses none).
        size: The input's size, bytes.
        cut_offset: Where the input's last whole record ends, when it was cut.
        lost_bytes: Bytes after ``cut_offset`` that could not be read (the cut
            record's part), 0 when not cut.
        skipped_bytes: Damaged bytes scanned past (a bad magic, header or record).
        cut_record: The kind of the record the input was cut in (``chunk``,
            ``message``...), ``""`` when cut between records or not cut.
        open_chunk_lost: The input was cut before its data end: the writer's open
            chunk (messages handed to it but not yet written) is lost, how many
            is unknown: estimated (``open_chunk_messages``, ``open_chunk_s``).
        open_chunk_messages: The estimate of the open chunk's messages (in ``lost``).
        open_chunk_s: The estimate of the log time it spanned, s.
        last: The saved message with the latest log time (None: none saved).
    """

    saved: int
    lost: int
    exact: bool
    damaged_chunks: int
    truncated: bool
    status: str
    data_complete: bool = True
    size: int = 0
    cut_offset: int | None = None
    lost_bytes: int = 0
    skipped_bytes: int = 0
    cut_record: str = ""
    open_chunk_lost: bool = False
    open_chunk_messages: int = 0
    open_chunk_s: float = 0.0
    last: LastMessage | None = None

    @property
    def exit_code(self) -> int:
        """The ``mcap recover`` exit code of this outcome."""
        return {"ok": EXIT_OK, "lost": EXIT_LOST, "nothing": EXIT_NOTHING}[self.status]

    def to_json(self) -> dict[str, Any]:
        """Return the report as a JSON-ready dict."""
        return {
            "saved": self.saved,
            "lost": self.lost,
            "exact": self.exact,
            "damaged_chunks": self.damaged_chunks,
            "truncated": self.truncated,
            "status": self.status,
            "exit_code": self.exit_code,
            "data_complete": self.data_complete,
            "size": self.size,
            "cut_offset": self.cut_offset,
            "lost_bytes": self.lost_bytes,
            "skipped_bytes": self.skipped_bytes,
            "cut_record": self.cut_record,
            "open_chunk_lost": self.open_chunk_lost,
            "open_chunk_messages": self.open_chunk_messages,
            "open_chunk_s": round(self.open_chunk_s, 3),
            "last": None if self.last is None else self.last.to_json(),
        }

    def lost_text(self) -> str:
        """``lost`` in words: exact, ``about N``, ``at least N``, or ``an unknown number``.

        ``about``: the open chunk of a cut file is in it, estimated.
        """
        if self.exact:
            return str(self.lost)
        if self.open_chunk_messages:
            return f"about {self.lost}"
        return f"at least {self.lost}" if self.lost else "an unknown number"

    def describe(self, output: str = "") -> str:
        """The report for people: a headline, then what is known of the loss.

        Args:
            output: The file written, named in the headline.
        """
        into = f" into {output}" if output else ""
        lines = [
            f"recovered {self.saved} messages{into}; lost {self.lost_text()}"
            f" ({self.damaged_chunks} damaged chunks"
            f"{', input truncated' if self.truncated else ''})"
        ]
        if self.truncated and self.cut_offset is not None:
            into = (
                f", {self.lost_bytes} bytes into a {self.cut_record} record"
                if self.cut_record
                else ""
            )
            lines.append(
                f"  cut: the input ends at byte {self.size}; its last whole record ends "
                f"at byte {self.cut_offset}{into}"
            )
            if self.open_chunk_lost and self.open_chunk_messages:
                lines.append(
                    f"  lost: about {self.open_chunk_messages} messages, "
                    f"{self.open_chunk_s:.2f} s, the writer held in its open chunk (not yet "
                    "written when it stopped; not recorded: estimated as one chunk like "
                    "the last ones)"
                )
            elif self.open_chunk_lost:
                lines.append(
                    "  lost: the messages the writer held in its open chunk "
                    "(not yet written when it stopped); how many is not recorded"
                )
            else:
                lines.append("  lost: none to the cut (it is after the data end record)")
        if self.skipped_bytes:
            lines.append(f"  skipped {self.skipped_bytes} damaged bytes (see hil info)")
        if self.last is not None:
            last = self.last
            lines.append(
                f"  last message kept: log_time {_seconds(last.log_time_ns)} s, "
                f"publish_time {_seconds(last.publish_time_ns)} s, on {last.topic}"
            )
        return "\n".join(lines)


def _seconds(ns: int) -> str:
    """Nanoseconds as seconds with every digit (``12.375000000``)."""
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _scan(src: Path, file: IO[bytes], fmt: str | None) -> McapScan:
    """Scan with salvage; refuse what is no MCAP and holds no readable MCAP record."""
    scan = scan_mcap(src, file, salvage=True)
    if fmt is None and not scan.units and not scan.damaged and not scan.metadata:
        raise NotALogError(str(src), "no MCAP magic, and no MCAP chunk or metadata record reads")
    return scan


def recover(in_path: str | Path, out_path: str | Path, *, overwrite: bool = False) -> RecoverReport:
    """Copy every readable message of an MCAP file into a new, whole MCAP file.

    Args:
        in_path: The damaged (or whole) MCAP file.
        out_path: The file to write.
        overwrite: Replace an existing output file.

    Returns:
        What was saved and lost.

    Raises:
        NotALogError: The input is not an MCAP file, and no MCAP record reads in it.
        LogExistsError: The output exists and ``overwrite`` is false.
    """
    src, dst = Path(in_path), Path(out_path)
    fmt: str | None = None
    try:
        fmt = detect_format(src)
    except NotALogError:
        # Not an MCAP by its magic: salvage may still find its records.
        if not src.is_file() or src.stat().st_size == 0:
            raise
    if fmt not in (None, MCAP.name):
        raise NotALogError(str(src), "a bag; hil log recover reads MCAP files")
    if dst.exists() and (not overwrite or dst.is_dir()):
        raise LogExistsError(str(dst))
    if dst.exists() and dst.resolve() == src.resolve():
        raise LogExistsError(str(dst))
    with src.open("rb") as file:
        scan = _scan(src, file, fmt)
        unknown = 0
        lost = 0
        for damaged in scan.damaged:
            if damaged.indexed:
                lost += damaged.indexed
            else:
                unknown += 1
        if scan.truncated_messages is None:
            unknown += 1
        else:
            lost += scan.truncated_messages
        saved = 0
        last: LastMessage | None = None
        with dst.open("wb") as out:
            writer = Writer(out, compression=CompressionType.ZSTD)
            writer.start(profile=scan.profile, library=f"hil {__version__} (recovered)")
            schema_ids: dict[int, int] = {}
            for schema in sorted(scan.schemas.values(), key=lambda s: s.id):
                schema_ids[schema.id] = writer.register_schema(
                    schema.name, schema.encoding, schema.data
                )
            channel_ids: dict[int, int] = {}
            for channel in sorted(scan.channels.values(), key=lambda c: c.id):
                channel_ids[channel.id] = writer.register_channel(
                    channel.topic,
                    channel.encoding,
                    schema_ids.get(channel.schema_id, 0),
                    channel.metadata,
                )
            for name, mapping in scan.metadata:
                writer.add_metadata(name, mapping)
            for log_time, create_time, name, media_type, data in scan.attachments:
                writer.add_attachment(create_time, log_time, name, media_type, data)
            for unit in scan.units:
                try:
                    records = list(unit_messages(file, unit))
                except McapRecordError:
                    lost += unit.count
                    continue
                for channel_id, sequence, log_time, publish_time, data in records:
                    if channel_id not in channel_ids:
                        lost += 1  # a message whose channel record did not survive
                        continue
                    writer.add_message(
                        channel_ids[channel_id], log_time, data, publish_time, sequence
                    )
                    saved += 1
                    if last is None or log_time >= last.log_time_ns:
                        topic = scan.channels[channel_id].topic
                        last = LastMessage(topic, log_time, publish_time)
            cast(Any, writer).finish()  # untyped in mcap
    # Cut before the data end: the writer's open chunk went with it, size unrecorded.
    open_chunk_lost = scan.truncated and not scan.data_end
    # Cut inside a chunk: the writer was writing it, with no new chunk open yet.
    estimate = open_chunk_lost and scan.cut_record != "chunk"
    open_messages, open_s = _open_chunk_estimate(scan) if estimate else (0, 0.0)
    exact = unknown == 0 and not open_chunk_lost and not scan.skipped
    if scan.statistics_count is not None:
        # The summary survived: its count is the truth, whatever the damage.
        lost, exact = max(0, scan.statistics_count - saved), True
        open_messages, open_s = 0, 0.0
    else:
        lost += unknown + open_messages
    if saved == 0 and (lost > 0 or scan.truncated or not exact):
        status = "nothing"
    elif lost > 0 or not exact:
        status = "lost"
    else:
        status = "ok"
    cut = scan.cut_offset
    return RecoverReport(
        saved=saved,
        lost=lost,
        exact=exact,
        damaged_chunks=len(scan.damaged),
        truncated=scan.truncated,
        status=status,
        data_complete=scan.data_end,
        size=scan.size,
        cut_offset=cut,
        lost_bytes=0 if cut is None else scan.size - cut,
        skipped_bytes=sum(n for _, n in scan.skipped),
        cut_record=scan.cut_record,
        open_chunk_lost=open_chunk_lost,
        open_chunk_messages=open_messages,
        open_chunk_s=open_s,
        last=last,
    )


def _open_chunk_estimate(scan: McapScan) -> tuple[int, float]:
    """The open chunk a cut file lost: one like the last whole chunks (messages, s).

    A chunk's period is the log time from its first message to the next chunk's
    first (for the last, its own span); the open chunk had its first message after
    the last whole chunk's, and closes at the writer's bound, so at the same pace it
    holds about as many messages over about as long. (0, 0.0) with no whole chunk.
    """
    chunks = sorted((u for u in scan.units if u.chunk and u.count), key=lambda u: u.offset)
    basis = chunks[-OPEN_CHUNK_BASIS - 1 :]
    if not basis:
        return 0, 0.0
    periods = [b.start_ns - a.start_ns for a, b in itertools.pairwise(basis)]
    if not periods:
        periods = [basis[-1].end_ns - basis[-1].start_ns]
    counts = [u.count for u in basis[-OPEN_CHUNK_BASIS:]]
    messages = max(1, round(sum(counts) / len(counts)))
    return messages, max(0.0, sum(periods) / len(periods) / 1e9)
