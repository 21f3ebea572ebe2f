"""The bag writers of `hil.log.conversion.convert`: ROS 1 ``.bag`` files and ROS 2 folders.

Both write through `rosbags`, the pair of `hil.log.bag_reader`. A ROS 1 bag gets
chunks that ROS 1 reads (LZ4 frames as roslz4 writes them, bz2 or none) and each
CDR message converted with the typestore's ``cdr_to_ros1``, under the ROS 1 type
name, MD5 and full definition text (comments and all: `hil.msgs.ros1`, so that
``rosbag check`` needs no migration) of ROS 1 Noetic for standard types
(``std_msgs/Header`` with its ``seq``, which the writer fills) and a field log's
own (`connection_definition`), top-level header stamps on the log's clock (nested
``time`` fields, the foxglove annotations' ``timestamp``, keep stream time:
docs/decisions.md). A ROS 2 bag (sqlite3 or mcap storage) gets a ``metadata.yaml`` of
version 8 by default, which Humble's and Jazzy's rosbag2 both read (the QoS a YAML
string of integer policies, in the metadata, the ``.db3``'s topics and the MCAP
channels alike), or Jazzy's own version 9 (`hil.log.formats.ROSBAG2_VERSIONS`),
every type under its ROS 2 name (`hil.log.type_names`), every topic the QoS its
input recorded (`hil.log.qos`), and the input's metadata as ``custom_data`` entries ``name/key``.
ROS 1 bags have nowhere to keep metadata.
"""

from __future__ import annotations

import functools
import struct
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rosbags.interfaces import Nodetype

from hil.log.errors import LogWriteError
from hil.log.reader_base import LogReader, Messages, readable_topics
from hil.msgs.ros1 import SEPARATOR, full_text
from hil.msgs.typestore import get_typestore

if TYPE_CHECKING:
    from hil.log.type_names import TypeNaming

__all__ = [
    "STAMP_OFFSET_FIELD",
    "STREAM_STAMPS",
    "connection_definition",
    "definition_notes",
    "first_stamp_offset",
    "stamp_offset",
    "write_rosbag1",
    "write_rosbag2",
]

#: The bag header field that keeps what the writer added to the header stamps, ns.
STAMP_OFFSET_FIELD = "hil_stamp_offset_ns"
#: The ``hil`` metadata's ``stamp_clock`` of a live recording whose header stamps
#: count stream time from 0 (``hil up --record``): `stamp_offset` moves them.
STREAM_STAMPS = "stream"
#: Where the bag header record starts: after ``#ROSBAG V2.0\n``.
_BAG_HEADER_AT = 13
_U32 = struct.Struct("<I")
#: A ROS 1 Header's first bytes: seq, stamp seconds, stamp nanoseconds.
_HEADER = struct.Struct("<III")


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


def _ros1_definition(typename: str) -> tuple[str, str, list[str]]:
    """Return the ROS 1 message definition (full text) and MD5 of a type.

    Standard types use ROS 1 Noetic's definitions; hil's (and the log's own) are
    registered into a Noetic store so that they refer to Noetic's Header. The MD5
    is rosbags' (Noetic's); the text is `hil.msgs.ros1.full_text`, comments and
    all, with rosbags' text for a type hil ships no ``.msg`` for.

    Returns:
        The text, the MD5 and the types (``pkg/Name``) whose text is rosbags'
        (without comments: ``rosbag check`` calls such a text a migration).
    """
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
    _, md5 = store1.generate_msgdef(typename)
    fallback = _own_fallback(store1, typename)
    stripped: list[str] = []

    def own(name: str) -> str:
        stripped.append(name)
        return str(fallback(name))

    return full_text(typename, own), str(md5), stripped


def connection_definition(reader: LogReader, topic: str, typename: str) -> tuple[str, str, str]:
    """The ``message_definition`` and MD5 a topic's connection gets, and a note or "".

    The input's own ROS 1 text (`LogReader.ros1_definitions`: a ROS 1 bag's, or an
    MCAP's that a conversion of one kept) is written where its MD5 is the type's,
    so a field log's types (``dji_sdk/Gimbal``, ``mavros_msgs/*``) keep the text
    ``rosbag check`` compares with; else hil's (`_ros1_definition`). Where that
    text is rosbags' comment-less one (the input carried only a ROS 2 definition),
    the note says so: ``rosbag check`` will report a migration for the type.
    """
    text, md5, stripped = _ros1_definition(typename)
    recorded = reader.ros1_definitions.get(topic)
    if recorded is not None and recorded[1] == md5:
        return recorded[0], md5, ""
    note = ""
    if recorded is not None:
        note = (
            f"{topic}: the input's ROS 1 definition of {typename} (MD5 {recorded[1]}) is not"
            f" hil's ({md5}); the bag has hil's"
        )
    elif stripped:
        note = (
            f"{topic}: the input carries no ROS 1 definition of {', '.join(stripped)}"
            " (only ROS 2's); the bag's is without comments, which `rosbag check`"
            " reports as a migration"
        )
    return text, md5, note


def definition_notes(reader: LogReader) -> tuple[str, ...]:
    """The notes of `connection_definition` for every readable topic of ``reader``."""
    notes = (connection_definition(reader, t, n)[2] for t, n in readable_topics(reader).items())
    return tuple(sorted(n for n in notes if n))


def _own_fallback(store1: Any, typename: str) -> Any:
    """The own text of a type hil ships no ``.msg`` for, from rosbags' definition."""

    def own(name: str) -> str:
        text, _ = store1.generate_msgdef(name.replace("/", "/msg/", 1))
        return str(text).split(f"\n{SEPARATOR}\n")[0]

    return own


def _header_first(store1: Any, typename: str) -> bool:
    """Whether the type's first field is a ``std_msgs/Header`` (seq and stamp at 0..12)."""
    fields = store1.fielddefs[typename][1]
    return bool(fields) and fields[0][1] == (Nodetype.NAME, "std_msgs/msg/Header")


def stamp_offset(reader: LogReader) -> int:
    """What to add to a log's header stamps to put them on its log clock, ns.

    hil's recordings stamp stream time (from 0) and log it at ``start_time_ns`` on
    (the ``hil`` metadata record); a live recording of stream-time stamps (``hil up
    --record``: ``stamp_clock`` ``stream`` in that record, the world's start known
    to no recorder) is moved by its first stamped message's log time less its stamp
    (`first_stamp_offset`); a ROS 1 bag hil wrote keeps the offset it removed on
    reading (`hil.log.bag_reader.Rosbag1Reader.stamp_offset_ns`); other logs are on
    their clock already (0).
    """
    meta = reader.metadata.get("hil", {})
    recorded = meta.get("start_time_ns", "")
    if recorded.isdigit():
        return int(recorded)
    if meta.get("stamp_clock") == STREAM_STAMPS:
        return first_stamp_offset(reader)
    return int(getattr(reader, "stamp_offset_ns", 0))


def first_stamp_offset(reader: LogReader) -> int:
    """The log time less the header stamp of the log's first message with a Header, ns.

    In a live recording that is the first message's latency after the stream's
    clock (milliseconds); 0 in a log with no stamped message.
    """
    from hil.msgs.cdr import stamp_ns

    for message in reader.messages():
        head = getattr(message.decode(), "header", None)
        if getattr(head, "__msgtype__", "") == "std_msgs/msg/Header":
            return max(0, message.log_time_ns - stamp_ns(head))
    return 0


def _compressor(compression: str) -> Any:
    """The chunk compressor rosbags' writer is given, or None (its own: bz2, none)."""
    if compression != "lz4":
        return None
    import lz4.frame  # type: ignore[import-untyped]

    def roslz4(data: bytes) -> bytes:
        # roslz4 reads only independent blocks, no content size and a content
        # checksum; lz4's defaults (linked blocks, stored size, no checksum) fail
        # in ROS 1 as "ROSLZ4_DATA_ERROR: malformed data to decompress".
        out = lz4.frame.compress(data, block_linked=False, content_checksum=True, store_size=False)
        return bytes(out)

    return roslz4


def _patch_header(raw: bytes, seq: int, offset: int) -> bytes:
    """A ROS 1 message whose first field is a Header, with ``seq`` and its stamp moved."""
    _, sec, nsec = _HEADER.unpack_from(raw)
    stamp = sec * 1_000_000_000 + nsec + offset
    return _HEADER.pack(seq & 0xFFFFFFFF, *divmod(stamp, 1_000_000_000)) + raw[_HEADER.size :]


def write_rosbag1(
    reader: LogReader,
    messages: Messages,
    dst: Path,
    naming: TypeNaming | None = None,
    *,
    compression: str | None = None,
) -> int:
    """Write a ROS 1 bag of every readable message; ROS 1 keeps the input's type names.

    Each connection carries the type's full text as ROS 1 writes it: the input's
    own, else `hil.msgs.ros1`'s (`connection_definition`), and Noetic's MD5. A
    message whose first field is a Header gets ``header.seq``
    (its input's sequence number, else one more than the topic's last) and its
    stamp on the log's clock (`stamp_offset`, kept in the bag header as
    `STAMP_OFFSET_FIELD` so that hil reads the stamps back as they were).

    Args:
        reader: The open input.
        messages: Its messages, by topic.
        dst: The ``.bag`` file to create.
        naming: Unused: ROS 1 names are the input's.
        compression: ``lz4`` (None: the default), ``bz2`` or ``none``.

    Returns:
        The messages written.

    Raises:
        LogWriteError: rosbags refused the output, or an unknown compression.
    """
    from rosbags.rosbag1 import Writer

    # `hil.log.formats.ROS1_COMPRESSIONS`, named here: the table imports this module.
    compression = compression or "lz4"
    if compression not in ("lz4", "bz2", "none"):
        raise LogWriteError(str(dst), f"compression {compression!r}, expected lz4, bz2 or none")
    store, store1 = get_typestore(), _ros1_store()
    offset = stamp_offset(reader)
    count = 0
    with _rosbags_errors(dst):
        writer = Writer(dst)
        if compression != "none":
            writer.set_compression(Writer.CompressionFormat[compression.upper()])
        if (roslz4 := _compressor(compression)) is not None:
            writer.compressor = roslz4
        with writer:
            conns: dict[str, Any] = {}
            headed: set[str] = set()
            seqs: dict[str, int] = {}
            for topic, typename in sorted(readable_topics(reader).items()):
                msgdef, md5, _ = connection_definition(reader, topic, typename)
                conns[topic] = writer.add_connection(topic, typename, msgdef=msgdef, md5sum=md5)
                if _header_first(store1, typename):
                    headed.add(topic)
            for message in messages(conns):
                raw = bytes(store.cdr_to_ros1(message.data, message.typename))
                if message.topic in headed:
                    seq = message.sequence or seqs.get(message.topic, 0) + 1
                    seqs[message.topic] = seq
                    raw = _patch_header(raw, seq, offset)
                writer.write(conns[message.topic], message.log_time_ns, raw)
                count += 1
    if offset:
        _add_bag_header_field(dst, STAMP_OFFSET_FIELD, str(offset))
    return count


def _add_bag_header_field(path: Path, name: str, value: str) -> None:
    """Add a field to a closed bag's header record, inside its padding.

    The bag header record is padded to 4096 bytes so that it can be rewritten in
    place; ROS 1's readers (and rosbags) skip fields they do not know.
    """
    field = name.encode() + b"=" + value.encode()
    with path.open("r+b") as f:
        f.seek(_BAG_HEADER_AT)
        (size,) = _U32.unpack(f.read(4))
        header = f.read(size)
        (pad,) = _U32.unpack(f.read(4))
        grown = header + _U32.pack(len(field)) + field
        if len(grown) - size > pad:
            raise LogWriteError(str(path), "no room in the bag header for the stamp offset")
        f.seek(_BAG_HEADER_AT)
        pad -= len(grown) - size
        f.write(_U32.pack(len(grown)) + grown + _U32.pack(pad) + b" " * pad)


def write_rosbag2(
    reader: LogReader,
    messages: Messages,
    dst: Path,
    naming: TypeNaming | None = None,
    *,
    storage: str,
    compression: str | None = None,
    version: int = 8,
) -> int:
    """Write a ROS 2 bag folder of every readable message.

    Args:
        reader: The open input.
        messages: Its messages, by topic.
        dst: The folder to create.
        naming: The ROS 2 name of each input type; None keeps the input's.
        storage: ``sqlite3`` or ``mcap``.
        compression: Must be None (ROS 2 bags are written uncompressed).
        version: The ``metadata.yaml`` version, 8 (Humble and Jazzy) or 9 (Jazzy).

    Returns:
        The messages written.

    Raises:
        LogWriteError: rosbags refused the output, or a compression was given.
    """
    if compression is not None:
        raise LogWriteError(str(dst), f"compression {compression!r}: ROS 2 bags take none")
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    store = get_typestore()
    plugin = StoragePlugin[storage.upper()]  # rosbags names its plugins as the metadata does
    name_of = naming.name_of if naming is not None else str
    count = 0
    with _rosbags_errors(dst):
        writer = Writer(dst, version=8 if version == 8 else 9, storage_plugin=plugin)
        for name, mapping in reader.metadata.items():
            for key, value in mapping.items():
                writer.set_custom_data(key if name == "custom_data" else f"{name}/{key}", value)
        with writer:
            conns = {
                topic: writer.add_connection(
                    topic,
                    name_of(typename),
                    typestore=store,
                    offered_qos_profiles=parse_qos(reader.qos.get(topic) or ""),
                )
                for topic, typename in sorted(readable_topics(reader).items())
            }
            for message in messages(conns):
                writer.write(conns[message.topic], message.log_time_ns, message.data)
                count += 1
    return count
