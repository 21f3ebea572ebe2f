"""The 33-byte attachment that rmw_zenoh puts on, and requires of, every sample.

What was verified, and where (``ros2/rmw_zenoh``,
``rmw_zenoh_cpp/src/detail/attachment_helpers.cpp``, commit 534747dc, the zenoh 1.x
version): ``AttachmentData::serialize_to_zbytes`` runs ``zenoh::ext::Serializer`` over
``int64_t sequence_number``, ``int64_t source_timestamp`` and
``std::array<uint8_t, RMW_GID_STORAGE_SIZE> source_gid``; the subscriber reads the same
three back with ``zenoh::ext::Deserializer``. The Zenoh serialization format
(``eclipse-zenoh/roadmap``, ``rfcs/ALL/Serialization.md``) writes integers as fixed-size
little endian and a fixed-size array as a sequence: its length in LEB128 (16 is the one
byte ``0x10``), then its items. ``RMW_GID_STORAGE_SIZE`` is 16 from Iron on (it was 24
before). So:

====== ====== ==========================================
offset size   field
====== ====== ==========================================
0      8      sequence number, int64 little endian
8      8      source timestamp (ns), int64 little endian
16     1      ``0x10``, the GID length
17     16     the publisher GID
====== ====== ==========================================

``rmw_publisher_data.cpp`` starts each publisher's sequence at 1 and increments it per
sample; the timestamp is the publisher's system time in ns. Older rmw_zenoh releases
(zenoh 0.x) sent a string-keyed attachment instead; hil does not read those.

Example:
    >>> data = encode_attachment(1, 2, bytes(range(16)))
    >>> len(data), decode_attachment(data).seq
    (33, 1)
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from hil.bus.errors import AttachmentError

__all__ = ["ATTACHMENT_SIZE", "GID_SIZE", "Attachment", "decode_attachment", "encode_attachment"]

#: Bytes in a publisher GID (``RMW_GID_STORAGE_SIZE``).
GID_SIZE = 16

#: Bytes in an encoded attachment.
ATTACHMENT_SIZE = 8 + 8 + 1 + GID_SIZE

_HEAD = struct.Struct("<qqB")
_INT64_MIN = -(2**63)
_INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class Attachment:
    """The metadata rmw_zenoh attaches to a sample.

    Attributes:
        seq: The publisher's sequence number (1 for its first sample).
        timestamp_ns: The source timestamp in ns (hil puts stream time here).
        gid: The 16-byte publisher GID.
    """

    seq: int
    timestamp_ns: int
    gid: bytes

    def __post_init__(self) -> None:
        _check_int64("sequence number", self.seq)
        _check_int64("timestamp", self.timestamp_ns)
        if not isinstance(self.gid, bytes) or len(self.gid) != GID_SIZE:
            found = f"{len(self.gid)} bytes" if isinstance(self.gid, bytes) else repr(self.gid)
            raise AttachmentError(f"the GID is {found}, not {GID_SIZE} bytes")

    def to_bytes(self) -> bytes:
        """Return the 33 bytes that go on the wire."""
        return _HEAD.pack(self.seq, self.timestamp_ns, GID_SIZE) + self.gid


def encode_attachment(seq: int, timestamp_ns: int, gid: bytes) -> bytes:
    """Return the 33-byte rmw_zenoh attachment of a sample.

    Args:
        seq: The publisher's sequence number.
        timestamp_ns: The source timestamp in ns.
        gid: The 16-byte publisher GID.

    Returns:
        The attachment bytes.

    Raises:
        AttachmentError: A number does not fit an int64 or ``gid`` is not 16 bytes.
    """
    return Attachment(seq, timestamp_ns, bytes(gid)).to_bytes()


def decode_attachment(data: bytes | bytearray | memoryview) -> Attachment:
    """Read an rmw_zenoh attachment.

    Args:
        data: The attachment bytes of a sample.

    Returns:
        The sequence number, timestamp and GID.

    Raises:
        AttachmentError: ``data`` is not 33 bytes or its GID length byte is not 16.
    """
    raw = bytes(data)
    if len(raw) != ATTACHMENT_SIZE:
        raise AttachmentError(f"found {len(raw)} bytes")
    seq, timestamp_ns, gid_len = _HEAD.unpack_from(raw)
    if gid_len != GID_SIZE:
        raise AttachmentError(f"the GID length byte at offset 16 is {gid_len:#04x}")
    return Attachment(seq, timestamp_ns, raw[_HEAD.size :])


def _check_int64(what: str, value: int) -> None:
    """Raise `AttachmentError` unless ``value`` is an int that fits an int64."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise AttachmentError(f"the {what} is {value!r}, not an integer")
    if not _INT64_MIN <= value <= _INT64_MAX:
        raise AttachmentError(f"the {what} {value} does not fit an int64")
