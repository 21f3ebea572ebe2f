"""`recover`: salvage a truncated or damaged MCAP file into a whole one.

Saved: every message of every whole chunk whose CRC matches and that
decompresses, every readable message record outside chunks, with the schemas,
channels (as they were: any encoding), metadata and attachments that read. A
channel whose schema record was lost (it sat in a damaged chunk and the summary
did not survive) keeps its messages, with no schema (id 0); a message whose
channel record was lost cannot be placed and counts as lost. The
output is a fresh chunked, zstd-compressed MCAP with its summary.

Lost, estimated per damage:

* a damaged chunk (bad CRC, does not decompress): the entries of the message
  index records that follow it in the file, when they survive; else unknown;
* the record the file was cut in: 1 for a message record, unknown for a chunk,
  0 for anything else (a cut summary loses no message);
* when the file's statistics record survived, its message count minus the saved
  ones instead (exact).

An unknown loss counts as 1 in `RecoverReport.lost` (a lower bound) and makes
``exact`` false. Exit codes follow ``mcap recover``: 0 nothing lost, 3 some
lost, 1 nothing could be read (no message saved, and some lost or the file cut).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from mcap.writer import CompressionType, Writer

from hil import __version__
from hil.log.errors import LogExistsError, McapRecordError, NotALogError
from hil.log.mcap_scan import scan_mcap, unit_messages
from hil.log.sniff import detect_format

__all__ = ["EXIT_LOST", "EXIT_NOTHING", "EXIT_OK", "RecoverReport", "recover"]

EXIT_OK = 0
EXIT_NOTHING = 1
EXIT_LOST = 3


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
        exit_code: 0, 3 or 1.
    """

    saved: int
    lost: int
    exact: bool
    damaged_chunks: int
    truncated: bool
    status: str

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
        }


def recover(in_path: str | Path, out_path: str | Path, *, overwrite: bool = False) -> RecoverReport:
    """Copy every readable message of an MCAP file into a new, whole MCAP file.

    Args:
        in_path: The damaged (or whole) MCAP file.
        out_path: The file to write.
        overwrite: Replace an existing output file.

    Returns:
        What was saved and lost.

    Raises:
        NotALogError: The input is not an MCAP file.
        LogExistsError: The output exists and ``overwrite`` is false.
    """
    src, dst = Path(in_path), Path(out_path)
    if detect_format(src) != "mcap":
        raise NotALogError(str(src), "a bag; hil log recover reads MCAP files")
    if dst.exists() and (not overwrite or dst.is_dir()):
        raise LogExistsError(str(dst))
    if dst.exists() and dst.resolve() == src.resolve():
        raise LogExistsError(str(dst))
    with src.open("rb") as file:
        scan = scan_mcap(src, file)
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
            cast(Any, writer).finish()  # untyped in mcap
    exact = unknown == 0
    if scan.statistics_count is not None:
        # The summary survived: its count is the truth, whatever the damage.
        lost, exact = max(0, scan.statistics_count - saved), True
    else:
        lost += unknown
    if saved == 0 and (lost > 0 or scan.truncated):
        status = "nothing"
    elif lost > 0:
        status = "lost"
    else:
        status = "ok"
    return RecoverReport(saved, lost, exact, len(scan.damaged), scan.truncated, status)
