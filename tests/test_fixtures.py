"""The committed logs (fixtures/logs) and their golden digests (fixtures/golden.toml)."""

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from hil import topics
from hil.cli import main
from hil.log.reader import open_log
from hil.report.errors import GoldenManifestError
from hil.report.golden import check_golden, load_manifest

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "fixtures" / "golden.toml"
LOGS = ROOT / "fixtures" / "logs"


def size_of(path):
    return sum(f.stat().st_size for f in path.rglob("*")) if path.is_dir() else path.stat().st_size


def test_the_manifest_names_an_mcap_a_ros1_bag_and_a_ros2_bag_each_under_2_mb():
    logs = load_manifest(MANIFEST)
    names = {log.path.name for log in logs}
    assert names == {"landing.mcap", "landing.bag", "landing_ros2"}
    for log in logs:
        assert 0 < size_of(log.path) < 2_000_000


@pytest.mark.slow
def test_every_golden_log_replays_to_its_digest_with_zero_divergent_frames():
    checks = check_golden(MANIFEST)
    assert len(checks) == 3
    for check in checks:
        assert check.ok, check
        assert check.divergent_frames == 0


def test_the_committed_mcap_decodes_with_mcap_ros2_support_own_decoder():
    seen = {}
    with (LOGS / "landing.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, (schema.name, decoded))
    assert seen[topics.FLIGHT_CONTROL][0] == "hil_msgs/msg/FlightControl"
    _, flight = seen[topics.FLIGHT_CONTROL]
    assert flight.roll_pitch_mode == 1  # VELOCITY
    _, image = seen[topics.CAMERA_IMAGE]
    assert image.format == "jpeg"
    assert bytes(image.data[:3]) == b"\xff\xd8\xff"
    _, state = seen[topics.UAV_STATE]
    assert state.altitude_m > 0


def detection_fields(msg):
    stamp = msg.header.stamp
    box = (msg.xmin, msg.ymin, msg.xmax, msg.ymax)
    return (stamp.sec, stamp.nanosec, msg.frame_seq, msg.found, box, msg.confidence)


def test_the_committed_ros2_bag_opens_with_rosbags_anyreader():
    with AnyReader([LOGS / "landing_ros2"]) as reader:
        names = {c.topic for c in reader.connections}
        assert topics.CAMERA_IMAGE in names
        connection = next(c for c in reader.connections if c.topic == topics.DETECTION)
        got = [
            detection_fields(reader.deserialize(raw, connection.msgtype))
            for _, _, raw in reader.messages(connections=[connection])
        ]
    # The bag is the MCAP fixture converted: rosbags reads every detection as the
    # mcap library's own ROS 2 decoder reads it there.
    with (LOGS / "landing.mcap").open("rb") as f:
        decoded = make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=[topics.DETECTION]
        )
        expected = [detection_fields(msg) for *_, msg in decoded]
    assert got == expected
    assert any(fields[3] for fields in got)  # the target is seen


def test_a_moved_golden_digest_exits_1(tmp_path, capsys):
    text = MANIFEST.read_text()
    first = load_manifest(MANIFEST)[0]
    manifest = tmp_path / "golden.toml"
    manifest.write_text(text.replace(first.digest, "0" * 64, 1).replace('"logs/', f'"{LOGS}/'))
    code = main(["regress", "--golden", str(manifest)])
    out, _ = capsys.readouterr()
    assert code == 1
    assert "CHANGED" in out
    assert "2/3 unchanged" in out


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ('[[log]]\npath = "x.mcap"\ndigest = "abc"\n', "digest"),
        ('[[log]]\npath = 3\ndigest = "' + "0" * 64 + '"\n', "path"),
        ('[[log]]\npath = "x.mcap"\ncolour = 1\ndigest = "' + "0" * 64 + '"\n', "colour"),
        ("title = 'no logs'\n", "log"),
    ],
)
def test_a_malformed_golden_manifest_is_a_one_line_error(tmp_path, capsys, text, fragment):
    manifest = tmp_path / "bad.toml"
    manifest.write_text(text)
    code = main(["regress", "--golden", str(manifest)])
    _, err = capsys.readouterr()
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith("error: golden manifest ")
    assert fragment in err


def test_a_log_without_metadata_names_its_detector_in_the_manifest(tmp_path):
    # A ROS 1 bag records no detector: without the manifest's, its replay would use
    # whatever the default detector is when it is checked, not the one that flew.
    by_name = {log.path.name: log for log in load_manifest(MANIFEST)}
    with open_log(by_name["landing.mcap"].path) as flown:
        detector = flown.metadata["hil"]["detector"]
    assert by_name["landing.bag"].detector == detector  # the one the landing flew
    assert by_name["landing.mcap"].detector is None  # its metadata names it
    bad = tmp_path / "golden.toml"
    bad.write_text(f'[[log]]\npath = "a.bag"\ndigest = "{"0" * 64}"\ndetector = 3\n')
    with pytest.raises(GoldenManifestError, match=r"log\[0\]\.detector.*a detector spec"):
        load_manifest(bad)
