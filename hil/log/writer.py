"""MCAP writer: profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages, chunked.

The file follows docs/architecture.md §8 and what rosbag2's MCAP storage writes: one schema
record per message type (its text is `hil.msgs.msgdef`), one channel per topic with
rosbag2's channel metadata (``offered_qos_profiles``, ``topic_type_hash``; a converted
ROS 1 input's ``ros1_message_definition`` and ``ros1_md5sum``:
`hil.log.qos`), messages in zstd-compressed chunks, and on `McapWriter.close` the
summary (schemas, channels, statistics, chunk, message and metadata indexes).

Crash safety. A recorder killed before `close` leaves every chunk it closed
readable (`hil.log.recovery`); what it loses is the chunk it had open. So a chunk is
closed, written with its message indexes and flushed to the OS (which keeps it
through a killed process) at three bounds, whichever comes first:

* **log time** (``chunk_log_s``, 1 s): a message that would make the chunk's
  ``log_time`` span (latest minus earliest) reach the bound closes the chunk
  before it goes in, so the open chunk always spans less than the bound and a
  SIGKILL loses only messages logged within ``chunk_log_s`` of the last one
  written;
* **wall time** (``chunk_wall_s``, 1 s): a chunk open that long (since its first
  message) is closed by a timer thread, so a quiet bus still reaches the disk;
* **size** (``chunk_size``, 1 MiB uncompressed): closed after the message that
  takes it past the bound, as the mcap writer does.

With ``fsync`` (the default) a timer thread also calls ``os.fsync`` on what was
written (for a lost machine, not just a killed process) within `FSYNC_EVERY_S` of
each chunk close and at most that often: raw-frame recordings close a chunk on size
about every other frame, and the recording thread never waits for the disk. The
header (and the ``hil`` metadata record) is flushed and fsynced when the file
opens, everything when it closes.

Writers that convert a whole log rather than record one pass ``None`` for both
time bounds and ``fsync=False``: their chunks then follow the size alone and the
file's bytes depend only on its messages.

``log_time`` is when the message was received (recorded), ``publish_time`` when it
was sent, as rosbag2 sets them.

`write_mcap` is `hil.log.conversion.convert` 's MCAP output: a whole log copied
through a `McapWriter`, its metadata records kept, every type under its ROS 2 name
(`hil.log.type_names`; the input's name in the channel's ``original_type``
metadata where it differs) and every topic with the QoS its input recorded.

Example:
    >>> from hil.msgs import DETECTION, encode, header, new
    >>> with McapWriter("run.mcap", metadata={"seed": "7"}) as w:  # doctest: +SKIP
    ...     ch = w.add_channel("/hil/detection", DETECTION)
    ...     w.write(ch, encode(new(DETECTION, header=header(5)), DETECTION),
    ...             log_time_ns=5, publish_time_ns=5)
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, TYPE_CHECKING, Any, Literal, Self, cast

from mcap.writer import CompressionType, Writer

from hil import __version__
from hil.log.errors import LogExistsError, LogWriteError
from hil.log.qos import HIL_PROFILE, QOS_KEY, TYPE_HASH_KEY, dump_profiles
from hil.log.reader_base import (
    ROS1_DEFINITION_KEY,
    ROS1_MD5_KEY,
    LogReader,
    Messages,
    readable_topics,
)
from hil.msgs.typestore import msgdef, rihs01

if TYPE_CHECKING:
    from hil.log.type_names import TypeNaming

__all__ = ["FSYNC_EVERY_S", "ORIGINAL_TYPE_KEY", "McapWriter", "write_mcap"]

#: MCAP profile, schema and message encodings of ROS 2 logs.
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"

#: The metadata record that `McapWriter` writes from its ``metadata`` argument.
HIL_METADATA = "hil"

#: MCAP channel metadata: the input's name of a type written under another.
ORIGINAL_TYPE_KEY = "original_type"

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
_UINT64_MAX = 2**64 - 1
_UINT32_MAX = 2**32 - 1
#: The longest closed chunks wait for their ``os.fsync`` (and the shortest interval
#: between two), s.
FSYNC_EVERY_S = 1.0
#: Time bounds above this are refused (a day): a typo, not a choice.
_MAX_BOUND_S = 86_400.0
#: The mcap writer's own size bound is never reached: `McapWriter` closes chunks,
#: counting the chunk's record bytes as the mcap writer does.
_NEVER = 2**62
#: A message record's framing: opcode, length, channel, sequence and two times.
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8


class McapWriter:
    """Writes an MCAP log of ROS 2 CDR messages; refuses to overwrite by default.

    Args:
        path: The file to create.
        overwrite: Replace an existing file instead of raising `LogExistsError`.
        metadata: Written as the metadata record named ``hil`` when the file opens
            (harness version, scenario, seed...). ``None`` writes no record.
        chunk_size: Uncompressed bytes per chunk: the message that takes it past
            this closes it. Smaller chunks lose less when a recorder is killed, and
            compress worse.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
        chunk_log_s: The chunk's largest ``log_time`` span, s: a message that would
            reach it closes the chunk first. ``None``: no log-time bound.
        chunk_wall_s: The longest a chunk stays open (wall clock, from its first
            message), s; a timer thread closes it. ``None``: no timer.
        fsync: ``os.fsync`` the file within `FSYNC_EVERY_S` of each chunk close
            (flushing to the OS alone survives a killed process, fsync also a
            lost machine).

    Attributes:
        path: The file.
        message_count: Messages written so far.
        error: The ``OSError`` the chunk timer met closing or syncing a chunk (None:
            none); the timer stops there.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        overwrite: bool = False,
        metadata: Mapping[str, str] | None = None,
        chunk_size: int = 1024 * 1024,
        compression: Literal["zstd", "lz4", "none"] = "zstd",
        chunk_log_s: float | None = 1.0,
        chunk_wall_s: float | None = 1.0,
        fsync: bool = True,
    ) -> None:
        self.path = Path(path)
        if compression not in _COMPRESSION:
            raise LogWriteError(
                str(self.path), f"compression {compression!r}, expected one of zstd, lz4, none"
            )
        if chunk_size <= 0:
            raise LogWriteError(str(self.path), f"chunk_size={chunk_size}, expected > 0")
        for name, bound in (("chunk_log_s", chunk_log_s), ("chunk_wall_s", chunk_wall_s)):
            if bound is not None and not 0 < bound < _MAX_BOUND_S:
                raise LogWriteError(
                    str(self.path), f"{name}={bound}, expected 0 < s < {_MAX_BOUND_S:g} or None"
                )
        self.overwrite = overwrite
        self.metadata = dict(metadata) if metadata is not None else None
        self.chunk_size = chunk_size
        self.compression = compression
        self.chunk_log_s = chunk_log_s
        self.chunk_wall_s = chunk_wall_s
        self.fsync = fsync
        self.message_count = 0
        self.chunks_closed = 0
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._log_span_ns = None if chunk_log_s is None else round(chunk_log_s * 1e9)
        # The open chunk: messages, bytes, log-time range, when its first message came.
        self._chunk_messages = 0
        self._chunk_bytes = 0
        self._chunk_min_ns = 0
        self._chunk_max_ns = 0
        self._chunk_opened = 0.0
        # One lock for the mcap writer, shared with the timer thread; re-entrant so
        # that write_message holds it over add_channel and write.
        self._cond = threading.Condition(threading.RLock())
        self._timer: threading.Thread | None = None
        self._stopping = False
        self._unsynced = False  # written to the OS since the last fsync
        self._last_fsync = 0.0
        self.error: OSError | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._sequences: dict[int, int] = {}
        if self.path.exists() and not overwrite:
            raise LogExistsError(str(self.path))

    # --- life cycle ----------------------------------------------------------------

    def open(self) -> None:
        """Create the file and write the header (and the ``hil`` metadata record).

        Raises:
            LogExistsError: The file exists and ``overwrite`` is false.
            LogWriteError: The writer is already open, or the path is a folder.
        """
        if self._writer is not None:
            raise LogWriteError(str(self.path), "the writer is already open")
        if self.path.is_dir():
            raise LogWriteError(str(self.path), "the path is a folder, expected a file")
        try:
            # "x" makes the existence check and the creation one step.
            self._file = self.path.open("wb" if self.overwrite else "xb")
        except FileExistsError:
            raise LogExistsError(str(self.path)) from None
        with self._cond:
            self._writer = Writer(
                self._file,
                chunk_size=_NEVER,
                compression=_COMPRESSION[self.compression],
            )
            self._writer.start(profile=PROFILE, library=f"hil {__version__}")
            if self.metadata is not None:
                self._write_metadata(HIL_METADATA, self.metadata)
            self._sync()
            self._stopping = False
        if self.chunk_wall_s is not None or self.fsync:
            self._timer = threading.Thread(
                target=self._run_timer, name=f"mcap-chunk-timer {self.path.name}", daemon=True
            )
            self._timer.start()

    def close(self) -> None:
        """Write the last chunk and the summary, and close the file. Idempotent."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._timer is not None:
            self._timer.join()
            self._timer = None
        with self._cond:
            writer, file = self._writer, self._file
            self._writer = None
            self._file = None
            if writer is None:
                return
            try:
                cast(Any, writer).finish()  # untyped in mcap
                if file is not None:
                    file.flush()
                    if self.fsync:
                        os.fsync(file.fileno())
            finally:
                self._chunk_messages = 0
                if file is not None:
                    file.close()

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # Finish even on an error: what was recorded stays a valid, indexed log.
        self.close()

    def _open_writer(self) -> Writer:
        if self._writer is None:
            raise LogWriteError(str(self.path), "the writer is not open (call open())")
        return self._writer

    # --- chunks --------------------------------------------------------------------

    def _sync_to_os(self) -> None:
        """Hand what is written to the OS: it survives a killed process. Locked."""
        if self._file is not None:
            self._file.flush()

    def _sync(self) -> None:
        """Hand what is written to the OS and, with ``fsync``, to the disk. Locked."""
        if self._file is not None:
            self._file.flush()
            if self.fsync:
                os.fsync(self._file.fileno())
                self._unsynced = False
                self._last_fsync = time.monotonic()

    def _close_chunk(self) -> None:
        """Close the open chunk, write it with its indexes, flush it to the OS. Locked."""
        if self._writer is None or self._chunk_messages == 0:
            return
        # Finishes the chunk in progress and writes it out (untyped in mcap).
        cast(Any, self._writer).flush()
        self._sync_to_os()
        if self.fsync:
            self._unsynced = True
            self._cond.notify_all()  # the timer fsyncs it
        self._chunk_messages = 0
        self._chunk_bytes = 0
        self.chunks_closed += 1

    def _maybe_close_for_size(self) -> None:
        """Close the chunk past `chunk_size`, the mcap writer's own rule. Locked."""
        if self._chunk_bytes > self.chunk_size:
            self._close_chunk()

    def flush(self) -> None:
        """Close the open chunk now and write it to the disk (a no-op when none is open)."""
        with self._cond:
            self._close_chunk()

    def _run_timer(self) -> None:
        """The timer thread: close a chunk open `chunk_wall_s`, fsync closed ones."""
        with self._cond:
            while not self._stopping:
                due = []
                if self.chunk_wall_s is not None and self._chunk_messages:
                    due.append(self._chunk_opened + self.chunk_wall_s)
                if self._unsynced:
                    due.append(self._last_fsync + FSYNC_EVERY_S)
                if not due:
                    self._cond.wait()
                    continue
                left = min(due) - time.monotonic()
                if left > 0:
                    self._cond.wait(left)
                    continue
                try:
                    wall = self.chunk_wall_s
                    open_for = time.monotonic() - self._chunk_opened
                    if wall is not None and self._chunk_messages and open_for >= wall:
                        self._close_chunk()
                    if self._unsynced and time.monotonic() - self._last_fsync >= FSYNC_EVERY_S:
                        self._sync()
                except OSError as exc:
                    # The disk failed: kept for the owner (`error`), who may not write
                    # again soon; the next write or close raises it too.
                    self.error = exc
                    return
                except ValueError:  # the file was closed under us
                    return

    # --- records -------------------------------------------------------------------

    def add_channel(
        self,
        topic: str,
        typename: str,
        *,
        qos: str | None = None,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Register a topic of a message type; one schema per type.

        Adding the same topic with the same type again returns the same channel.

        Args:
            topic: E.g. ``/hil/detection``.
            typename: A type the typestore knows, e.g. ``hil_msgs/msg/Detection``.
            qos: The channel's ``offered_qos_profiles`` text (`hil.log.qos`);
                None: what hil's publishers offer (`hil.log.qos.HIL_PROFILE`).
            metadata: More channel metadata (a converted type's original name).

        Returns:
            The channel id.

        Raises:
            UnknownTypeError: The typestore does not know ``typename``.
            LogWriteError: The topic was added with another type, or not open.
        """
        with self._cond:
            return self._add_channel(topic, typename, qos, metadata)

    def _add_channel(
        self,
        topic: str,
        typename: str,
        qos: str | None = None,
        extra: Mapping[str, str] | None = None,
    ) -> int:
        writer = self._open_writer()
        if topic in self._channels:
            channel_id, known = self._channels[topic]
            if known != typename:
                raise LogWriteError(
                    str(self.path), f"topic {topic} has type {known}, cannot add it as {typename}"
                )
            return channel_id
        schema_id = self._schemas.get(typename)
        if schema_id is None:
            text = msgdef(typename)  # raises UnknownTypeError for an unknown type
            raw = text.encode()
            schema_id = writer.register_schema(typename, SCHEMA_ENCODING, raw)
            self._schemas[typename] = schema_id
            # The record goes into the open chunk (a schema: id, three length-prefixed fields).
            self._chunk_bytes += (
                9 + 2 + 12 + len(typename.encode()) + len(SCHEMA_ENCODING) + len(raw)
            )
            self._maybe_close_for_size()
        meta = {
            QOS_KEY: dump_profiles([HIL_PROFILE]) if qos is None else qos,
            TYPE_HASH_KEY: _type_hash(typename),
            **(extra or {}),
        }
        channel_id = writer.register_channel(topic, MESSAGE_ENCODING, schema_id, meta)
        self._channels[topic] = (channel_id, typename)
        # A channel: two ids, topic, encoding and its metadata map.
        self._chunk_bytes += 9 + 4 + 12 + len(topic.encode()) + len(MESSAGE_ENCODING)
        self._chunk_bytes += sum(8 + len(k.encode()) + len(v.encode()) for k, v in meta.items())
        self._maybe_close_for_size()
        return channel_id

    def write(
        self,
        channel: int | str,
        data: bytes,
        *,
        log_time_ns: int,
        publish_time_ns: int,
        sequence: int = 0,
    ) -> None:
        """Write one message.

        Args:
            channel: A channel id from `add_channel`, or its topic.
            data: CDR with the encapsulation header (`hil.msgs.encode`).
            log_time_ns: When it was received (recorded), ns.
            publish_time_ns: When it was sent, ns.
            sequence: The publisher's sequence number; 0 when unknown.

        Raises:
            LogWriteError: Unknown channel, a time outside ``[0, 2**64)``, a sequence
                outside uint32, or the writer is not open.
        """
        with self._cond:
            self._write(channel, data, log_time_ns, publish_time_ns, sequence)

    def _write(
        self, channel: int | str, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int
    ) -> None:
        writer = self._open_writer()
        if isinstance(channel, str):
            entry = self._channels.get(channel)
            if entry is None:
                raise LogWriteError(
                    str(self.path), f"topic {channel} has no channel (call add_channel first)"
                )
            channel_id = entry[0]
        else:
            channel_id = channel
            if not any(cid == channel_id for cid, _ in self._channels.values()):
                raise LogWriteError(str(self.path), f"channel id {channel_id} was not added")
        for name, value in (("log_time_ns", log_time_ns), ("publish_time_ns", publish_time_ns)):
            if not 0 <= value <= _UINT64_MAX:
                raise LogWriteError(str(self.path), f"{name}={value}, expected 0 <= t < 2**64")
        if not 0 <= sequence <= _UINT32_MAX:
            raise LogWriteError(str(self.path), f"sequence={sequence}, expected a uint32")
        t = int(log_time_ns)
        if self._chunk_messages:
            lo, hi = min(self._chunk_min_ns, t), max(self._chunk_max_ns, t)
            span = self._log_span_ns
            wall = self.chunk_wall_s
            if (span is not None and hi - lo >= span) or (
                wall is not None and time.monotonic() - self._chunk_opened >= wall
            ):
                self._close_chunk()
        writer.add_message(
            channel_id=channel_id,
            log_time=t,
            data=bytes(data),
            publish_time=int(publish_time_ns),
            sequence=int(sequence),
        )
        self.message_count += 1
        if self._chunk_messages == 0:
            self._chunk_min_ns = self._chunk_max_ns = t
            self._chunk_opened = time.monotonic()
            self._cond.notify_all()  # the timer starts counting
        else:
            self._chunk_min_ns = min(self._chunk_min_ns, t)
            self._chunk_max_ns = max(self._chunk_max_ns, t)
        self._chunk_messages += 1
        self._chunk_bytes += _MESSAGE_OVERHEAD + len(data)
        self._maybe_close_for_size()

    def write_message(
        self, topic: str, typename: str, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Write one message, adding its channel on first use and numbering it.

        The MCAP ``sequence`` counts the channel's messages from 1, so `hil info`
        can count lost messages in what this writer recorded.

        Args:
            topic: The topic.
            typename: Its message type.
            data: CDR with the encapsulation header.
            log_time_ns: When it was received (recorded), ns.
            publish_time_ns: When it was sent, ns.
        """
        with self._cond:
            channel_id = self._add_channel(topic, typename)
            sequence = self._sequences.get(channel_id, 0) + 1
            self._sequences[channel_id] = sequence
            self._write(channel_id, data, log_time_ns, publish_time_ns, sequence & _UINT32_MAX)

    def write_metadata(self, name: str, mapping: Mapping[str, str]) -> None:
        """Write a metadata record (string keys and values).

        Args:
            name: The record's name, e.g. ``hil``.
            mapping: Its key-value pairs.

        Raises:
            LogWriteError: A key or value is not a str, or the writer is not open.
        """
        with self._cond:
            self._write_metadata(name, mapping)
            self._sync_to_os()

    def _write_metadata(self, name: str, mapping: Mapping[str, str]) -> None:
        writer = self._open_writer()
        bad = [k for k, v in mapping.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise LogWriteError(
                str(self.path), f"metadata {name} key {bad[0]!r}: expected str keys and values"
            )
        writer.add_metadata(name, dict(mapping))


def _type_hash(typename: str) -> str:
    """The type's RIHS01 hash, as rosbag2 writes it; "" where it cannot be computed."""
    try:
        return rihs01(typename)
    except Exception:  # a type learnt from a log may use what REP 2011 cannot hash
        return ""


def write_mcap(
    reader: LogReader,
    messages: Messages,
    dst: Path,
    naming: TypeNaming | None = None,
    *,
    compression: str | None = None,
) -> int:
    """Copy every readable message of a log into a new MCAP file.

    Args:
        reader: The open input.
        messages: Its messages, by topic.
        dst: The file to create.
        naming: The ROS 2 name of each input type; None keeps the input's.
        compression: Must be None: a converted MCAP's chunks are zstd.

    Returns:
        The messages written.

    Raises:
        LogWriteError: A ``compression`` was given.
    """
    if compression is not None:
        raise LogWriteError(str(dst), f"compression {compression!r}: MCAP conversions are zstd")
    # A conversion, not a recording: chunks by size alone, no fsync (see McapWriter).
    with McapWriter(dst, chunk_log_s=None, chunk_wall_s=None, fsync=False) as writer:
        for name, mapping in reader.metadata.items():
            writer.write_metadata(name, mapping)
        channels = {}
        for topic, typename in sorted(readable_topics(reader).items()):
            name = naming.name_of(typename) if naming is not None else typename
            extra = {ORIGINAL_TYPE_KEY: typename} if name != typename else {}
            if topic in reader.ros1_definitions:  # kept for a conversion back to ROS 1
                extra[ROS1_DEFINITION_KEY], extra[ROS1_MD5_KEY] = reader.ros1_definitions[topic]
            channels[topic] = writer.add_channel(
                topic, name, qos=reader.qos.get(topic), metadata=extra or None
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
