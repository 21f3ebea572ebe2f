"""The bag backends of `hil.log.reader.open_log`: ROS 1 ``.bag`` files and ROS 2 folders.

Bags are read with `rosbags`; their containers have no record-level recovery, so
a damaged bag is a `LogReadError`. ROS 1 payloads are converted to ROS 2 CDR with
the typestore's ``ros1_to_cdr``; a ROS 2 bag's ``custom_data`` becomes metadata.
"""

from __future__ import annotations

import struct
from collections.abc import Collection, Iterator
from pathlib import Path
from typing import Any

from rosbags.interfaces import Nodetype

from hil.log.errors import LogReadError
from hil.log.qos import LATCHED_PROFILE, dump_profiles, profiles_from_rosbags
from hil.log.reader_base import LogMessage, LogProblem, LogReader
from hil.log.sniff import storage_identifier
from hil.log.type_learning import learn_type
from hil.msgs.typestore import get_typestore

__all__ = ["Rosbag1Reader", "Rosbag2Reader"]

#: `hil.log.bag_writer.STAMP_OFFSET_FIELD` (the writer imports the readers' module's
#: neighbours, not the other way round).
_OFFSET_FIELD = b"hil_stamp_offset_ns"
_BAG_HEADER_AT = 13
#: The bag header record is padded to 4096 bytes.
_BAG_HEADER_END = _BAG_HEADER_AT + 4096 + 8
_U32 = struct.Struct("<I")
_HEADER = struct.Struct("<III")

_CUSTOM_SPLIT = "/"


def _recorded_qos(conn: Any) -> str:
    """A connection's QoS as ``offered_qos_profiles`` text ("" where it has none).

    A ROS 2 connection carries its offered profiles; a ROS 1 connection only
    whether it was latched, which is what transient-local durability gives in ROS 2.
    """
    ext = conn.ext
    if hasattr(ext, "offered_qos_profiles"):
        try:
            return dump_profiles(profiles_from_rosbags(ext.offered_qos_profiles))
        except (AttributeError, TypeError, ValueError):
            return ""  # an odd profile: the writer's default is as good a guess
    return dump_profiles([LATCHED_PROFILE]) if getattr(ext, "latching", 0) else ""


class _BagReader(LogReader):
    """Common part of the rosbags-backed readers."""

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        self._reader: Any = None
        self._connections: dict[str, list[Any]] = {}
        self._unusable: set[str] = set()

    def _setup(self, reader: Any, *, ros1: bool) -> None:
        self._reader = reader
        for conn in reader.connections:
            self._connections.setdefault(conn.topic, []).append(conn)
            self.topics[conn.topic] = conn.msgtype
        for topic, conns in self._connections.items():
            conn = conns[0]
            qos = _recorded_qos(conn)
            if qos:
                self.qos[topic] = qos
            if ros1 and conn.msgdef.data:
                self.ros1_definitions[topic] = (str(conn.msgdef.data), str(conn.digest))
            fmt = "idl" if conn.msgdef.format.name == "IDL" else "msg"
            trouble = learn_type(conn.msgtype, conn.msgdef.data or "", fmt, compare=not ros1)
            count = sum(int(c.msgcount) for c in conns)
            if trouble is not None:
                self._unusable.add(topic)
                self._problem(LogProblem(trouble[0], trouble[1], topic, None, None, count))
            else:
                self.message_counts[topic] = count
        if reader.message_count:
            self.start_ns = int(reader.start_time)
            self.end_ns = int(reader.end_time)

    def _payload(self, raw: bytes, typename: str) -> bytes:
        return raw

    def _sequence(self, raw: bytes, typename: str) -> int:
        """The message's sequence number (0: none), from its stored bytes."""
        return 0

    def _storage_connections(self, conns: list[Any]) -> list[Any]:
        """The connections to hand rosbags' ``messages`` for ``conns`` (the same here)."""
        return conns

    def messages(
        self,
        topics: Collection[str] | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[LogMessage]:
        """Yield messages in log-time order; see `LogReader.messages`."""
        self._check_open()
        wanted = self._select(topics) - self._unusable
        conns = [c for t in sorted(wanted) for c in self._connections[t]]
        if not conns:
            return
        index = 0
        iterator = self._reader.messages(
            connections=self._storage_connections(conns), start=start_ns, stop=end_ns
        )
        seen = dict.fromkeys(wanted, 0)
        while True:
            try:
                conn, timestamp, raw = next(iterator)
            except StopIteration:
                if start_ns is None and end_ns is None:
                    self._check_counts(seen)
                return
            except Exception as exc:  # rosbags' readers fail in many ways on damage
                self._problem(
                    LogProblem(
                        "unreadable", f"the bag reader failed: {exc}", None, None, None, None
                    ),
                    ("unreadable", index),
                )
                return
            index += 1
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            try:
                data = self._payload(raw, conn.msgtype)
            except Exception as exc:  # untrusted bytes: any conversion failure
                self._problem(
                    LogProblem(
                        "undecodable",
                        f"cannot convert the ROS 1 message to CDR: {exc}",
                        conn.topic,
                        None,
                        int(timestamp),
                    ),
                    ("convert", index),
                )
                continue
            stamp = int(timestamp)
            message = LogMessage(
                conn.topic, conn.msgtype, stamp, stamp, data, self._sequence(raw, conn.msgtype)
            )
            checked = self._validated(message, ("decode", index))
            if checked is not None:
                yield checked

    def _check_counts(self, seen: dict[str, int]) -> None:
        """After a whole read: a topic short of its counted messages is a problem."""
        for topic, got in sorted(seen.items()):
            counted = self.message_counts.get(topic, 0)
            if got < counted:
                detail = f"the bag counts {counted} messages, {got} could be read"
                self._problem(
                    LogProblem("missing", detail, topic, None, None, counted - got),
                    ("missing", topic),
                )

    @property
    def closed(self) -> bool:
        """Whether `close` was called (the bag is released)."""
        return self._reader is None

    def close(self) -> None:
        """Close the bag."""
        if self._reader is not None:
            self._reader.close()
            self._reader = None


class Rosbag1Reader(_BagReader):
    """A `LogReader` over a ROS 1 ``.bag`` file; use `hil.log.reader.open_log`."""

    format = "rosbag1"

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        from rosbags.rosbag1 import Reader

        reader = Reader(path)
        try:
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError and others on damage
            raise LogReadError(
                str(path), f"{exc} (a truncated ROS 1 bag can be repaired with `rosbag reindex`)"
            ) from None
        try:
            self._setup(reader, ros1=True)
        except BaseException:
            reader.close()
            raise

        self.stamp_offset_ns = _stamp_offset(path)
        self._headed: dict[str, bool] = {}

    def _header_first(self, typename: str) -> bool:
        """Whether the type starts with a Header (seq and stamp in its first 12 bytes)."""
        if typename not in self._headed:
            fields = get_typestore().fielddefs.get(typename, ("", []))[1]
            self._headed[typename] = bool(fields) and fields[0][1] == (
                Nodetype.NAME,
                "std_msgs/msg/Header",
            )
        return self._headed[typename]

    def _payload(self, raw: bytes, typename: str) -> bytes:
        if self.stamp_offset_ns and self._header_first(typename) and len(raw) >= _HEADER.size:
            # hil moved the stamps onto the log's clock when it wrote the bag: back.
            seq, sec, nsec = _HEADER.unpack_from(raw)
            stamp = max(0, sec * 1_000_000_000 + nsec - self.stamp_offset_ns)
            raw = _HEADER.pack(seq, *divmod(stamp, 1_000_000_000)) + raw[_HEADER.size :]
        return bytes(get_typestore().ros1_to_cdr(raw, typename))

    def _sequence(self, raw: bytes, typename: str) -> int:
        """``header.seq`` of a type that starts with a Header, else 0."""
        if self._header_first(typename) and len(raw) >= 4:
            return int(_U32.unpack_from(raw)[0])
        return 0


def _stamp_offset(path: Path) -> int:
    """The stamp offset a hil-written bag keeps in its header record (0: none).

    Read from the bag header (``#ROSBAG V2.0``, then one record of ``len name=value``
    fields), where `hil.log.bag_writer.write_rosbag1` adds ``STAMP_OFFSET_FIELD``.
    """
    with path.open("rb") as f:
        head = f.read(_BAG_HEADER_END)
    if len(head) < _BAG_HEADER_AT + 4:
        return 0
    (size,) = _U32.unpack_from(head, _BAG_HEADER_AT)
    fields = head[_BAG_HEADER_AT + 4 : _BAG_HEADER_AT + 4 + size]
    at = 0
    while at + 4 <= len(fields):
        (n,) = _U32.unpack_from(fields, at)
        name, _, value = fields[at + 4 : at + 4 + n].partition(b"=")
        at += 4 + n
        if name == _OFFSET_FIELD and value.isdigit():
            return int(value)
    return 0


class Rosbag2Reader(_BagReader):
    """A `LogReader` over a ROS 2 bag folder; use `hil.log.reader.open_log`."""

    def __init__(self, path: Path, *, strict: bool, validate: bool) -> None:
        super().__init__(path, strict=strict, validate=validate)
        from rosbags.rosbag2 import Reader

        meta = (path / "metadata.yaml").read_text(encoding="utf-8", errors="replace")
        storage = storage_identifier(meta)
        self.format = f"rosbag2-{storage}"
        try:
            reader = Reader(path)
            reader.open()
        except Exception as exc:  # rosbags raises ReaderError and others on damage
            raise LogReadError(str(path), str(exc)) from None
        try:
            custom = reader.storage.metadata.custom or {}
            for key, value in custom.items():
                name, sep, sub = str(key).partition(_CUSTOM_SPLIT)
                if not sep:
                    name, sub = "custom_data", str(key)
                self.metadata.setdefault(name, {})[sub] = str(value)
            self._setup(reader, ros1=False)
        except BaseException:
            reader.close()
            raise

    def _storage_connections(self, conns: list[Any]) -> list[Any]:
        """The storage files' own connections of the topics and types of ``conns``.

        rosbags pairs a ``metadata.yaml`` connection with a storage connection only
        when their QoS text is equal too; a bag whose ``metadata.yaml`` QoS differs
        from its ``.db3`` (rosbag2 rewrites infinite durations when it writes the
        YAML; ros2/rosbag2's own ``talker`` test bag) would read as 0 messages.
        Asking for the storage's own connections, matched on topic and type, reads
        every message the file holds; the QoS is never used for decoding.
        """
        storages = getattr(getattr(self._reader, "storage", None), "storages", None)
        if not storages:
            return conns
        wanted = {(c.topic, c.msgtype) for c in conns}
        return [
            x for storage in storages for x in storage.connections if (x.topic, x.msgtype) in wanted
        ]
