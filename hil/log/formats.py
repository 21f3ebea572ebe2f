"""The log formats hil reads and writes, one row each: `LOG_FORMATS`.

A row says how a format is known (a file's magic, or a ROS 2 bag folder's
``storage_identifier``: `hil.log.sniff`), which `LogReader` reads it, which
function writes a converted log in it, and which output suffixes choose it. Every
place that asks "which format?" reads the table: `detect_format` (what a path
holds, from its bytes, not its name), `hil.log.reader.open_log` (which reader),
`output_format` and `hil.log.conversion.convert` (which writer), ``hil convert``'s
``--storage`` choices. A new format is a reader, a writer and one row here.

The reader and writer of a row are loaded when first used, so that importing the
table (the CLI does, to build its parser) costs neither mcap nor rosbags.

The rows: ``mcap`` (`MCAP_MAGIC`; `hil.log.mcap_reader`, `hil.log.writer`;
``*.mcap``), ``rosbag1`` (`ROSBAG1_MAGIC`; `hil.log.bag_reader`, `hil.log.bag_writer`;
``*.bag``), ``rosbag2-sqlite3`` and ``rosbag2-mcap`` (a folder whose ``metadata.yaml``
names that storage; `hil.log.bag_reader`, `hil.log.bag_writer`; any other output path,
``--storage`` choosing between them).

A ROS 2 bag folder's ``metadata.yaml`` is written in the version `ROSBAG2_VERSIONS`
gives for the ROS 2 distribution asked for (``hil convert --ros-distro``): the
default, version 8 with each topic's QoS as a YAML string of integer policies, is
read by both Humble's and Jazzy's rosbag2; Jazzy's own version 9 (the QoS as a
YAML list of named policies) is refused by Humble's reader (docs/decisions.md).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from hil.log.errors import LogWriteError, NotALogError
from hil.log.sniff import (
    MCAP_MAGIC,
    METADATA_FILE,
    ROSBAG1_MAGIC,
    SQLITE_MAGIC,
    log_root,
    read_head,
    storage_identifier,
)

if TYPE_CHECKING:
    from hil.log.reader_base import LogReader, Messages
    from hil.log.type_names import TypeNaming

__all__ = [
    "DEFAULT_ROS_DISTRO",
    "DEFAULT_STORAGE",
    "FORMATS",
    "LOG_FORMATS",
    "MCAP",
    "ROS1_COMPRESSIONS",
    "ROSBAG1",
    "ROSBAG2_MCAP",
    "ROSBAG2_SQLITE3",
    "ROSBAG2_VERSIONS",
    "ROS_DISTROS",
    "STORAGES",
    "LogFormat",
    "LogWriter",
    "bad_compression",
    "by_name",
    "detect_format",
    "output_format",
]


#: The rosbag2 ``metadata.yaml`` version written for each ROS 2 distribution: 8 is
#: the newest that Humble's reader parses (it reads ``offered_qos_profiles`` as a
#: string) and Jazzy's reads it too; 9 is Jazzy's own (a YAML list).
ROSBAG2_VERSIONS: dict[str, int] = {"humble": 8, "jazzy": 9}

#: ``hil convert --ros-distro``'s choices.
ROS_DISTROS: tuple[str, ...] = tuple(ROSBAG2_VERSIONS)

#: The distribution written for when none is asked: the file both read.
DEFAULT_ROS_DISTRO = "humble"


class LogWriter(Protocol):
    """Writes every readable message of an open log to ``dst``; returns how many."""

    def __call__(
        self,
        reader: LogReader,
        messages: Messages,
        dst: Path,
        naming: TypeNaming | None,
        *,
        compression: str | None = None,
    ) -> int:
        """Write the log; ``naming`` gives each type its ROS 2 name (None: kept).

        ``compression`` is one of the format's `LogFormat.compressions`; None is
        its default.
        """
        ...


@dataclass(frozen=True)
class LogFormat:
    """One log format.

    Attributes:
        name: Its name, the value of `LogReader.format`.
        reader: Loads the `LogReader` class that reads it.
        writer: Loads the `LogWriter` that writes a converted log in it for a ROS 2
            distribution (one of `ROS_DISTROS`; only a ROS 2 bag folder's differs).
        magic: A file format's first bytes ("" for a folder).
        storage: A ROS 2 bag folder's ``storage_identifier`` ("" for a file).
        suffixes: The output suffixes that choose it (none for a folder: any path).
        ros2: Whether what it holds is read by ROS 2 tools, so that a conversion
            gives every type its ROS 2 name (`hil.log.type_names`).
        compressions: The compressions a conversion may choose (``hil convert
            --compression``), the default first; none: the writer's own.
    """

    name: str
    reader: Callable[[], type[LogReader]]
    writer: Callable[[str], LogWriter]
    magic: bytes = b""
    storage: str = ""
    suffixes: tuple[str, ...] = ()
    ros2: bool = True
    compressions: tuple[str, ...] = ()

    @property
    def folder(self) -> bool:
        """Whether a log of this format is a folder (a ROS 2 bag)."""
        return bool(self.storage)

    def open(self, path: Path, *, strict: bool, validate: bool) -> LogReader:
        """Open ``path`` with the format's reader (see `hil.log.reader.open_log`)."""
        return self.reader()(path, strict=strict, validate=validate)

    def write(
        self,
        reader: LogReader,
        messages: Messages,
        dst: Path,
        naming: TypeNaming | None,
        compression: str | None = None,
        *,
        ros_distro: str = "",
    ) -> int:
        """Write a converted log with the format's writer; return the messages written.

        ``ros_distro`` (one of `ROS_DISTROS`; "" the default) picks a ROS 2 bag
        folder's metadata version; files ignore it.

        Raises:
            LogWriteError: A ``compression`` not among `compressions`.
        """
        if compression is not None and compression not in self.compressions:
            raise LogWriteError(str(dst), bad_compression(self, compression))
        write = self.writer(ros_distro or DEFAULT_ROS_DISTRO)
        return write(reader, messages, dst, naming, compression=compression)


def bad_compression(fmt: LogFormat, compression: str) -> str:
    """Why ``compression`` is refused for a ``fmt`` output, in words."""
    if not fmt.compressions:
        return f"compression {compression!r}: only a ROS 1 .bag output takes a compression"
    return f"compression {compression!r}, expected one of {', '.join(fmt.compressions)}"


# The loaders: the backends import mcap or rosbags, which the table must not.


def _mcap_reader() -> type[LogReader]:
    from hil.log.mcap_reader import McapReader

    return McapReader


def _rosbag1_reader() -> type[LogReader]:
    from hil.log.bag_reader import Rosbag1Reader

    return Rosbag1Reader


def _rosbag2_reader() -> type[LogReader]:
    from hil.log.bag_reader import Rosbag2Reader

    return Rosbag2Reader


def _mcap_writer(_ros_distro: str) -> LogWriter:  # a file: no metadata version
    from hil.log.writer import write_mcap

    return write_mcap


def _rosbag1_writer(_ros_distro: str) -> LogWriter:  # ROS 1: no distro to pick
    from hil.log.bag_writer import write_rosbag1

    return write_rosbag1


def _rosbag2_writer(storage: str, ros_distro: str) -> LogWriter:
    from hil.log.bag_writer import write_rosbag2

    version = ROSBAG2_VERSIONS[ros_distro]
    return functools.partial(write_rosbag2, storage=storage, version=version)


#: A ROS 1 bag's chunk compressions (``hil convert --compression``), the default first:
#: LZ4 frames as roslz4 reads them, bz2, or none.
ROS1_COMPRESSIONS = ("lz4", "bz2", "none")

MCAP = LogFormat("mcap", _mcap_reader, _mcap_writer, magic=MCAP_MAGIC, suffixes=(".mcap",))
ROSBAG1 = LogFormat(
    "rosbag1",
    _rosbag1_reader,
    _rosbag1_writer,
    magic=ROSBAG1_MAGIC,
    suffixes=(".bag",),
    ros2=False,
    compressions=ROS1_COMPRESSIONS,
)
ROSBAG2_SQLITE3 = LogFormat(
    "rosbag2-sqlite3",
    _rosbag2_reader,
    functools.partial(_rosbag2_writer, "sqlite3"),
    storage="sqlite3",
)
ROSBAG2_MCAP = LogFormat(
    "rosbag2-mcap", _rosbag2_reader, functools.partial(_rosbag2_writer, "mcap"), storage="mcap"
)

#: Every format, in the order `FORMATS` lists them.
LOG_FORMATS: tuple[LogFormat, ...] = (MCAP, ROSBAG1, ROSBAG2_SQLITE3, ROSBAG2_MCAP)

#: The values of `LogReader.format`.
FORMATS: tuple[str, ...] = tuple(f.name for f in LOG_FORMATS)

#: The storages of a ROS 2 bag folder (``hil convert --storage``).
STORAGES: tuple[str, ...] = tuple(f.storage for f in LOG_FORMATS if f.folder)

#: The storage of a ROS 2 bag output when none is asked for.
DEFAULT_STORAGE = ROSBAG2_SQLITE3.storage


def by_name(name: str) -> LogFormat:
    """The row of a format named in `FORMATS`.

    Raises:
        KeyError: No format has that name.
    """
    for fmt in LOG_FORMATS:
        if fmt.name == name:
            return fmt
    raise KeyError(name)


def detect_format(path: str | Path) -> str:
    """Return which of `FORMATS` the path holds, from its bytes, not its name.

    Args:
        path: An MCAP file, a ``.bag`` file or a ROS 2 bag folder (or its
            ``metadata.yaml``).

    Returns:
        The format.

    Raises:
        NotALogError: It is none of them (missing, empty, text, ...).
    """
    p = log_root(path)
    if p.is_dir():
        meta = p / METADATA_FILE
        if not meta.is_file():
            raise NotALogError(str(path), f"a folder without {METADATA_FILE}")
        storage = storage_identifier(meta.read_text(encoding="utf-8", errors="replace"))
        for fmt in LOG_FORMATS:
            if fmt.folder and fmt.storage == storage:
                return fmt.name
        raise NotALogError(str(path), f"a ROS 2 bag with storage {storage!r}")
    if not p.exists():
        raise NotALogError(str(path), "no such file or folder")
    head = read_head(p)
    if not head:
        raise NotALogError(str(path), "an empty file")
    for fmt in LOG_FORMATS:
        if fmt.magic and head.startswith(fmt.magic):
            return fmt.name
    raise NotALogError(str(path), _what_else(head))


def _what_else(head: bytes) -> str:
    """What a file that is no log holds, for the error."""
    if head.startswith(SQLITE_MAGIC):
        return "an SQLite file; open the ROS 2 bag folder that holds it instead"
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        return f"{len(head)} bytes, too short for the MCAP magic"
    try:
        head.decode("ascii")
    except UnicodeDecodeError:
        return f"unknown bytes {head[:8].hex(' ')}"
    return "a text file"


def output_format(path: str | Path, storage: str = DEFAULT_STORAGE) -> str:
    """Return the format `hil.log.conversion.convert` writes to ``path``.

    The suffix chooses a file format (``.mcap``, ``.bag``); any other path is a
    ROS 2 bag folder of the given storage.

    Args:
        path: The output path.
        storage: The ROS 2 storage for a bag folder: one of `STORAGES`.

    Returns:
        ``mcap``, ``rosbag1``, ``rosbag2-sqlite3`` or ``rosbag2-mcap``.

    Raises:
        LogWriteError: An unknown storage.
    """
    suffix = Path(path).suffix.lower()
    for fmt in LOG_FORMATS:
        if suffix in fmt.suffixes:
            return fmt.name
    for fmt in LOG_FORMATS:
        if fmt.folder and fmt.storage == storage:
            return fmt.name
    raise LogWriteError(str(path), f"storage {storage!r}, expected {' or '.join(STORAGES)}")
