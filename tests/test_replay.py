"""Open-loop replay of recorded logs through the current pipeline."""

import contextlib
import io
import json
import textwrap

import pytest

from hil import topics
from hil.cli import main
from hil.log.conversion import convert
from hil.log.errors import TopicMapError
from hil.log.reader import open_log
from hil.log.writer import McapWriter
from hil.replay import REPLAY_PREFIX, replay

pytestmark = pytest.mark.slow

SCENARIO = """
name = "short"
[platform]
motion = "linear"
speed_mps = 0.3
[render]
jpeg_quality = 60
[run]
timeout_s = 3.0
"""


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A short landing recorded by `hil land --record`, and its land JSON."""
    root = tmp_path_factory.mktemp("rec")
    scenario = root / "short.toml"
    scenario.write_text(textwrap.dedent(SCENARIO))
    log = root / "run.mcap"
    args = ["land", "--scenario", str(scenario), "--seed", "3", "--record", str(log), "--json"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(args)
    assert code == 1  # 3 s is too short to land: the verdict fails, the log is whole
    return log, json.loads(out.getvalue())


def filtered(src, dst, keep):
    with open_log(src) as reader, McapWriter(dst, metadata=reader.metadata["hil"]) as writer:
        for msg in reader.messages(topics=keep):
            writer.write_message(
                msg.topic, msg.typename, msg.data, msg.log_time_ns, msg.publish_time_ns
            )
    return dst


def rewrite(src, dst, edit):
    """Copy a log message by message; ``edit(msg)`` gives new bytes, or None to keep them."""
    with open_log(src) as reader, McapWriter(dst, metadata=reader.metadata["hil"]) as writer:
        for msg in reader.messages():
            data = edit(msg)
            data = msg.data if data is None else data
            writer.write_message(
                msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns
            )
    return dst


def test_replaying_a_recorded_run_reproduces_its_digest_with_zero_divergent_frames(recorded):
    log, land = recorded
    results = [replay(log) for _ in range(3)]
    assert {r.digest for r in results} == {land["digest"]}
    for r in results:
        assert r.frames_processed == land["frames_processed"]
        assert r.compared_frames == r.frames_processed
        assert r.divergent_frames == 0
        assert r.first_divergence is None


def test_paced_replay_at_rate_1_gives_the_lockstep_digest(recorded):
    log, land = recorded
    paced = replay(log, rate=1.0)
    assert paced.digest == land["digest"]
    assert paced.wall_s >= 2.5  # about 3 s of stream time at real time


def test_the_same_run_as_ros1_and_ros2_bags_replays_to_the_same_digest(recorded, tmp_path):
    log, land = recorded
    bag1 = tmp_path / "run.bag"
    bag2 = tmp_path / "run_ros2"
    convert(log, bag1)
    convert(log, bag2)
    # ROS 1 bags carry no metadata records: the controller's speed is given.
    assert replay(bag1, speed_mps=1.0).digest == land["digest"]
    assert replay(bag2).digest == land["digest"]


def test_a_log_without_recorded_outputs_is_scheduled_like_the_runner(recorded, tmp_path):
    log, land = recorded
    bare = filtered(log, tmp_path / "bare.mcap", [topics.CAMERA_IMAGE, topics.UAV_STATE])
    result = replay(bare)
    assert result.compared_frames == 0
    assert result.frames_processed == land["frames_processed"]
    assert result.digest == land["digest"]


def test_a_window_replays_only_its_frames_and_reports_where_it_diverges(recorded):
    log, _ = recorded
    result = replay(log, start_s=1.0, end_s=2.0)
    assert result.frames_processed == 8  # ticks 1.000 .. 1.875 s
    assert result.compared_frames == result.frames_processed


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_expect_digest_exits_1_on_a_mismatch_and_0_on_a_match(recorded, capsys):
    log, land = recorded
    code, _, err = run_cli(capsys, "replay", str(log), "--expect-digest", "0" * 64)
    assert code == 1
    assert "digest mismatch" in err
    code, out, _ = run_cli(capsys, "replay", str(log), "--expect-digest", land["digest"], "--json")
    assert code == 0
    payload = json.loads(out)
    for key in ("frames", "frames_processed", "digest", "divergent_frames", "first_divergence"):
        assert key in payload


def test_a_log_without_a_camera_topic_is_a_one_line_error(recorded, tmp_path, capsys):
    log, _ = recorded
    no_camera = filtered(log, tmp_path / "nocam.mcap", [topics.UAV_STATE, topics.DETECTION])
    code, out, err = run_cli(capsys, "replay", str(no_camera))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith("error: ")
    assert "camera" in err


def test_a_topic_map_naming_a_missing_topic_is_a_one_line_error(recorded, tmp_path, capsys):
    log, _ = recorded
    tmap = tmp_path / "map.toml"
    tmap.write_text('[topics]\ncamera = "/dji/video"\n')
    code, _, err = run_cli(capsys, "replay", str(log), "--topic-map", str(tmap))
    assert code == 2
    assert err.count("\n") == 1
    assert "/dji/video" in err
    assert "map.toml" in err


def test_replay_out_writes_the_replayed_outputs_beside_the_recorded_ones(
    recorded, tmp_path, capsys
):
    log, _ = recorded
    out = tmp_path / "side.mcap"
    code, _, _ = run_cli(capsys, "replay", str(log), "--out", str(out))
    assert code == 0
    with open_log(out) as reader:
        assert topics.FLIGHT_CONTROL in reader.topics
        assert "/replay" + topics.FLIGHT_CONTROL in reader.topics
        counts = reader.message_counts
    assert counts["/replay" + topics.FLIGHT_CONTROL] == counts[topics.FLIGHT_CONTROL]


def test_a_full_30_fps_recording_replays_to_the_run_digest_with_or_without_outputs(
    tmp_path, capsys
):
    scenario = tmp_path / "short.toml"
    scenario.write_text(textwrap.dedent(SCENARIO).replace("timeout_s = 3.0", "timeout_s = 1.5"))
    log = tmp_path / "all.mcap"
    code = main(
        ["land", "--scenario", str(scenario), "--record", str(log), "--all-frames", "--json"]
    )
    land = json.loads(capsys.readouterr()[0])
    assert code == 1
    with open_log(log) as reader:
        assert reader.message_counts[topics.CAMERA_IMAGE] == 46  # frames 0..45 in [0, 1.5 s]
        assert reader.message_counts[topics.FLIGHT_CONTROL] == land["frames_processed"]
    full = replay(log)
    assert full.frames == 46
    assert full.digest == land["digest"]
    assert full.divergent_frames == 0
    bare = filtered(log, tmp_path / "bare.mcap", [topics.CAMERA_IMAGE, topics.UAV_STATE])
    scheduled = replay(bare)
    assert scheduled.frames_processed == land["frames_processed"]
    assert scheduled.digest == land["digest"]


def test_recording_every_frame_does_not_change_the_run(tmp_path, capsys):
    scenario = tmp_path / "short.toml"
    scenario.write_text(textwrap.dedent(SCENARIO).replace("timeout_s = 3.0", "timeout_s = 1.5"))
    digests = []
    for extra in ([], ["--record", str(tmp_path / "a.mcap"), "--all-frames"]):
        main(["land", "--scenario", str(scenario), "--json", *extra])
        digests.append(json.loads(capsys.readouterr()[0])["digest"])
    assert digests[0] == digests[1]


def corrupted_copy(src, dst, bad_topic, index):
    """Copy a log, replacing the ``index``-th message of ``bad_topic`` with bytes that do
    not decode."""
    seen = 0
    with open_log(src) as reader, McapWriter(dst, metadata=reader.metadata["hil"]) as writer:
        for msg in reader.messages():
            data = msg.data
            if msg.topic == bad_topic:
                if seen == index:
                    data = data[:4] + b"\xff\xff\xff\x7f" + b"\x00" * 3
                seen += 1
            writer.write_message(
                msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns
            )
    return dst


def test_a_message_that_does_not_decode_is_counted_and_skipped_and_the_rest_replays(
    recorded, tmp_path, capsys
):
    log, land = recorded
    bad = corrupted_copy(log, tmp_path / "bad.mcap", topics.CAMERA_IMAGE, 3)
    result = replay(bad)
    assert result.problems == 1
    assert result.frames == land["frames_processed"] - 1
    assert result.frames_processed == land["frames_processed"] - 1
    code, out, err = run_cli(capsys, "replay", str(bad), "--json")
    assert code == 0
    assert json.loads(out)["problems"] == 1
    code, out, err = run_cli(capsys, "replay", str(bad), "--strict")
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith("error: ")


def test_topics_limits_what_is_read_and_compared_and_must_keep_camera_and_telemetry(
    recorded, capsys
):
    log, land = recorded
    keep = ",".join([topics.CAMERA_IMAGE, topics.UAV_STATE, topics.FLIGHT_CONTROL])
    code, out, _ = run_cli(capsys, "replay", str(log), "--topics", keep, "--json")
    payload = json.loads(out)
    assert code == 0
    assert payload["digest"] == land["digest"]
    assert payload["compared_frames"] == payload["frames_processed"]
    code, _, err = run_cli(capsys, "replay", str(log), "--topics", topics.UAV_STATE)
    assert code == 2
    assert topics.CAMERA_IMAGE in err


@pytest.fixture(scope="module")
def raw_recorded(tmp_path_factory):
    """Half a second recorded with raw bgr8 frames, and its land JSON."""
    root = tmp_path_factory.mktemp("raw")
    scenario = root / "raw.toml"
    scenario.write_text("[run]\ntimeout_s = 0.5\n")
    log = root / "raw.mcap"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(["land", "--scenario", str(scenario), "--record", str(log), "--json"])
    return log, json.loads(out.getvalue())


def test_a_raw_image_recording_replays_to_the_run_digest(raw_recorded):
    log, land = raw_recorded
    with open_log(log) as reader:
        assert reader.topics[topics.CAMERA_IMAGE_RAW] == "sensor_msgs/msg/Image"
    result = replay(log)
    assert result.frames_processed == land["frames_processed"] > 0
    assert result.digest == land["digest"]
    assert result.divergent_frames == 0


def test_raw_images_of_a_bad_encoding_or_too_few_bytes_are_counted_or_fatal_with_strict(
    raw_recorded, tmp_path, capsys
):
    from hil.msgs.cdr import encode

    log, land = raw_recorded
    seen = []

    def damage(msg):
        if msg.topic != topics.CAMERA_IMAGE_RAW:
            return None
        seen.append(msg)
        image = msg.decode()
        if len(seen) == 1:
            image.encoding = "yuv422"
        elif len(seen) == 2:
            image.data = image.data[: image.step * (image.height - 1)]  # a row short
        return encode(image, msg.typename)

    bad = rewrite(log, tmp_path / "badraw.mcap", damage)
    result = replay(bad)
    assert result.problems == 2
    assert result.frames_processed == land["frames_processed"] - 2
    assert result.recorded_not_replayed == 2
    code, _, err = run_cli(capsys, "replay", str(bad), "--strict")
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith("error: ")
    assert "image encoding 'yuv422' is not one of bgr8, rgb8, mono8" in err


def test_a_log_without_telemetry_is_a_one_line_error(raw_recorded, tmp_path, capsys):
    log, _ = raw_recorded
    blind = filtered(log, tmp_path / "blind.mcap", [topics.CAMERA_IMAGE_RAW, topics.DETECTION])
    # The topic map's check names the missing topic before the replay looks for it.
    with pytest.raises(TopicMapError, match=r"topics\.telemetry: expected topic /uav/state"):
        replay(blind)
    code, out, err = run_cli(capsys, "replay", str(blind))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert topics.UAV_STATE in err


def stamps_processed(log, **kwargs):
    seqs = []
    replay(log, on_step=lambda result, *_: seqs.append(result.frame_seq), **kwargs)
    return seqs


@pytest.fixture(scope="module")
def all_frames(tmp_path_factory):
    """A 2 s recording of every 30 FPS frame, and the same log without outputs."""
    root = tmp_path_factory.mktemp("all")
    scenario = root / "short.toml"
    scenario.write_text(textwrap.dedent(SCENARIO).replace("timeout_s = 3.0", "timeout_s = 2.0"))
    log = root / "all.mcap"
    main(["land", "--scenario", str(scenario), "--record", str(log), "--all-frames"])
    bare = filtered(log, root / "bare.mcap", [topics.CAMERA_IMAGE, topics.UAV_STATE])
    return log, bare


@pytest.mark.parametrize(("start", "end"), [(None, None), (1.01, None), (None, 1.05), (0.3, 1.3)])
def test_a_log_without_outputs_selects_the_live_loops_frames_in_any_window(all_frames, start, end):
    log, bare = all_frames
    live = stamps_processed(log, start_s=start, end_s=end)
    scheduled = stamps_processed(bare, start_s=start, end_s=end)
    assert live == scheduled
    assert live


@pytest.mark.parametrize("shift_ns", [-1_000_000, 1_000_000])
def test_telemetry_not_stamped_at_the_frame_still_pairs_with_the_newest_earlier_state(
    all_frames, tmp_path, shift_ns
):
    _, bare = all_frames
    shifted = tmp_path / "shifted.mcap"
    from hil.msgs.cdr import encode, time_msg

    with open_log(bare) as reader, McapWriter(shifted, metadata=reader.metadata["hil"]) as w:
        for msg in reader.messages():
            data = msg.data
            if msg.topic == topics.UAV_STATE:
                state = msg.decode()
                state.header.stamp = time_msg(stamp_of(state) + shift_ns)
                data = encode(state, msg.typename)
            w.write_message(msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns)
    result = replay(shifted)
    expected = stamps_processed(bare)
    lost = 1 if shift_ns > 0 else 0  # the first frame has no state before it
    assert result.frames_without_telemetry == lost
    assert result.frames_processed == len(expected) - lost


def stamp_of(msg):
    from hil.msgs.cdr import stamp_ns

    return stamp_ns(msg.header)


def test_a_frame_with_unusable_image_bytes_is_counted_and_the_rest_replays(
    recorded, tmp_path, capsys
):
    from hil.msgs.cdr import encode

    log, land = recorded
    seen = []

    def halve_the_fifth_image(msg):
        if msg.topic != topics.CAMERA_IMAGE:
            return None
        seen.append(msg)
        if len(seen) != 5:
            return None
        image = msg.decode()
        image.data = image.data[: len(image.data) // 2]
        return encode(image, msg.typename)

    bad = rewrite(log, tmp_path / "badjpeg.mcap", halve_the_fifth_image)
    result = replay(bad)
    assert result.problems == 1
    assert result.frames_processed == land["frames_processed"] - 1
    assert result.recorded_not_replayed == 1
    code, _, err = run_cli(capsys, "replay", str(bad), "--strict")
    assert code == 2
    assert err.count("\n") == 1


def test_a_recording_in_another_camera_profile_replays_without_divergence(tmp_path, capsys):
    scenario = tmp_path / "s43.toml"
    scenario.write_text(
        '[camera]\nprofile = "mavic-air-4x3"\n[render]\njpeg_quality = 70\n[run]\ntimeout_s = 1.5\n'
    )
    log = tmp_path / "s43.mcap"
    main(["land", "--scenario", str(scenario), "--record", str(log), "--json"])
    land = json.loads(capsys.readouterr()[0])
    result = replay(log)
    assert result.divergent_frames == 0
    assert result.digest == land["digest"]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--start", "inf"], "--start"),
        (["--start", "2", "--end", "1"], "--end"),
        (["--start", "100"], "window"),
    ],
)
def test_bad_windows_are_one_line_errors(recorded, capsys, argv, fragment):
    log, _ = recorded
    code, out, err = run_cli(capsys, "replay", str(log), *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert fragment in err


def test_out_onto_the_replayed_log_is_refused_and_the_log_is_kept(recorded, tmp_path, capsys):
    log, _ = recorded
    copy = tmp_path / "copy.mcap"
    copy.write_bytes(log.read_bytes())
    size = copy.stat().st_size
    code, _, err = run_cli(capsys, "replay", str(copy), "--out", str(copy), "--force")
    assert code == 2
    assert "--out" in err
    assert copy.stat().st_size == size


def decoded_outputs(path):
    """Every output message of a log, by topic and capture stamp, decoded by the mcap
    library's own ROS 2 decoder (not hil's)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, dict[int, object]] = {}
    with open(path, "rb") as f:
        for _, channel, _, msg in make_reader(
            f, decoder_factories=[DecoderFactory()]
        ).iter_decoded_messages():
            if channel.topic.removeprefix(REPLAY_PREFIX) in topics.DIGEST_TOPICS:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                out.setdefault(channel.topic, {})[stamp] = msg
    return out


def first_field_difference(a, b, prefix=""):
    """The first field, in the message definition's order, where two messages differ."""
    if hasattr(a, "__slots__"):
        for name in a.__slots__:
            found = first_field_difference(getattr(a, name), getattr(b, name), f"{prefix}{name}.")
            if found is not None:
                return found
        return None
    return None if a == b else (prefix.rstrip("."), a, b)


def expected_divergence(recorded, replayed):
    """Divergent frames per topic and the first difference, frame by frame in stamp
    order and within a frame in digest order, from two decoded output sets."""
    by_topic = dict.fromkeys(topics.DIGEST_TOPICS, 0)
    frames, first = set(), None
    for stamp in sorted(replayed[topics.FLIGHT_CONTROL]):
        for topic in topics.DIGEST_TOPICS:
            diff = first_field_difference(recorded[topic][stamp], replayed[topic][stamp])
            if diff is None:
                continue
            by_topic[topic] += 1
            frames.add(stamp)
            if first is None:
                seq = replayed[topic][stamp].frame_seq
                first = {"stamp_ns": stamp, "frame_seq": seq, "topic": topic}
                first.update(zip(("field", "recorded", "replayed"), diff, strict=True))
    return len(frames), by_topic, first


def test_fail_on_divergence_reports_the_first_differing_field_and_the_count_per_topic(
    recorded, tmp_path, capsys
):
    log, _ = recorded
    side = tmp_path / "side.mcap"
    code, out, err = run_cli(
        capsys, "replay", str(log), "--speed", "0.5", "--fail-on-divergence", "--json",
        "--out", str(side),
    )  # fmt: skip
    assert code == 1
    assert "divergent" in err
    payload = json.loads(out)
    # An independent decode of the recorded outputs and of the replayed ones beside them.
    decoded = decoded_outputs(side)
    recorded_out = {t: decoded[t] for t in topics.DIGEST_TOPICS}
    replayed_out = {t: decoded[REPLAY_PREFIX + t] for t in topics.DIGEST_TOPICS}
    frames, by_topic, first = expected_divergence(recorded_out, replayed_out)
    assert frames > 0
    assert payload["divergent_frames"] == frames
    assert payload["divergent_by_topic"] == by_topic
    assert payload["first_divergence"] == first
    code, _, _ = run_cli(capsys, "replay", str(log), "--fail-on-divergence")
    assert code == 0


def test_a_tampered_recording_diverges_exactly_where_it_was_changed(recorded, tmp_path):
    """Change one field in frames 4, 6 and 8 of the recording's outputs: the replay
    names frame 4's flight command first (digest order), with both values."""
    from hil.msgs.cdr import encode

    log, _ = recorded
    tampered = tmp_path / "tampered.mcap"
    changes = {
        (topics.FLIGHT_CONTROL, 4): ("vertical_throttle", 9.5),
        (topics.GIMBAL_ROTATION, 4): ("pitch", -12.5),
        (topics.GIMBAL_ROTATION, 6): ("pitch", -13.5),
        (topics.DETECTION, 8): ("confidence", 0.125),
    }
    counts: dict[str, int] = {}
    stamps: dict[int, tuple[int, int]] = {}
    with open_log(log) as reader, McapWriter(tampered, metadata=reader.metadata["hil"]) as w:
        for msg in reader.messages():
            data = msg.data
            if msg.topic in topics.DIGEST_TOPICS:
                index = counts.get(msg.topic, 0)
                counts[msg.topic] = index + 1
                change = changes.get((msg.topic, index))
                if change is not None:
                    decoded = msg.decode()
                    stamps[index] = (stamp_of(decoded), int(decoded.frame_seq))
                    original = getattr(decoded, change[0])
                    setattr(decoded, change[0], change[1])
                    data = encode(decoded, msg.typename)
                    if (msg.topic, index) == (topics.FLIGHT_CONTROL, 4):
                        replayed_value = original
            w.write_message(msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns)
    result = replay(tampered)
    assert result.compared_frames == result.frames_processed
    assert result.divergent_frames == 3
    assert result.divergent_by_topic == {
        topics.DETECTION: 1,
        topics.TARGET_ESTIMATE: 0,
        topics.FLIGHT_CONTROL: 1,
        topics.GIMBAL_ROTATION: 2,
    }
    first = result.first_divergence
    assert first is not None
    assert (first.stamp_ns, first.frame_seq) == stamps[4]
    assert (first.topic, first.field) == (topics.FLIGHT_CONTROL, "vertical_throttle")
    assert (first.recorded, first.replayed) == (9.5, replayed_value)
    assert replayed_value != 9.5


def test_replay_counts_camera_frames_lost_from_the_sequence_numbers_as_hil_info_does(
    recorded, tmp_path
):
    """Three camera frames cut out of the recording, their neighbours' numbers kept:
    the MCAP's replay counts 3 lost from its ``sequence``, the ROS 1 bag's from
    ``header.seq`` (the bag writer fills it from the sequence), each equal to
    ``hil info``'s count of the camera topic, with the same ``lost_source``."""
    from hil.log import log_info

    log, _ = recorded
    cut = tmp_path / "cut.mcap"
    dropped = {10, 11, 12}
    with open_log(log) as reader, McapWriter(cut, metadata=reader.metadata["hil"]) as writer:
        channels: dict[str, int] = {}
        for msg in reader.messages():
            if msg.topic == topics.CAMERA_IMAGE and msg.sequence in dropped:
                continue
            if msg.topic not in channels:
                channels[msg.topic] = writer.add_channel(msg.topic, msg.typename)
            writer.write(
                channels[msg.topic],
                msg.data,
                log_time_ns=msg.log_time_ns,
                publish_time_ns=msg.publish_time_ns,
                sequence=msg.sequence,
            )
    bag = tmp_path / "cut.bag"
    convert(cut, bag)
    for path, source in ((log, "mcap-sequence"), (cut, "mcap-sequence"), (bag, "header-seq")):
        result = replay(path, speed_mps=1.0)
        [camera] = [t for t in log_info(path).topics if t.topic == topics.CAMERA_IMAGE]
        expected = 0 if path == log else len(dropped)
        assert (result.frames_lost, result.lost_source) == (expected, source), path
        assert (camera.lost, camera.lost_source) == (result.frames_lost, result.lost_source)
        assert result.to_json()["frames_lost"] == expected
