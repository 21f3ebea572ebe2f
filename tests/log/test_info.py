"""`log_info`: exactly what it counts per topic."""

from __future__ import annotations

import json

import pytest

from hil.log import log_info


def test_info_counts_rate_gap_and_no_problems_on_a_healthy_log(tmp_path, kit):
    path = tmp_path / "a.mcap"
    kit.write_good(path)
    info = log_info(path)
    assert info.format == "mcap"
    assert not info.truncated
    assert info.problem_count == 0
    assert info.message_count == kit.PER_TOPIC * len(kit.TOPICS)
    assert info.start_ns == 0
    assert info.end_ns == (kit.PER_TOPIC - 1) * kit.STEP_NS + 3
    by_topic = {t.topic: t for t in info.topics}
    det = by_topic["/hil/detection"]
    assert det.count == kit.PER_TOPIC
    assert det.rate_hz == pytest.approx(8.0)
    assert det.largest_gap_s == pytest.approx(0.125)
    assert (det.out_of_order, det.duplicate_stamps) == (0, 0)
    assert (det.lost, det.lost_source) == (0, "mcap-sequence")
    assert info.metadata == {"hil": {"seed": "7"}}
    json.dumps(info.to_json())


def test_info_counts_stamps_going_backwards_and_duplicates(corpus):
    [t] = log_info(corpus["stamps"]).topics
    assert (t.out_of_order, t.duplicate_stamps) == (1, 1)


def test_info_counts_mcap_sequence_gaps_as_lost_messages(corpus):
    [t] = log_info(corpus["seq_gaps"]).topics
    assert (t.lost, t.lost_source) == (3, "mcap-sequence")


def test_info_estimates_losses_from_frame_seq_steps_without_mcap_sequences(tmp_path, kit):
    from hil.log import McapWriter
    from hil.msgs import DETECTION, encode

    path = tmp_path / "f.mcap"
    # Processed frames every 4th or 3rd camera frame, with a gap of 8 (one lost) and 12.
    frames = [0, 4, 8, 11, 15, 23, 27, 39]
    with McapWriter(path) as w:
        ch = w.add_channel("/hil/detection", DETECTION)
        for i, fs in enumerate(frames):
            msg = kit.sample(DETECTION, 0, i)
            msg.frame_seq = fs
            w.write(ch, encode(msg, DETECTION), log_time_ns=i, publish_time_ns=i)
    [t] = log_info(path).topics
    assert (t.lost, t.lost_source) == (3, "frame_seq")


def test_info_of_a_bag_counts_header_seq_gaps(tmp_path, kit):
    from hil.log import convert

    path = tmp_path / "a.mcap"
    kit.write_good(path)
    convert(path, tmp_path / "a.bag")
    by_topic = {t.topic: t for t in log_info(tmp_path / "a.bag").topics}
    # The writer fills header.seq (the MCAP sequence); ROS 1's gaps are counted by it.
    assert (by_topic["/hil/detection"].lost, by_topic["/hil/detection"].lost_source) == (
        0,
        "header-seq",
    )
    assert by_topic["/camera/image/compressed"].lost == 0
    assert by_topic["/camera/image/compressed"].lost_source == "header-seq"


def test_info_counts_log_times_stored_backwards_for_headerless_types(tmp_path):
    from hil.log import McapWriter
    from hil.msgs import CLOCK, encode, new, time_msg

    path = tmp_path / "c.mcap"
    with McapWriter(path) as w:
        ch = w.add_channel("/clock", CLOCK)
        for t in [1, 3, 2, 2, 4]:
            w.write(
                ch, encode(new(CLOCK, clock=time_msg(t)), CLOCK), log_time_ns=t, publish_time_ns=t
            )
    [t] = log_info(path).topics
    assert (t.out_of_order, t.duplicate_stamps) == (1, 1)
    assert t.lost is None
