"""Shared corpus of good and bad logs for the log layer's tests.

`corpus` builds, once per session, every file the bad-input tests read: each
entry is a path, and the module-level constants say what each file holds.
"""

from __future__ import annotations

import struct
from pathlib import Path
from types import SimpleNamespace

import pytest
from mcap.writer import CompressionType, Writer

from hil.log import McapWriter
from hil.log.mcap_scan import scan_mcap
from hil.msgs import (
    COMPRESSED_IMAGE,
    DETECTION,
    FLIGHT_CONTROL,
    UAV_STATE,
    encode,
    header,
    msgdef,
    new,
)

#: Messages per topic in ``good.mcap`` and the logs built from it.
PER_TOPIC = 12
TOPICS = {
    "/camera/image/compressed": COMPRESSED_IMAGE,
    "/hil/detection": DETECTION,
    "/dji/flight_control": FLIGHT_CONTROL,
    "/uav/state": UAV_STATE,
}
STEP_NS = 125_000_000


def sample(typename: str, i: int, stamp: int):
    """A message of ``typename`` with values that depend on ``i``."""
    hdr = header(stamp, "camera_optical")
    if typename == COMPRESSED_IMAGE:
        return new(typename, header=hdr, format="jpeg", data=bytes([i % 256]) * (20 + i))
    if typename == DETECTION:
        return new(typename, header=hdr, frame_seq=4 * i, found=i % 2 == 0, xmin=float(i))
    if typename == FLIGHT_CONTROL:
        return new(typename, header=hdr, frame_seq=4 * i, roll=0.4, yaw=-float(i), phase=1)
    return new(typename, header=hdr, frame_seq=4 * i, altitude_m=10.0 - i / 10)


def write_good(path: Path, *, chunk_size: int = 600, compression: str = "zstd") -> int:
    """Write a small healthy log: `PER_TOPIC` messages on each of `TOPICS`."""
    with McapWriter(
        path, metadata={"seed": "7"}, chunk_size=chunk_size, compression=compression
    ) as w:
        for i in range(PER_TOPIC):
            stamp = i * STEP_NS
            for offset, (topic, typename) in enumerate(TOPICS.items()):
                data = encode(sample(typename, i, stamp), typename)
                w.write_message(topic, typename, data, stamp + offset, stamp)
    return PER_TOPIC * len(TOPICS)


def chunk_offsets(path: Path) -> list[int]:
    with path.open("rb") as f:
        scan = scan_mcap(path, f)
    return [u.offset for u in scan.units if u.chunk]


def data_end_offset(path: Path) -> int:
    """Byte offset of the DataEnd record (where the summary starts after it)."""
    raw = path.read_bytes()
    pos = 8
    while pos < len(raw):
        opcode, length = struct.unpack_from("<BQ", raw, pos)
        if opcode == 0x0F:
            return pos
        pos += 9 + length
    raise AssertionError("no DataEnd")


def _raw_writer(path: Path) -> tuple[Writer, object]:
    f = path.open("wb")
    w = Writer(f, compression=CompressionType.NONE)
    w.start(profile="ros2", library="test")
    return w, f


def _detection(i: int, stamp: int) -> bytes:
    return encode(sample(DETECTION, i, stamp), DETECTION)


def build_corpus(root: Path) -> dict[str, Path]:
    root.mkdir(parents=True, exist_ok=True)
    c: dict[str, Path] = {}

    c["text"] = root / "notes.txt"
    c["text"].write_text("this is not a log\n")
    c["empty"] = root / "empty.mcap"
    c["empty"].write_bytes(b"")
    c["folder"] = root / "folder"
    c["folder"].mkdir()

    c["good"] = root / "good.mcap"
    write_good(c["good"])
    raw = c["good"].read_bytes()
    chunks = chunk_offsets(c["good"])
    assert len(chunks) >= 4

    # Cut inside the third chunk: the first two read.
    c["cut_chunk"] = root / "cut_chunk.mcap"
    c["cut_chunk"].write_bytes(raw[: chunks[2] + 40])
    # Cut inside the first chunk: nothing reads.
    c["cut_first"] = root / "cut_first.mcap"
    c["cut_first"].write_bytes(raw[: chunks[0] + 40])
    # Cut inside the summary: every message reads.
    c["cut_summary"] = root / "cut_summary.mcap"
    c["cut_summary"].write_bytes(raw[: data_end_offset(c["good"]) + 13 + 30])
    # Only the magic.
    c["magic_only"] = root / "magic_only.mcap"
    c["magic_only"].write_bytes(raw[:8])

    # A byte flipped inside the (uncompressed) last but one chunk: its CRC fails.
    plain = root / "plain.mcap"
    write_good(plain, compression="none")
    praw = bytearray(plain.read_bytes())
    pchunks = chunk_offsets(plain)
    praw[pchunks[-2] + 100] ^= 0xFF
    c["bad_crc"] = root / "bad_crc.mcap"
    c["bad_crc"].write_bytes(bytes(praw))
    # The same, then cut inside the summary: no statistics to count the loss.
    end = data_end_offset(c["bad_crc"])
    c["bad_crc_cut"] = root / "bad_crc_cut.mcap"
    c["bad_crc_cut"].write_bytes(bytes(praw[: end + 13 + 30]))

    # A damaged chunk that held a channel record, and no summary to repeat it: the
    # channel's later messages have no channel.
    praw = bytearray(plain.read_bytes())
    praw[pchunks[1] + 200] ^= 0xFF
    c["lost_channel"] = root / "lost_channel.mcap"
    c["lost_channel"].write_bytes(bytes(praw[: data_end_offset(plain) + 13 + 30]))

    # Schemas: a protobuf channel, a channel without schema, a type hil does not know
    # (learned from the schema text), and a healthy Detection channel.
    c["schemas"] = root / "schemas.mcap"
    w, f = _raw_writer(c["schemas"])
    proto = w.register_schema("pkg.Thing", "protobuf", b"\x00\x01")
    custom = w.register_schema("corpus_msgs/msg/Thing", "ros2msg", b"float64 x\nstring name\n")
    det = w.register_schema(DETECTION, "ros2msg", msgdef(DETECTION).encode())
    ch_proto = w.register_channel("/proto", "protobuf", proto)
    ch_none = w.register_channel("/noschema", "cdr", 0)
    ch_custom = w.register_channel("/thing", "cdr", custom)
    ch_det = w.register_channel("/hil/detection", "cdr", det)
    thing = b"\x00\x01\x00\x00" + struct.pack("<d", 2.5) + struct.pack("<I", 3) + b"ab\x00"
    for i in range(3):
        w.add_message(ch_proto, i, b"\x08\x01", i)
        w.add_message(ch_none, i, b"\x00\x01\x00\x00", i)
        w.add_message(ch_custom, i, thing, i)
        w.add_message(ch_det, i, _detection(i, i), i)
    w.finish()
    f.close()  # type: ignore[attr-defined]

    # A Detection that does not decode between good ones.
    c["undecodable"] = root / "undecodable.mcap"
    w, f = _raw_writer(c["undecodable"])
    det = w.register_schema(DETECTION, "ros2msg", msgdef(DETECTION).encode())
    ch = w.register_channel("/hil/detection", "cdr", det)
    w.add_message(ch, 0, _detection(0, 0), 0)
    w.add_message(ch, 1, b"\x00\x01\x00\x00\x05", 1)
    w.add_message(ch, 2, _detection(2, 2), 2)
    w.finish()
    f.close()  # type: ignore[attr-defined]

    # Header stamps 0, 2, 1, 1, 3 (one backwards, one duplicate), log times increasing.
    c["stamps"] = root / "stamps.mcap"
    with McapWriter(c["stamps"]) as mw:
        ch = mw.add_channel("/hil/detection", DETECTION)
        for i, stamp in enumerate([0, 2, 1, 1, 3]):
            mw.write(ch, _detection(i, stamp), log_time_ns=10 + i, publish_time_ns=10 + i)

    # Written out of log-time order, inside one chunk.
    c["unsorted"] = root / "unsorted.mcap"
    with McapWriter(c["unsorted"]) as mw:
        ch = mw.add_channel("/hil/detection", DETECTION)
        for i, t in enumerate([30, 10, 20, 10]):
            mw.write(ch, _detection(i, t), log_time_ns=t, publish_time_ns=t, sequence=i + 1)

    # Sequence gaps: MCAP sequence 1, 2, 4, 7 (3 lost).
    c["seq_gaps"] = root / "seq_gaps.mcap"
    with McapWriter(c["seq_gaps"]) as mw:
        ch = mw.add_channel("/hil/detection", DETECTION)
        for i, seq in enumerate([1, 2, 4, 7]):
            mw.write(ch, _detection(i, i), log_time_ns=i, publish_time_ns=i, sequence=seq)

    # Unchunked messages (mcap writer without chunking).
    c["unchunked"] = root / "unchunked.mcap"
    with c["unchunked"].open("wb") as fh:
        uw = Writer(fh, use_chunking=False)
        uw.start(profile="ros2", library="test")
        det = uw.register_schema(DETECTION, "ros2msg", msgdef(DETECTION).encode())
        ch = uw.register_channel("/hil/detection", "cdr", det)
        for t in [5, 3, 4]:
            uw.add_message(ch, t, _detection(t, t), t)
        uw.finish()

    c["topic_map_missing"] = root / "missing.toml"
    c["topic_map_missing"].write_text('[topics]\ncamera = "/dji/camera/compressed"\n')
    return c


@pytest.fixture(scope="session")
def corpus(tmp_path_factory) -> dict[str, Path]:
    return build_corpus(tmp_path_factory.mktemp("corpus"))


@pytest.fixture(scope="session")
def kit() -> SimpleNamespace:
    """The corpus helpers, for tests that build their own logs."""
    return SimpleNamespace(
        PER_TOPIC=PER_TOPIC,
        TOPICS=TOPICS,
        STEP_NS=STEP_NS,
        sample=sample,
        write_good=write_good,
        chunk_offsets=chunk_offsets,
    )
