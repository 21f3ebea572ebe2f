"""MCAP writer: profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages, chunked.

The file follows docs/architecture.md §8 and what rosbag2's MCAP storage writes: one schema
record per message type (its text is `hil.msgs.msgdef`), one channel per topic,
messages in zstd-compressed chunks, and on `McapWriter.close` the summary
(schemas, channels, statistics, chunk, message and metadata indexes). A recorder
killed before `close` leaves every whole chunk readable (`hil.log.recover`).

``log_time`` is when the message was received (recorded), ``publish_time`` when it
was sent, as rosbag2 sets them.

Example:
    >>> from hil.msgs import DETECTION, encode, header, new
    >>> with McapWriter("run.mcap", metadata={"seed": "7"}) as w:  # doctest: +SKIP
    ...     ch = w.add_channel("/hil/detection", DETECTION)
    ...     w.write(ch, encode(new(DETECTION, header=header(5)), DETECTION),
    ...             log_time_ns=5, publish_time_ns=5)
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Literal, Self, cast

from mcap.writer import CompressionType, Writer

from hil import __version__
from hil.log.errors import LogExistsError, LogWriteError
from hil.msgs.typestore import msgdef

__all__ = ["McapWriter"]

#: MCAP profile, schema and message encodings of ROS 2 logs.
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"

#: The metadata record that `McapWriter` writes from its ``metadata`` argument.
HIL_METADATA = "hil"

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
_UINT64_MAX = 2**64 - 1
_UINT32_MAX = 2**32 - 1


class McapWriter:
    """Writes an MCAP log of ROS 2 CDR messages; refuses to overwrite by default.

    Args:
        path: The file to create.
        overwrite: Replace an existing file instead of raising `LogExistsError`.
        metadata: Written as the metadata record named ``hil`` when the file opens
            (harness version, scenario, seed...). ``None`` writes no record.
        chunk_size: Uncompressed bytes per chunk before it is closed. Smaller
            chunks lose less when a recorder is killed, and compress worse.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.

    Attributes:
        path: The file.
        message_count: Messages written so far.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        overwrite: bool = False,
        metadata: Mapping[str, str] | None = None,
        chunk_size: int = 1024 * 1024,
        compression: Literal["zstd", "lz4", "none"] = "zstd",
    ) -> None:
        self.path = Path(path)
        if compression not in _COMPRESSION:
            raise LogWriteError(
                str(self.path), f"compression {compression!r}, expected one of zstd, lz4, none"
            )
        if chunk_size <= 0:
            raise LogWriteError(str(self.path), f"chunk_size={chunk_size}, expected > 0")
        self.overwrite = overwrite
        self.metadata = dict(metadata) if metadata is not None else None
        self.chunk_size = chunk_size
        self.compression = compression
        self.message_count = 0
        self._file: IO[bytes] | None = None
        self._writer: Writer | None = None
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
        self._writer = Writer(
            self._file,
            chunk_size=self.chunk_size,
            compression=_COMPRESSION[self.compression],
        )
        self._writer.start(profile=PROFILE, library=f"hil {__version__}")
        if self.metadata is not None:
            self.write_metadata(HIL_METADATA, self.metadata)

    def close(self) -> None:
        """Write the last chunk and the summary, and close the file. Idempotent."""
        writer, file = self._writer, self._file
        self._writer = None
        self._file = None
        if writer is not None:
            try:
                cast(Any, writer).finish()  # untyped in mcap
            finally:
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

    # --- records -------------------------------------------------------------------

    def add_channel(self, topic: str, typename: str) -> int:
        """Register a topic of a message type; one schema per type.

        Adding the same topic with the same type again returns the same channel.

        Args:
            topic: E.g. ``/hil/detection``.
            typename: A type the typestore knows, e.g. ``hil_msgs/msg/Detection``.

        Returns:
            The channel id.

        Raises:
            UnknownTypeError: The typestore does not know ``typename``.
            LogWriteError: The topic was added with another type, or not open.
        """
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
            schema_id = writer.register_schema(typename, SCHEMA_ENCODING, text.encode())
            self._schemas[typename] = schema_id
        channel_id = writer.register_channel(topic, MESSAGE_ENCODING, schema_id)
        self._channels[topic] = (channel_id, typename)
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
        writer.add_message(
            channel_id=channel_id,
            log_time=int(log_time_ns),
            data=bytes(data),
            publish_time=int(publish_time_ns),
            sequence=int(sequence),
        )
        self.message_count += 1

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
        channel_id = self.add_channel(topic, typename)
        sequence = self._sequences.get(channel_id, 0) + 1
        self._sequences[channel_id] = sequence
        self.write(
            channel_id,
            data,
            log_time_ns=log_time_ns,
            publish_time_ns=publish_time_ns,
            sequence=sequence & _UINT32_MAX,
        )

    def write_metadata(self, name: str, mapping: Mapping[str, str]) -> None:
        """Write a metadata record (string keys and values).

        Args:
            name: The record's name, e.g. ``hil``.
            mapping: Its key-value pairs.

        Raises:
            LogWriteError: A key or value is not a str, or the writer is not open.
        """
        writer = self._open_writer()
        bad = [k for k, v in mapping.items() if not isinstance(k, str) or not isinstance(v, str)]
        if bad:
            raise LogWriteError(
                str(self.path), f"metadata {name} key {bad[0]!r}: expected str keys and values"
            )
        writer.add_metadata(name, dict(mapping))
