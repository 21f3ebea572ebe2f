"""Round trips: hypothesis message streams through every format, compared field by field."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.log import McapWriter, convert, open_log
from hil.msgs import (
    COMPRESSED_IMAGE,
    DETECTION,
    FLIGHT_CONTROL,
    UAV_STATE,
    decode,
    encode,
    header,
    new,
)

TEXT = st.text(
    alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
    max_size=8,
)
FLOAT = st.floats(allow_nan=False, width=64)
STAMP = st.integers(0, 2**31 * 10**9 - 1)
U8 = st.integers(0, 255)


def _hdr(draw: Any) -> Any:
    return header(draw(STAMP), draw(TEXT))


@st.composite
def detection(draw):
    return new(
        DETECTION,
        header=_hdr(draw),
        frame_seq=draw(st.integers(0, 2**64 - 1)),
        found=draw(st.booleans()),
        xmin=draw(FLOAT),
        ymin=draw(FLOAT),
        xmax=draw(FLOAT),
        ymax=draw(FLOAT),
        confidence=draw(FLOAT),
    )


@st.composite
def flight_control(draw):
    return new(
        FLIGHT_CONTROL,
        header=_hdr(draw),
        frame_seq=draw(st.integers(0, 2**64 - 1)),
        pitch=draw(FLOAT),
        roll=draw(FLOAT),
        yaw=draw(FLOAT),
        vertical_throttle=draw(FLOAT),
        roll_pitch_mode=draw(U8),
        yaw_mode=draw(U8),
        vertical_mode=draw(U8),
        coordinate_system=draw(U8),
        land=draw(st.booleans()),
        phase=draw(U8),
    )


@st.composite
def uav_state(draw):
    return new(
        UAV_STATE,
        header=_hdr(draw),
        frame_seq=draw(st.integers(0, 2**64 - 1)),
        position={"x": draw(FLOAT), "y": draw(FLOAT), "z": draw(FLOAT)},
        velocity={"x": draw(FLOAT), "y": draw(FLOAT), "z": draw(FLOAT)},
        yaw_deg=draw(FLOAT),
        altitude_m=draw(FLOAT),
        flying=draw(st.booleans()),
    )


@st.composite
def compressed_image(draw):
    return new(
        COMPRESSED_IMAGE, header=_hdr(draw), format=draw(TEXT), data=draw(st.binary(max_size=48))
    )


KINDS = {
    "/hil/detection": (DETECTION, detection()),
    "/dji/flight_control": (FLIGHT_CONTROL, flight_control()),
    "/uav/state": (UAV_STATE, uav_state()),
    "/camera/image/compressed": (COMPRESSED_IMAGE, compressed_image()),
}


@st.composite
def streams(draw):
    n = draw(st.integers(0, 12))
    steps = draw(st.lists(st.integers(0, 10**9), min_size=n, max_size=n))
    start = draw(st.integers(0, 2**40))
    out = []
    t = start
    for step in steps:
        t += step  # increasing or equal log times
        topic = draw(st.sampled_from(sorted(KINDS)))
        typename, strategy = KINDS[topic]
        out.append((topic, typename, t, draw(strategy)))
    return out


def plain(value: Any) -> Any:
    """A message as nested plain values, for field-by-field comparison."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list):
        return [plain(v) for v in value]
    if hasattr(value, "__dataclass_fields__"):
        return {k: plain(getattr(value, k)) for k in value.__dataclass_fields__}
    return value


def write(path: Path, stream) -> None:
    with McapWriter(path, chunk_size=256) as w:
        for topic, typename, t, msg in stream:
            w.write_message(topic, typename, encode(msg, typename), t, t)


def read(path: Path):
    with open_log(path) as r:
        assert not r.problems
        got = [
            (m.topic, m.typename, m.log_time_ns, plain(decode(m.data, m.typename)))
            for m in r.messages()
        ]
        return got, dict(r.topics)


def canonical(items):
    # Equal log times on different topics may come back in either order from a bag.
    return sorted(items, key=lambda x: (x[2], x[0], repr(x[3])))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(stream=streams())
def test_message_streams_survive_mcap_ros1_and_ros2_bags_field_by_field(stream):
    want = [(topic, typename, t, plain(msg)) for topic, typename, t, msg in stream]
    want_topics = {topic: typename for topic, typename, _, _ in stream}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        src = root / "a.mcap"
        write(src, stream)
        got, topics_ = read(src)
        assert got == want  # MCAP keeps the stored order of equal log times
        assert topics_ == want_topics
        for name, storage in (("a.bag", "sqlite3"), ("sqlite", "sqlite3"), ("mbag", "mcap")):
            out = root / name
            convert(src, out, storage=storage)
            got, topics_ = read(out)
            assert canonical(got) == canonical(want), name
            assert topics_ == want_topics, name
