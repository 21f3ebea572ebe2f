"""The MCAP writer: profile, encodings, refusing to overwrite, an independent decoder."""

from __future__ import annotations

import pickle
import time

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from hil.log import LogExistsError, LogWriteError, McapWriter, open_log
from hil.log.qos import HIL_PROFILE, dump_profiles
from hil.msgs import DETECTION, UnknownTypeError, encode, msgdef, new, rihs01


def test_the_writer_writes_a_ros2_profile_with_ros2msg_schemas_and_cdr_messages(tmp_path, kit):
    path = tmp_path / "a.mcap"
    kit.write_good(path)
    with path.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary is not None
        assert summary.statistics.message_count == kit.PER_TOPIC * len(kit.TOPICS)
        assert summary.statistics.chunk_count > 1
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        assert {s.name for s in summary.schemas.values()} == set(kit.TOPICS.values())
        schema = next(s for s in summary.schemas.values() if s.name == DETECTION)
        assert schema.data.decode() == msgdef(DETECTION)
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        assert all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        metadata = list(reader.iter_metadata())
        assert [(m.name, m.metadata) for m in metadata] == [("hil", {"seed": "7"})]


def test_mcap_ros2_support_decodes_every_message_we_write(tmp_path, kit):
    path = tmp_path / "a.mcap"
    kit.write_good(path)
    seen = 0
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            i = seen // len(kit.TOPICS)
            expected = kit.sample(schema.name, i, i * kit.STEP_NS)
            assert channel.topic in kit.TOPICS
            assert decoded.header.stamp.sec == expected.header.stamp.sec
            assert decoded.header.stamp.nanosec == expected.header.stamp.nanosec
            assert decoded.header.frame_id == expected.header.frame_id
            assert message.publish_time == i * kit.STEP_NS
            if schema.name == DETECTION:
                assert decoded.frame_seq == expected.frame_seq
                assert decoded.found == expected.found
                assert decoded.xmin == expected.xmin
            elif schema.name.endswith("CompressedImage"):
                assert bytes(decoded.data) == expected.data.tobytes()
                assert decoded.format == "jpeg"
            seen += 1
    assert seen == kit.PER_TOPIC * len(kit.TOPICS)


def test_the_writer_refuses_to_overwrite_an_existing_file(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"precious")
    with pytest.raises(LogExistsError, match=r"a\.mcap already exists"):
        McapWriter(path)
    assert path.read_bytes() == b"precious"
    err = LogExistsError(str(path))
    assert pickle.loads(pickle.dumps(err)).path == str(path)


def test_the_writer_overwrites_when_told_to(tmp_path):
    path = tmp_path / "a.mcap"
    path.write_bytes(b"old")
    with McapWriter(path, overwrite=True) as w:
        ch = w.add_channel("/d", DETECTION)
        w.write(ch, encode(new(DETECTION), DETECTION), log_time_ns=1, publish_time_ns=0)
    with open_log(path) as r:
        assert r.message_count == 1


def test_adding_a_topic_twice_returns_its_channel_and_another_type_is_refused(tmp_path):
    with McapWriter(tmp_path / "a.mcap") as w:
        ch = w.add_channel("/d", DETECTION)
        assert w.add_channel("/d", DETECTION) == ch
        with pytest.raises(LogWriteError, match="/d has type"):
            w.add_channel("/d", "hil_msgs/msg/UavState")
        with pytest.raises(UnknownTypeError):
            w.add_channel("/x", "nope_msgs/msg/Nope")


def test_bad_writes_are_one_line_errors(tmp_path):
    w = McapWriter(tmp_path / "a.mcap")
    with pytest.raises(LogWriteError, match="not open"):
        w.add_channel("/d", DETECTION)
    with w:
        data = encode(new(DETECTION), DETECTION)
        with pytest.raises(LogWriteError, match="no channel"):
            w.write("/nope", data, log_time_ns=0, publish_time_ns=0)
        ch = w.add_channel("/d", DETECTION)
        with pytest.raises(LogWriteError, match="log_time_ns=-1"):
            w.write(ch, data, log_time_ns=-1, publish_time_ns=0)
        with pytest.raises(LogWriteError, match="channel id 99"):
            w.write(99, data, log_time_ns=0, publish_time_ns=0)
        with pytest.raises(LogWriteError, match="metadata"):
            w.write_metadata("m", {"k": 1})  # type: ignore[dict-item]


def test_write_message_numbers_each_channel_from_one(tmp_path):
    path = tmp_path / "a.mcap"
    data = encode(new(DETECTION), DETECTION)
    with McapWriter(path) as w:
        for t in range(3):
            w.write_message("/a", DETECTION, data, t, t)
            w.write_message("/b", DETECTION, data, t, t)
    with open_log(path) as r:
        seqs = [(m.topic, m.sequence) for m in r.messages()]
    assert seqs == [("/a", 1), ("/b", 1), ("/a", 2), ("/b", 2), ("/a", 3), ("/b", 3)]


def test_a_writer_left_by_an_exception_still_closes_a_readable_file(tmp_path):
    path = tmp_path / "a.mcap"
    data = encode(new(DETECTION), DETECTION)

    def record_then_fail():
        with McapWriter(path) as w:
            w.write_message("/a", DETECTION, data, 1, 1)
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError):
        record_then_fail()
    with open_log(path) as r:
        assert not r.truncated
        assert r.message_count == 1


# --- crash safety: the chunk bounds --------------------------------------------------


def chunk_indexes(path):
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return summary.chunk_indexes


def test_no_chunk_spans_a_second_of_log_time_and_each_is_on_disk_when_closed(tmp_path):
    path = tmp_path / "a.mcap"
    data = encode(new(DETECTION), DETECTION)
    sizes = []
    with McapWriter(path, chunk_wall_s=None) as w:
        # Log time 0.3 s a step, out of order within a step as hil land's outputs are.
        for i in range(20):
            t = i * 300_000_000
            w.write_message("/a", DETECTION, data, t + 100_000_000, t)
            w.write_message("/b", DETECTION, data, t, t)
            sizes.append((w.chunks_closed, path.stat().st_size))
    spans = [(c.message_start_time, c.message_end_time) for c in chunk_indexes(path)]
    assert len(spans) > 3
    assert all(end - start < 1_000_000_000 for start, end in spans)
    # A closed chunk is in the file at once (not held in a buffer until close).
    grown = [size for closed, size in sizes if closed]
    assert grown == sorted(grown)
    assert grown[0] > 0
    for closed, size in sizes:
        if closed:
            assert size >= chunk_indexes(path)[closed - 1].chunk_start_offset


def test_a_quiet_writer_still_closes_its_chunk_on_the_wall_clock(tmp_path):
    path = tmp_path / "a.mcap"
    data = encode(new(DETECTION), DETECTION)
    with McapWriter(path, chunk_wall_s=0.05) as w:
        w.write_message("/a", DETECTION, data, 5, 5)
        header_only = path.stat().st_size
        deadline = time.monotonic() + 30
        while w.chunks_closed == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert w.chunks_closed == 1  # no more messages came: the timer closed it
        assert path.stat().st_size > header_only
        w.write_message("/a", DETECTION, data, 6, 6)
    with open_log(path) as r:
        assert [m.log_time_ns for m in r.messages()] == [5, 6]


def test_the_size_bound_still_closes_chunks(tmp_path):
    path = tmp_path / "a.mcap"
    data = encode(new(DETECTION), DETECTION)
    with McapWriter(path, chunk_size=300, chunk_log_s=None, chunk_wall_s=None) as w:
        for i in range(30):
            w.write_message("/a", DETECTION, data, i, i)
    indexes = chunk_indexes(path)
    assert len(indexes) > 5
    # The first chunk also holds the schema and the channel (with its QoS metadata).
    assert all(c.uncompressed_size <= 300 + 31 + len(data) for c in indexes[1:])
    assert indexes[0].uncompressed_size <= 300 + 31 + len(data) + 2000


def test_the_header_and_metadata_are_on_disk_as_soon_as_the_file_opens(tmp_path):
    path = tmp_path / "a.mcap"
    with McapWriter(path, metadata={"seed": "7"}):
        raw = path.read_bytes()
        assert raw.startswith(b"\x89MCAP0\r\n")
        assert b"seed" in raw


def test_without_time_bounds_the_file_is_what_the_mcap_writer_writes(tmp_path, kit):
    # Converters pass no time bounds: the layout (and the bytes) then depend on the
    # messages alone, as before the bounds existed.
    from mcap.writer import CompressionType, Writer

    from hil import __version__

    ours, theirs = tmp_path / "ours.mcap", tmp_path / "theirs.mcap"
    stream = []
    for i in range(30):
        for offset, (topic, typename) in enumerate(kit.TOPICS.items()):
            msg = kit.sample(typename, i, i * kit.STEP_NS)
            stream.append((topic, typename, encode(msg, typename), i * kit.STEP_NS + offset))
    with McapWriter(ours, chunk_size=700, chunk_log_s=None, chunk_wall_s=None, fsync=False) as w:
        for topic, typename, data, t in stream:
            w.write_message(topic, typename, data, t, t)
    with theirs.open("wb") as f:
        mw = Writer(f, chunk_size=700, compression=CompressionType.ZSTD)
        mw.start(profile="ros2", library=f"hil {__version__}")
        schemas, channels, seqs = {}, {}, {}
        for topic, typename, data, t in stream:
            if topic not in channels:
                if typename not in schemas:
                    schemas[typename] = mw.register_schema(
                        typename, "ros2msg", msgdef(typename).encode()
                    )
                meta = {
                    "offered_qos_profiles": dump_profiles([HIL_PROFILE]),
                    "topic_type_hash": rihs01(typename),
                }
                channels[topic] = mw.register_channel(topic, "cdr", schemas[typename], meta)
            seqs[topic] = seqs.get(topic, 0) + 1
            mw.add_message(channels[topic], t, data, t, seqs[topic])
        mw.finish()
    assert ours.read_bytes() == theirs.read_bytes()


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"chunk_log_s": 0.0}, "chunk_log_s=0.0"),
        ({"chunk_wall_s": -1.0}, "chunk_wall_s=-1.0"),
        ({"chunk_log_s": float("nan")}, "chunk_log_s=nan"),
        ({"chunk_wall_s": 1e300}, "chunk_wall_s=1e"),
    ],
)
def test_bad_chunk_bounds_are_one_line_errors(tmp_path, kwargs, needle):
    with pytest.raises(LogWriteError, match=needle):
        McapWriter(tmp_path / "a.mcap", **kwargs)
    assert not (tmp_path / "a.mcap").exists()
