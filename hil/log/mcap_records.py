"""MCAP's record layout, read with bounds checks: hil's own parser of `mcap`'s format.

Every top-level record is an opcode, a little-endian length and a body; a chunk's
body holds more records, compressed (zstd or lz4) and CRC-checked. `Cursor` reads
a body's fields and raises `McapRecordError` (never a raw ``struct.error`` or
``IndexError``) when they do not fit; `chunk_records` opens a chunk. The scanner
(`hil.log.mcap_scan`) and salvage (`hil.log.mcap_salvage`) build on it.
"""

from __future__ import annotations

import importlib
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from mcap.opcode import Opcode

from hil.log.errors import McapCrcError, McapRecordError

__all__ = [
    "CHUNK_HEAD",
    "CHUNK_MIN",
    "COMPRESSIONS",
    "MESSAGE_HEAD",
    "RECORD_HEAD",
    "Channel",
    "Cursor",
    "Schema",
    "chunk_records",
    "decompress",
    "inner_records",
    "opname",
    "parse_channel",
    "parse_message",
    "parse_schema",
]

MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
# A chunk body's fixed head: start, end, uncompressed size, CRC, compression length.
CHUNK_HEAD = struct.Struct("<QQQII")
CHUNK_MIN = CHUNK_HEAD.size + 8  # with an empty compression name and records length
COMPRESSIONS = (b"", b"zstd", b"lz4")


class Cursor:
    """Bounds-checked little-endian reads over one record's bytes."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes) -> None:
        self.buf = buf
        self.pos = 0

    def take(self, n: int) -> bytes:
        """The next ``n`` bytes."""
        end = self.pos + n
        if n < 0 or end > len(self.buf):
            raise McapRecordError(f"needs {n} bytes at {self.pos}, the record has {len(self.buf)}")
        out = self.buf[self.pos : end]
        self.pos = end
        return out

    def u16(self) -> int:
        """The next little-endian uint16."""
        return int.from_bytes(self.take(2), "little")

    def u32(self) -> int:
        """The next little-endian uint32."""
        return int.from_bytes(self.take(4), "little")

    def u64(self) -> int:
        """The next little-endian uint64."""
        return int.from_bytes(self.take(8), "little")

    def string(self) -> str:
        """The next length-prefixed UTF-8 string."""
        raw = self.take(self.u32())
        try:
            return raw.decode()
        except UnicodeDecodeError as exc:
            raise McapRecordError(f"a string is not UTF-8: {exc.reason}") from None

    def string_map(self) -> dict[str, str]:
        """The next length-prefixed map of strings."""
        inner = Cursor(self.take(self.u32()))
        out: dict[str, str] = {}
        while inner.pos < len(inner.buf):
            key = inner.string()
            out[key] = inner.string()
        return out


@dataclass
class Schema:
    """A schema record: a type's ``name`` and its definition ``data`` in ``encoding``."""

    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Channel:
    """A channel record: a ``topic``, its schema's id (0: none) and message encoding."""

    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]


def decompress(compression: str, data: bytes, size: int) -> bytes:
    """A chunk's records, decompressed (at most ``size`` bytes).

    Raises:
        McapRecordError: An unsupported compression.
    """
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        lz4_frame: Any = importlib.import_module("lz4.frame")  # untyped
        return bytes(lz4_frame.decompress(data))
    raise McapRecordError(f"unsupported compression {compression!r}")


def inner_records(buf: bytes) -> Iterator[tuple[int, int, bytes]]:
    """Yield ``(offset, opcode, body)`` of the records packed in ``buf``."""
    pos = 0
    while pos < len(buf):
        if pos + 9 > len(buf):
            raise McapRecordError(f"a record header at {pos} is cut")
        opcode, length = RECORD_HEAD.unpack_from(buf, pos)
        if pos + 9 + length > len(buf):
            raise McapRecordError(
                f"a record at {pos} needs {length} bytes, {len(buf) - pos - 9} remain"
            )
        yield pos, opcode, buf[pos + 9 : pos + 9 + length]
        pos += 9 + length


def parse_message(body: bytes) -> tuple[int, int, int, int, bytes]:
    """A message record's ``(channel id, sequence, log time, publish time, data)``."""
    if len(body) < MESSAGE_HEAD.size:
        raise McapRecordError(f"a message record of {len(body)} bytes, expected at least 22")
    channel_id, sequence, log_time, publish_time = MESSAGE_HEAD.unpack_from(body)
    return channel_id, sequence, log_time, publish_time, body[MESSAGE_HEAD.size :]


def parse_schema(body: bytes) -> Schema:
    """A schema record."""
    c = Cursor(body)
    return Schema(c.u16(), c.string(), c.string(), c.take(c.u32()))


def parse_channel(body: bytes) -> Channel:
    """A channel record."""
    c = Cursor(body)
    channel_id, schema_id = c.u16(), c.u16()
    return Channel(channel_id, schema_id, c.string(), c.string(), c.string_map())


def _chunk_payload(body: bytes) -> tuple[int, int, str, bytes]:
    """Return ``(uncompressed size, crc, compression, compressed records)``."""
    c = Cursor(body)
    c.u64()  # message start time: recomputed from the messages themselves
    c.u64()
    size, crc = c.u64(), c.u32()
    compression = c.string()
    return size, crc, compression, c.take(c.u64())


def chunk_records(body: bytes) -> list[tuple[int, int, bytes]]:
    """Decompress and CRC-check a chunk record's body; return its inner records.

    Raises:
        McapRecordError: The chunk is damaged (message names bad CRC or why).
    """
    size, crc, compression, data = _chunk_payload(body)
    try:
        raw = decompress(compression, data, size)
    except McapRecordError:
        raise
    except Exception as exc:  # corrupt compressed data: any codec failure
        raise McapRecordError(f"does not decompress ({compression}): {exc}") from None
    if len(raw) != size:
        raise McapRecordError(f"decompresses to {len(raw)} bytes, its header says {size}")
    if crc != 0 and zlib.crc32(raw) != crc:
        raise McapCrcError(
            f"CRC {zlib.crc32(raw):08x} of the uncompressed data, expected {crc:08x}"
        )
    return list(inner_records(raw))


def opname(opcode: int) -> str:
    """An opcode's name for messages (``chunk``, ``message index``, ``opcode 0x42``)."""
    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"opcode 0x{opcode:02x}"
