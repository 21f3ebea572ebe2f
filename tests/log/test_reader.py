"""`open_log`: formats, windows, ordering, metadata, strictness."""

from __future__ import annotations

import pytest
from rosbags.highlevel import AnyReader

from hil.log import LogProblemError, NotALogError, convert, open_log
from hil.log.formats import detect_format
from hil.msgs import DETECTION, decode


@pytest.fixture(scope="module")
def logs(tmp_path_factory, kit):
    root = tmp_path_factory.mktemp("logs")
    paths = {"mcap": root / "a.mcap"}
    kit.write_good(paths["mcap"])
    paths["rosbag1"] = root / "a.bag"
    convert(paths["mcap"], paths["rosbag1"])
    paths["rosbag2-sqlite3"] = root / "a_sqlite"
    convert(paths["mcap"], paths["rosbag2-sqlite3"])
    paths["rosbag2-mcap"] = root / "a_mcapbag"
    convert(paths["mcap"], paths["rosbag2-mcap"], storage="mcap")
    return paths


@pytest.mark.parametrize("fmt", ["mcap", "rosbag1", "rosbag2-sqlite3", "rosbag2-mcap"])
def test_every_format_reads_the_same_topics_types_times_and_bytes(logs, fmt, kit):
    with open_log(logs["mcap"]) as ref, open_log(logs[fmt]) as r:
        assert r.format == fmt
        assert r.topics == kit.TOPICS
        assert (r.start_ns, r.end_ns) == (ref.start_ns, ref.end_ns)
        assert r.message_counts == ref.message_counts
        got = [(m.topic, m.typename, m.log_time_ns, m.data) for m in r.messages()]
        want = [(m.topic, m.typename, m.log_time_ns, m.data) for m in ref.messages()]
        assert got == want
        assert not r.problems
        assert not r.truncated


def test_a_ros1_bag_carries_ros1_names_and_noetic_headers(logs):
    from rosbags.rosbag1 import Reader

    with Reader(logs["rosbag1"]) as r:
        conn = next(c for c in r.connections if c.topic == "/hil/detection")
        assert "MSG: std_msgs/Header" in conn.msgdef.data
        assert "uint32 seq" in conn.msgdef.data
    raw = logs["rosbag1"].read_bytes()
    assert b"type=hil_msgs/Detection" in raw


def test_a_ros2_bag_we_write_opens_with_rosbags_anyreader(logs, kit):
    for fmt in ("rosbag2-sqlite3", "rosbag2-mcap"):
        with AnyReader([logs[fmt]]) as r:
            assert {c.topic: c.msgtype for c in r.connections} == kit.TOPICS
            n = 0
            for conn, timestamp, raw in r.messages():
                msg = r.deserialize(raw, conn.msgtype)
                if conn.msgtype == DETECTION:
                    i = msg.frame_seq // 4
                    assert msg.xmin == float(i)
                    assert timestamp == i * kit.STEP_NS + 1
                n += 1
            assert n == kit.PER_TOPIC * len(kit.TOPICS)


def test_metadata_survives_mcap_and_ros2_bags(logs):
    for fmt in ("mcap", "rosbag2-sqlite3", "rosbag2-mcap"):
        with open_log(logs[fmt]) as r:
            assert r.metadata == {"hil": {"seed": "7"}}, fmt


@pytest.mark.parametrize("fmt", ["mcap", "rosbag1", "rosbag2-sqlite3"])
def test_a_window_is_half_open_and_topics_filter(logs, fmt, kit):
    start, stop = 2 * kit.STEP_NS + 1, 5 * kit.STEP_NS + 1
    with open_log(logs[fmt]) as r:
        got = [(m.topic, m.log_time_ns) for m in r.messages(["/hil/detection"], start, stop)]
        assert got == [("/hil/detection", i * kit.STEP_NS + 1) for i in (2, 3, 4)]
        assert list(r.messages(["/not/there"])) == []


def test_messages_come_in_log_time_order_even_when_stored_out_of_order(corpus):
    with open_log(corpus["unsorted"]) as r:
        times = [m.log_time_ns for m in r.messages()]
        frames = [m.decode().frame_seq for m in r.messages()]
    assert times == [10, 10, 20, 30]
    assert frames == [4, 12, 8, 0]  # ties keep the stored order


def test_unchunked_messages_read_in_log_time_order(corpus):
    with open_log(corpus["unchunked"]) as r:
        assert [m.log_time_ns for m in r.messages()] == [3, 4, 5]
        assert r.start_ns == 3
        assert r.end_ns == 6


def test_validated_messages_carry_their_decoded_message(logs):
    with open_log(logs["mcap"]) as r:
        m = next(iter(r.messages(["/hil/detection"])))
        assert m.msg is not None
        assert m.decode() is m.msg
        assert decode(m.data, DETECTION).frame_seq == m.msg.frame_seq
    with open_log(logs["mcap"], validate=False) as r:
        m = next(iter(r.messages(["/hil/detection"])))
        assert m.msg is None
        assert m.decode().frame_seq == 0


def test_the_format_is_found_from_the_contents_and_a_bag_folder_from_its_metadata(logs, tmp_path):
    renamed = tmp_path / "log.bin"
    renamed.write_bytes(logs["mcap"].read_bytes())
    assert detect_format(renamed) == "mcap"
    assert detect_format(logs["rosbag2-sqlite3"] / "metadata.yaml") == "rosbag2-sqlite3"
    with pytest.raises(NotALogError, match="SQLite"):
        detect_format(next(logs["rosbag2-sqlite3"].glob("*.db3")))


def test_a_closed_reader_refuses_to_read(logs):
    from hil.log import LogError

    r = open_log(logs["mcap"])
    r.close()
    with pytest.raises(LogError, match="closed"):
        list(r.messages())


def test_strict_mode_raises_at_the_first_problem(corpus):
    with (
        pytest.raises(LogProblemError, match="undecodable"),
        open_log(corpus["undecodable"], strict=True) as r,
    ):
        list(r.messages())
    with pytest.raises(LogProblemError, match="truncated"):
        open_log(corpus["cut_chunk"], strict=True)
