"""The bag writers of `hil.log.conversion.convert`: ROS 1 ``.bag`` files and ROS 2 folders.

Both write through `rosbags`, the pair of `hil.log.bag_reader`. A ROS 1 bag gets
LZ4 chunks and each CDR message converted with the typestore's ``cdr_to_ros1``,
under the ROS 1 type name, definition and MD5 of ROS 1 Noetic for standard types
(``std_msgs/Header`` with its ``seq``), so ROS 1 tools see the types they know. A
ROS 2 bag (sqlite3 or mcap storage) gets a ``metadata.yaml`` of version 8 by default,
which Humble's and Jazzy's rosbag2 both read (the QoS a YAML string of integer
policies, in the metadata, the ``.db3``'s topics and the MCAP channels alike), or
Jazzy's own version 9 (`hil.log.formats.ROSBAG2_VERSIONS`), every type under its ROS 2
name (`hil.log.type_names`), every topic the QoS its input recorded
(`hil.log.qos`), and the input's metadata as ``custom_data`` entries ``name/key``.
ROS 1 bags have nowhere to keep metadata.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.log.errors import LogWriteError
from hil.log.reader_base import LogReader, Messages, readable_topics
from hil.msgs.typestore import get_typestore

if TYPE_CHECKING:
    from hil.log.type_names import TypeNaming

__all__ = ["write_rosbag1", "write_rosbag2"]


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


def write_rosbag1(
    reader: LogReader, messages: Messages, dst: Path, naming: TypeNaming | None = None
) -> int:
    """Write a ROS 1 bag of every readable message; ROS 1 keeps the input's type names.

    Args:
        reader: The open input.
        messages: Its messages, by topic.
        dst: The ``.bag`` file to create.
        naming: Unused: ROS 1 names are the input's.

    Returns:
        The messages written.

    Raises:
        LogWriteError: rosbags refused the output.
    """
    from rosbags.rosbag1 import Writer

    store = get_typestore()
    count = 0
    with _rosbags_errors(dst):
        writer = Writer(dst)
        writer.set_compression(Writer.CompressionFormat.LZ4)
        with writer:
            conns = {}
            for topic, typename in sorted(readable_topics(reader).items()):
                msgdef, md5 = _ros1_definition(typename)
                conns[topic] = writer.add_connection(topic, typename, msgdef=msgdef, md5sum=md5)
            for message in messages(conns):
                raw = store.cdr_to_ros1(message.data, message.typename)
                writer.write(conns[message.topic], message.log_time_ns, raw)
                count += 1
    return count


def write_rosbag2(
    reader: LogReader,
    messages: Messages,
    dst: Path,
    naming: TypeNaming | None = None,
    *,
    storage: str,
    version: int = 8,
) -> int:
    """Write a ROS 2 bag folder of every readable message.

    Args:
        reader: The open input.
        messages: Its messages, by topic.
        dst: The folder to create.
        naming: The ROS 2 name of each input type; None keeps the input's.
        storage: ``sqlite3`` or ``mcap``.
        version: The ``metadata.yaml`` version, 8 (Humble and Jazzy) or 9 (Jazzy).

    Returns:
        The messages written.

    Raises:
        LogWriteError: rosbags refused the output.
    """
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
