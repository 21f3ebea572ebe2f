"""`convert`: copy a log between MCAP, ROS 1 ``.bag`` and ROS 2 bag folders.

The output format follows the output path: ``.mcap`` is an MCAP file (written by
`McapWriter`), ``.bag`` a ROS 1 bag (rosbags' writer, LZ4 chunks), anything else a
ROS 2 bag folder (rosbags' writer, version 9, sqlite3 storage unless
``storage="mcap"``). Every readable message is copied with its topic, type and log
time; the publish time and MCAP sequence survive where the output has them (MCAP).
Metadata records become ROS 2 ``custom_data`` entries ``name/key`` and back; ROS 1
bags have nowhere to keep them.

ROS 1 output converts each CDR message with the typestore's ``cdr_to_ros1`` and
writes the ROS 1 type name, definition and MD5 of ROS 1 Noetic for standard types
(``std_msgs/Header`` with its ``seq``), so ROS 1 tools see the types they know.

ROS 2 outputs (MCAP, ROS 2 bags) are what ROS 2 tools read (``ros2 bag play``,
Foxglove, ``mcap-ros2-support``): every type gets a ROS 2 name
(`hil.log.type_names`: ``tf/msg/tfMessage`` is written as ``tf2_msgs/msg/TFMessage``,
an invalid name is mended and the report says so), and every topic the QoS its
input recorded (`hil.log.qos`; MCAP channels carry it as rosbag2 does, in the
``offered_qos_profiles`` channel metadata).
"""

from __future__ import annotations

import functools
import shutil
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from hil.log.errors import LogExistsError, LogWriteError
from hil.log.reader import LogMessage, LogReader, open_log
from hil.log.type_names import TypeNaming, plan_names
from hil.log.writer import McapWriter
from hil.msgs.typestore import get_typestore

__all__ = ["ORIGINAL_TYPE_KEY", "ConvertReport", "convert", "output_format"]

#: MCAP channel metadata: the input's name of a type written under another.
ORIGINAL_TYPE_KEY = "original_type"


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
            name ROS 2 tools may refuse (`hil.log.type_names`).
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


def output_format(path: str | Path, storage: str = "sqlite3") -> str:
    """Return the format `convert` writes to ``path``.

    Args:
        path: The output path.
        storage: The ROS 2 storage for a bag folder: ``sqlite3`` or ``mcap``.

    Returns:
        ``mcap``, ``rosbag1``, ``rosbag2-sqlite3`` or ``rosbag2-mcap``.

    Raises:
        LogWriteError: An unknown storage.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".mcap":
        return "mcap"
    if suffix == ".bag":
        return "rosbag1"
    if storage not in ("sqlite3", "mcap"):
        raise LogWriteError(str(path), f"storage {storage!r}, expected sqlite3 or mcap")
    return f"rosbag2-{storage}"


def convert(
    in_path: str | Path,
    out_path: str | Path,
    *,
    overwrite: bool = False,
    storage: Literal["sqlite3", "mcap"] = "sqlite3",
    strict: bool = False,
    on_progress: Callable[[int], None] | None = None,
) -> ConvertReport:
    """Copy every message of a log into a new log of another (or the same) format.

    Args:
        in_path: Any log `open_log` reads.
        out_path: ``*.mcap``, ``*.bag`` or a ROS 2 bag folder.
        overwrite: Replace an existing output (a file, or a ROS 2 bag folder).
        storage: The storage of a ROS 2 output.
        strict: Stop at the first problem of the input.
        on_progress: Called with the number of messages copied so far, every
            `PROGRESS_EVERY` messages and at the end (a progress bar).

    Returns:
        What was copied.

    Raises:
        LogExistsError: The output exists and ``overwrite`` is false, or it is
            the input, or a folder that is not a ROS 2 bag.
        NotALogError: The input is not a log.
        LogProblemError: Under ``strict``, the input's first problem.
    """
    src, dst = Path(in_path), Path(out_path)
    fmt = output_format(dst, storage)
    exists = dst.exists() or dst.is_symlink()
    if exists and (not overwrite or dst.resolve() == src.resolve()):
        raise LogExistsError(str(dst))
    with open_log(src, strict=strict) as reader:
        _make_room(dst)
        naming = plan_names(_readable(reader)) if fmt != "rosbag1" else None
        try:
            messages = _counted(reader, on_progress)
            if naming is None:
                count = _to_rosbag1(reader, messages, dst)
            elif fmt == "mcap":
                count = _to_mcap(reader, messages, dst, naming)
            else:
                count = _to_rosbag2(reader, messages, dst, storage, naming)
        except BaseException:
            _remove(dst)  # no half-written output left behind
            raise
        problems = tuple(p.describe() for p in reader.problems)
        skipped = sum(p.messages or 0 for p in reader.problems)
        notes = naming.notes if naming is not None else ()
        return ConvertReport(
            reader.format, fmt, count, len(_readable(reader)), skipped, problems, notes
        )


#: Messages between two calls of ``convert``'s ``on_progress``.
PROGRESS_EVERY = 100

#: The input's messages, in the order the writers copy them.
Messages = Callable[[Iterable[str]], Iterator[LogMessage]]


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
        if not (dst / "metadata.yaml").is_file():
            raise LogExistsError(str(dst))  # a folder of something else: never delete it
        shutil.rmtree(dst)
    elif dst.exists() or dst.is_symlink():
        dst.unlink()


def _remove(dst: Path) -> None:
    if dst.is_dir() and not dst.is_symlink():
        shutil.rmtree(dst, ignore_errors=True)
    else:
        dst.unlink(missing_ok=True)


def _readable(reader: LogReader) -> dict[str, str]:
    """Topics whose type the typestore knows (others are counted problems)."""
    store = get_typestore()
    return {t: ty for t, ty in reader.topics.items() if ty in store.fielddefs}


def _to_mcap(reader: LogReader, messages: Messages, dst: Path, naming: TypeNaming) -> int:
    # A conversion, not a recording: chunks by size alone, no fsync (see McapWriter).
    with McapWriter(dst, chunk_log_s=None, chunk_wall_s=None, fsync=False) as writer:
        for name, mapping in reader.metadata.items():
            writer.write_metadata(name, mapping)
        channels = {}
        for topic, typename in sorted(_readable(reader).items()):
            name = naming.name_of(typename)
            extra = {ORIGINAL_TYPE_KEY: typename} if name != typename else None
            channels[topic] = writer.add_channel(
                topic, name, qos=reader.qos.get(topic), metadata=extra
            )
        for message in messages(channels):
            writer.write(
                channels[message.topic],
                message.data,
                log_time_ns=message.log_time_ns,
                publish_time_ns=message.publish_time_ns,
                sequence=message.sequence,
            )
        return writer.message_count


@contextmanager
def _rosbags_errors(dst: Path) -> Iterator[None]:
    from rosbags.rosbag1 import WriterError as Writer1Error
    from rosbags.rosbag2 import WriterError as Writer2Error

    try:
        yield
    except (Writer1Error, Writer2Error) as exc:
        raise LogWriteError(str(dst), str(exc)) from None


@functools.cache
def _ros1_store() -> Any:
    from rosbags.typesys import Stores
    from rosbags.typesys import get_typestore as rosbags_typestore

    return rosbags_typestore(Stores.ROS1_NOETIC)


def _ros1_definition(typename: str) -> tuple[str, str]:
    """Return the ROS 1 message definition and MD5 of a type.

    Standard types use ROS 1 Noetic's definitions; hil's (and the log's own) are
    registered into a Noetic store so that they refer to Noetic's Header.
    """
    from rosbags.interfaces import Nodetype

    store1, ours = _ros1_store(), get_typestore()
    missing: dict[str, Any] = {}

    def collect(name: str) -> None:
        if name in store1.fielddefs or name in missing:
            return
        missing[name] = ours.fielddefs[name]
        for _, desc in ours.fielddefs[name][1]:
            sub = desc[1][0] if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE) else desc
            if sub[0] == Nodetype.NAME:
                collect(sub[1])

    collect(typename)
    if missing:
        store1.register(missing)
    msgdef, md5 = store1.generate_msgdef(typename)
    return str(msgdef), str(md5)


def _to_rosbag1(reader: LogReader, messages: Messages, dst: Path) -> int:
    from rosbags.rosbag1 import Writer

    store = get_typestore()
    count = 0
    with _rosbags_errors(dst):
        writer = Writer(dst)
        writer.set_compression(Writer.CompressionFormat.LZ4)
        with writer:
            conns = {}
            for topic, typename in sorted(_readable(reader).items()):
                msgdef, md5 = _ros1_definition(typename)
                conns[topic] = writer.add_connection(topic, typename, msgdef=msgdef, md5sum=md5)
            for message in messages(conns):
                raw = store.cdr_to_ros1(message.data, message.typename)
                writer.write(conns[message.topic], message.log_time_ns, raw)
                count += 1
    return count


def _to_rosbag2(
    reader: LogReader, messages: Messages, dst: Path, storage: str, naming: TypeNaming
) -> int:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    store = get_typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    count = 0
    with _rosbags_errors(dst):
        writer = Writer(dst, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        for name, mapping in reader.metadata.items():
            for key, value in mapping.items():
                writer.set_custom_data(key if name == "custom_data" else f"{name}/{key}", value)
        with writer:
            conns = {
                topic: writer.add_connection(
                    topic,
                    naming.name_of(typename),
                    typestore=store,
                    offered_qos_profiles=parse_qos(reader.qos.get(topic) or ""),
                )
                for topic, typename in sorted(_readable(reader).items())
            }
            for message in messages(conns):
                writer.write(conns[message.topic], message.log_time_ns, message.data)
                count += 1
    return count
