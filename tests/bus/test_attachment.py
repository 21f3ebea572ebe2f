"""The 33-byte rmw_zenoh attachment of `hil.bus.attachment`."""

from __future__ import annotations

import pickle

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.bus import (
    ATTACHMENT_SIZE,
    Attachment,
    AttachmentError,
    BusError,
    decode_attachment,
    encode_attachment,
)

GID = bytes(range(16))


def test_the_worked_example_has_the_exact_bytes():
    # seq 258 = 0x0102 and timestamp 1e9 ns = 0x3b9aca00, each int64 little endian,
    # then the GID length 16 = 0x10 (LEB128), then the GID 00..0f.
    expected = bytes.fromhex("020100000000000000ca9a3b0000000010000102030405060708090a0b0c0d0e0f")
    assert encode_attachment(258, 1_000_000_000, GID) == expected
    assert len(expected) == ATTACHMENT_SIZE == 33


def test_a_negative_timestamp_is_twos_complement():
    data = encode_attachment(1, -1, bytes(16))
    assert data == bytes.fromhex("0100000000000000ffffffffffffffff10" + "00" * 16)


def test_decoding_the_worked_example_gives_its_fields():
    data = bytes.fromhex("020100000000000000ca9a3b0000000010000102030405060708090a0b0c0d0e0f")
    assert decode_attachment(data) == Attachment(seq=258, timestamp_ns=1_000_000_000, gid=GID)


@given(
    seq=st.integers(-(2**63), 2**63 - 1),
    timestamp_ns=st.integers(-(2**63), 2**63 - 1),
    gid=st.binary(min_size=16, max_size=16),
)
def test_decode_inverts_encode(seq, timestamp_ns, gid):
    data = encode_attachment(seq, timestamp_ns, gid)
    assert len(data) == 33
    assert decode_attachment(data) == Attachment(seq, timestamp_ns, gid)
    assert decode_attachment(memoryview(data)).to_bytes() == data


@pytest.mark.parametrize(
    ("data", "problem"),
    [
        (b"", "found 0 bytes"),
        (bytes(32), "found 32 bytes"),
        (bytes(34), "found 34 bytes"),
        (bytes(16) + b"\x18" + bytes(16), "GID length byte at offset 16 is 0x18"),
    ],
)
def test_bad_bytes_are_a_one_line_attachment_error_naming_what_was_wrong(data, problem):
    with pytest.raises(AttachmentError) as info:
        decode_attachment(data)
    message = str(info.value)
    assert problem in message
    assert "\n" not in message
    assert isinstance(info.value, BusError)
    assert str(pickle.loads(pickle.dumps(info.value))) == message


@pytest.mark.parametrize(
    ("seq", "timestamp_ns", "gid", "problem"),
    [
        (1, 0, bytes(15), "the GID is 15 bytes"),
        (2**63, 0, GID, "does not fit an int64"),
        (1, 2**64, GID, "does not fit an int64"),
        (1.5, 0, GID, "not an integer"),
    ],
)
def test_values_that_do_not_fit_are_refused(seq, timestamp_ns, gid, problem):
    with pytest.raises(AttachmentError, match=problem):
        encode_attachment(seq, timestamp_ns, gid)
