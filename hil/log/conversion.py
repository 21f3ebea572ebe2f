"""`convert`: copy a log between MCAP, ROS 1 ``.bag`` and ROS 2 bag folders.

The output format follows the output path (`hil.log.formats.output_format`):
``.mcap`` is an MCAP file, ``.bag`` a ROS 1 bag, anything else a ROS 2 bag folder
(sqlite3 storage unless ``storage="mcap"``); the format's row names its writer
(`hil.log.writer.write_mcap`, `hil.log.bag_writer`). Every readable message is
copied with its topic, type and log time; the publish time and MCAP sequence
survive where the output has them (MCAP). Metadata records become ROS 2
``custom_data`` entries ``name/key`` and back; ROS 1 bags have nowhere to keep them.

ROS 1 output converts each CDR message with the typestore's ``cdr_to_ros1`` and
writes the ROS 1 type name, full definition and MD5 of ROS 1 Noetic for standard
types (``std_msgs/Header`` with its ``seq``), header stamps on the log's clock, in
chunks ROS 1 reads (``compression``: LZ4 as roslz4 writes it, bz2 or none), so
ROS 1's tools read every message (`hil.log.bag_writer.write_rosbag1`).

ROS 2 outputs (MCAP, ROS 2 bags) are what ROS 2 tools read (``ros2 bag play``,
Foxglove, ``mcap-ros2-support``): every type gets a ROS 2 name
(`hil.log.type_names`: ``tf/msg/tfMessage`` is written as ``tf2_msgs/msg/TFMessage``,
an invalid name is mended and the report says so), and every topic the QoS its
input recorded (`hil.log.qos`; MCAP channels carry it as rosbag2 does, in the
``offered_qos_profiles`` channel metadata).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.log.errors import LogExistsError, LogWriteError
from hil.log.formats import (
    DEFAULT_ROS_DISTRO,
    DEFAULT_STORAGE,
    ROS_DISTROS,
    bad_compression,
    by_name,
    output_format,
)
from hil.log.reader import open_log
from hil.log.reader_base import LogMessage, LogReader, Messages, readable_topics
from hil.log.sniff import METADATA_FILE
from hil.log.type_names import plan_names

__all__ = ["ConvertReport", "convert"]


@dataclass(frozen=True)
class ConvertReport:
    """What `convert` copied.

    Attributes:
        in_format: The input's format.
        out_format: The output's format.
        messages: Messages written.
        topics: Topics written.
        skipped: Messages of the input that could not be read (see ``problems``).
        problems: One line per problem of the input.
        notes: One line per type written under another name, or kept under a
            name ROS 2 tools may refuse (`hil.log.type_names`); for a ROS 1 bag,
            per topic whose definition ``rosbag check`` will call a migration
            (`hil.log.bag_writer.connection_definition`).
    """

    in_format: str
    out_format: str
    messages: int
    topics: int
    skipped: int
    problems: tuple[str, ...]
    notes: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """Return the report as a JSON-ready dict."""
        return {
            "in_format": self.in_format,
            "out_format": self.out_format,
            "messages": self.messages,
            "topics": self.topics,
            "skipped": self.skipped,
            "problems": list(self.problems),
            "notes": list(self.notes),
        }


def convert(
    in_path: str | Path,
    out_path: str | Path,
    *,
    overwrite: bool = False,
    storage: str = DEFAULT_STORAGE,
    ros_distro: str = DEFAULT_ROS_DISTRO,
    strict: bool = False,
    on_progress: Callable[[int], None] | None = None,
    compression: str | None = None,
) -> ConvertReport:
    """Copy every message of a log into a new log of another (or the same) format.

    Args:
        in_path: Any log `open_log` reads.
        out_path: ``*.mcap``, ``*.bag`` or a ROS 2 bag folder.
        overwrite: Replace an existing output (a file, or a ROS 2 bag folder).
        storage: The storage of a ROS 2 output (`hil.log.formats.STORAGES`).
        ros_distro: The ROS 2 distribution whose rosbag2 must read a ROS 2 bag
            output (`hil.log.formats.ROS_DISTROS`; the default: Humble and Jazzy).
        strict: Stop at the first problem of the input.
        on_progress: Called with the number of messages copied so far, every
            `PROGRESS_EVERY` messages and at the end (a progress bar).
        compression: A ROS 1 bag's chunks (`hil.log.formats.ROS1_COMPRESSIONS`);
            None: the format's default (LZ4 for a bag).

    Returns:
        What was copied.

    Raises:
        LogExistsError: The output exists and ``overwrite`` is false, or it is
            the input, or a folder that is not a ROS 2 bag.
        NotALogError: The input is not a log.
        LogProblemError: Under ``strict``, the input's first problem.
        LogWriteError: An unknown ``storage`` or ``ros_distro`` for a ROS 2 output,
            or a ``compression`` the output does not take.
    """
    src, dst = Path(in_path), Path(out_path)
    fmt = by_name(output_format(dst, storage))
    if compression is not None and compression not in fmt.compressions:
        raise LogWriteError(str(dst), bad_compression(fmt, compression))
    if ros_distro not in ROS_DISTROS:
        raise LogWriteError(
            str(dst), f"ROS distro {ros_distro!r}, expected {' or '.join(ROS_DISTROS)}"
        )
    exists = dst.exists() or dst.is_symlink()
    if exists and (not overwrite or dst.resolve() == src.resolve()):
        raise LogExistsError(str(dst))
    with open_log(src, strict=strict) as reader:
        _make_room(dst)
        naming = plan_names(readable_topics(reader)) if fmt.ros2 else None
        try:
            count = fmt.write(
                reader,
                _counted(reader, on_progress),
                dst,
                naming,
                compression,
                ros_distro=ros_distro,
            )
        except BaseException:
            _remove(dst)  # no half-written output left behind
            raise
        problems = tuple(p.describe() for p in reader.problems)
        skipped = sum(p.messages or 0 for p in reader.problems)
        notes = naming.notes if naming is not None else ()
        if not fmt.ros2:  # a ROS 1 bag: the definitions rosbag check will not accept
            from hil.log.bag_writer import definition_notes

            notes += definition_notes(reader)
        return ConvertReport(
            reader.format, fmt.name, count, len(readable_topics(reader)), skipped, problems, notes
        )


#: Messages between two calls of ``convert``'s ``on_progress``.
PROGRESS_EVERY = 100


def _counted(reader: LogReader, on_progress: Callable[[int], None] | None) -> Messages:
    """``reader.messages``, reporting how many have gone by (when asked to)."""

    def messages(topics: Iterable[str]) -> Iterator[LogMessage]:
        n = 0
        for n, message in enumerate(reader.messages(list(topics)), 1):
            yield message
            if on_progress is not None and n % PROGRESS_EVERY == 0:
                on_progress(n)
        if on_progress is not None:
            on_progress(n)

    return messages


def _make_room(dst: Path) -> None:
    if dst.is_dir() and not dst.is_symlink():
        if not (dst / METADATA_FILE).is_file():
            raise LogExistsError(str(dst))  # a folder of something else: never delete it
        shutil.rmtree(dst)
    elif dst.exists() or dst.is_symlink():
        dst.unlink()


def _remove(dst: Path) -> None:
    if dst.is_dir() and not dst.is_symlink():
        shutil.rmtree(dst, ignore_errors=True)
    else:
        dst.unlink(missing_ok=True)
