"""Salvage: finding MCAP records again past damaged bytes (`hil log recover`).

With ``salvage=True``, `hil.log.mcap_scan.scan_mcap` does not stop at a damaged
magic or header, or at a record that cannot be one (`plausible`: an unknown
opcode, a length past the end of the file): `find_record` searches forward for the
next chunk record (opcode 0x06 whose fields add up to its length, whose body
decompresses and whose CRC matches) or metadata record (0x0c whose name and
entries add up to its length and read). `partial_messages` counts the whole
messages in the readable start of a chunk the file was cut in.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from typing import IO, Any

from mcap.opcode import Opcode

from hil.log.errors import McapRecordError
from hil.log.mcap_records import (
    CHUNK_HEAD,
    CHUNK_MIN,
    COMPRESSIONS,
    RECORD_HEAD,
    Cursor,
    chunk_records,
)

__all__ = ["find_record", "partial_messages", "plausible"]

#: The largest opcode MCAP defines (0x10; data end is 0x0f, footer 0x02).
_MAX_OPCODE = 0x10
#: Bytes read at a time while salvage searches for a record.
_WINDOW = 1 << 20


def partial_messages(prefix: bytes) -> int:
    """Whole message records in the readable start of a cut chunk body (0: none)."""
    if len(prefix) < CHUNK_HEAD.size:
        return 0
    *_, clen = CHUNK_HEAD.unpack_from(prefix)
    start = CHUNK_HEAD.size + clen + 8
    if clen > 4 or len(prefix) <= start:
        return 0
    compression = prefix[CHUNK_HEAD.size : CHUNK_HEAD.size + clen]
    data = prefix[start:]
    try:
        if compression == b"zstd":
            import zstandard

            # A stream decompressor gives what the cut frame holds up to the cut.
            raw = zstandard.ZstdDecompressor().decompressobj().decompress(data)
        elif compression == b"lz4":
            lz4_frame: Any = importlib.import_module("lz4.frame")  # untyped
            raw = bytes(lz4_frame.LZ4FrameDecompressor().decompress(data))
        elif compression == b"":
            raw = data
        else:
            return 0
    except Exception:  # the cut part does not decompress either: nothing known
        return 0
    count, pos = 0, 0
    while pos + 9 <= len(raw):
        opcode, length = RECORD_HEAD.unpack_from(raw, pos)
        if pos + 9 + length > len(raw):
            break
        count += opcode == Opcode.MESSAGE
        pos += 9 + length
    return count


def _chunk_length(head: bytes, room: int) -> int | None:
    """The body length of a chunk record whose first bytes are ``head``, if they fit.

    ``room`` is how many bytes the file has after the record's 9-byte head. The
    test is the layout: opcode 0x06, a length that the chunk's own fields (the
    compression name, the records' length) add up to exactly, and that fits.
    """
    if len(head) < 9 + CHUNK_MIN or head[0] != Opcode.CHUNK:
        return None
    length = int.from_bytes(head[1:9], "little")
    if not CHUNK_MIN <= length <= room:
        return None
    start, end, _, _, clen = CHUNK_HEAD.unpack_from(head, 9)
    if clen > 4 or start > end or len(head) < 9 + CHUNK_MIN + clen:
        return None
    at = 9 + CHUNK_HEAD.size
    if head[at : at + clen] not in COMPRESSIONS:
        return None
    records = int.from_bytes(head[at + clen : at + clen + 8], "little")
    return length if CHUNK_MIN + clen + records == length else None


def _metadata_length(head: bytes, room: int) -> int | None:
    """The body length of a metadata record starting ``head``, if its layout fits."""
    if len(head) < 9 + 8 or head[0] != Opcode.METADATA:
        return None
    length = int.from_bytes(head[1:9], "little")
    name = int.from_bytes(head[9:13], "little")
    if not 8 <= length <= room or name > length - 8 or len(head) < 13 + name + 4:
        return None
    entries = int.from_bytes(head[13 + name : 17 + name], "little")
    return length if 8 + name + entries == length else None


def find_record(file: IO[bytes], start: int, size: int) -> tuple[int, int, bytes] | None:
    """The first readable chunk or metadata record at or after ``start``.

    Returns:
        Its offset, opcode and body; None when none is left in the file.
    """
    lookahead = 9 + CHUNK_MIN + 4 + 512  # a metadata name may run up to 512 bytes
    window = start
    while window < size:
        file.seek(window)
        buf = file.read(_WINDOW + lookahead)
        for i in _candidates(buf, min(_WINDOW, len(buf))):
            head = buf[i : i + lookahead]
            room = size - (window + i) - 9
            chunk = head[0] == Opcode.CHUNK
            length = _chunk_length(head, room) if chunk else _metadata_length(head, room)
            if length is None:
                continue
            file.seek(window + i + 9)
            body = file.read(length)
            try:
                if chunk:
                    chunk_records(body)
                else:
                    c = Cursor(body)
                    c.string()
                    c.string_map()
            except McapRecordError:
                continue
            return window + i, head[0], body
        window += _WINDOW
    return None


def _candidates(buf: bytes, end: int) -> Iterator[int]:
    """Offsets below ``end`` of the bytes 0x06 (chunk) and 0x0c (metadata), in order."""
    nxt = {op: buf.find(op, 0, end) for op in (b"\x06", b"\x0c")}
    while True:
        live = [(i, op) for op, i in nxt.items() if i >= 0]
        if not live:
            return
        i, op = min(live)
        yield i
        nxt[op] = buf.find(op, i + 1, end)


def plausible(opcode: int, length: int, room: int) -> bool:
    """Whether a record head can be a record: a known opcode, a length that fits.

    Opcodes 0x80 and up are left to applications, so they count as known.
    """
    return (0 < opcode <= _MAX_OPCODE or opcode >= 0x80) and length <= room
