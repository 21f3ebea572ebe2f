"""A field log hil did not shape for itself, replayed with the DJI preset (tests/log/fieldlog.py).

Camera and telemetry at their own rates and clocks, jitter, a dropped-frame burst,
telemetry stamps out of order in the log and a telemetry gap; the runner's outputs
recorded beside them. The replay reports the gap and the drops, makes the native
log's decisions, and every output that differs comes with its cause.
"""

from __future__ import annotations

import pytest

from hil.cli import main
from hil.log import convert, open_log
from hil.msgs import decode
from hil.replay import replay

from .fieldlog import CAMERA, DROPPED, LATE, write_field_log

SPEED = 1.0


@pytest.fixture(scope="module")
def field(tmp_path_factory):
    root = tmp_path_factory.mktemp("field")
    mcap = root / "field.mcap"
    info = write_field_log(mcap)
    convert(mcap, root / "field.bag")
    convert(mcap, root / "field_ros2")
    return root, info


def _recorded_decisions(path):
    with open_log(path) as log:
        return {
            (m.decode().header.stamp.sec, m.decode().header.stamp.nanosec): (
                m.decode().phase,
                m.decode().land,
                m.decode().roll_pitch_mode,
            )
            for m in log.messages(topics=["/dji/flight_control"])
        }


@pytest.mark.parametrize("name", ["field.bag", "field_ros2"])
def test_the_field_log_replays_its_landing_and_reports_the_gap_and_the_drops(field, name):
    root, info = field
    log = root / name
    with open_log(log) as reader:
        assert reader.format in ("rosbag1", "rosbag2-sqlite3")
        assert CAMERA in reader.topics
        assert "/uav/state" not in reader.topics  # no hil state: the preset must build it
    decisions = {}

    def keep(step, encoded):
        for topic, typename, data in encoded:
            if topic == "/dji/flight_control":
                d = decode(data, typename)
                key = (d.header.stamp.sec, d.header.stamp.nanosec)
                decisions[key] = (d.phase, d.land, d.roll_pitch_mode)

    r = replay(log, topic_map="dji-osdk", speed_mps=SPEED, on_step=keep)
    assert r.frames == info["frames"] - len(DROPPED)
    # The dropped burst: one camera gap, from the frame before it to the one after.
    (drop,) = r.frame_gaps
    stamps = info["frame_stamps"]
    span = stamps[DROPPED[-1] + 1] - stamps[DROPPED[0] - 1]
    assert drop["length_s"] == pytest.approx(span / 1e9)
    # The telemetry gap: every stream, about 1 s, and the frames in it skipped.
    assert sorted(g["field"] for g in r.telemetry_gaps) == [
        "attitude",
        "gimbal",
        "height",
        "landed",
        "velocity",
    ]
    assert all(1.0 <= g["length_s"] <= 1.05 for g in r.telemetry_gaps)
    assert r.not_replayed == {"no_frame": len(DROPPED), "telemetry_gap": r.frames_in_telemetry_gap}
    assert r.frames_in_telemetry_gap >= 7
    assert r.compared_frames == r.frames_processed == r.frames - r.frames_in_telemetry_gap
    # The same images: the same detections, frame for frame.
    assert r.divergent_by_topic["/hil/detection"] == 0
    # The native log's decisions: the land flag on the same frames, the mode on all...
    recorded = _recorded_decisions(log)
    assert len(decisions) == r.frames_processed
    assert [k for k in decisions if decisions[k][1]] == [k for k in decisions if recorded[k][1]]
    assert all(decisions[k][2] == recorded[k][2] for k in decisions)
    # ... and every output that differs says why: the state interpolated over one
    # telemetry period (20 ms, 2 ms of jitter each side; two where a header-less sample,
    # placed at its log time, was logged late), or recorded frames that could not be
    # replayed before it (the controller's state differs from then on).
    assert r.divergences
    spans = [d["telemetry_span_s"] for d in r.divergences]
    assert all(0 < span <= 0.045 for span in spans)
    assert sum(span > 0.025 for span in spans) <= 2 * len(LATE)
    for d in r.divergences:
        assert d["recorded_frames_skipped_before"] in (0, len(DROPPED), r.recorded_not_replayed)
    flight = {d["frame_seq"]: d for d in r.divergences if d["topic"] == "/dji/flight_control"}
    assert all(
        d["recorded_frames_skipped_before"] == r.recorded_not_replayed for d in flight.values()
    )
    # The phase differs only on frames after the gap's skipped frames (a pause restarted).
    phase_differs = [k for k in decisions if decisions[k][0] != recorded[k][0]]
    first_after_gap = min(
        k[0] * 10**9 + k[1]
        for k in (key for key in decisions if (key[0] * 10**9 + key[1]) / 1e9 > 5.0)
    )
    assert all(k[0] * 10**9 + k[1] >= first_after_gap for k in phase_differs)


def test_the_cli_reports_the_gap_the_drops_and_the_causes(field, capsys):
    root, _ = field
    argv = ["replay", str(root / "field.bag"), "--topic-map", "dji-osdk", "--speed", "1.0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "telemetry   5 gaps over the map's max_gap_s" in out
    assert "camera      1 gaps (dropped frames), 0 frames out of order" in out
    assert f"not replayed 13 recorded frames: {len(DROPPED)} no frame, 8 telemetry gap" in out
    assert "the state is interpolated to each frame's stamp" in out
    assert "come after recorded frames that were not replayed" in out
