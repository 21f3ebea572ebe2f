"""A field log hil did not shape for itself, replayed with the DJI preset (tests/log/fieldlog.py).

Camera and telemetry at their own rates and clocks, jitter, a dropped-frame burst,
telemetry stamps out of order in the log and a telemetry gap; the runner's outputs
recorded beside them. The replay reports the gap and the drops, makes the native
log's decisions, and every output that differs comes with its cause.
"""

from __future__ import annotations

import math

import pytest

from hil.cli import main
from hil.log import convert, open_log
from hil.log.joy_setpoint import setpoint_axes
from hil.msgs import decode, new
from hil.replay import replay

from .fieldlog import CAMERA, DROPPED, JOY, LATE, NATIVE, write_field_log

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

    def keep(step, encoded, msg):
        for topic, typename, data in encoded:
            if topic == "/dji/flight_control":
                d = decode(data, typename)
                key = (d.header.stamp.sec, d.header.stamp.nanosec)
                decisions[key] = (d.phase, d.land, d.roll_pitch_mode)

    # A field log names no detector; its frames and outputs are the committed landing's
    # (fixtures/logs/landing.mcap), so the replay is told which, as a user would be.
    with open_log(NATIVE) as native:
        flown = native.metadata["hil"]["detector"]
    r = replay(log, topic_map="dji-osdk", speed_mps=SPEED, on_step=keep, detector=flown)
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


@pytest.fixture(scope="module")
def joy_logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("joy")
    write_field_log(root / "joy.mcap", outputs="joy")
    convert(root / "joy.mcap", root / "joy.bag")
    convert(root / "joy.mcap", root / "joy_ros2")
    return root


@pytest.mark.parametrize("name", ["joy.bag", "joy_ros2"])
def test_the_commands_the_aircraft_received_are_compared_as_djis_setpoint(joy_logs, name):
    # A field log with no hil topics at all: the runner's commands only as the DJI
    # wrapper received them (sensor_msgs/Joy), which also name the frames processed.
    r = replay(joy_logs / name, topic_map="dji-osdk", speed_mps=SPEED)
    assert r.compared_frames == r.frames_processed == 43
    assert r.not_replayed == {"no_frame": len(DROPPED), "telemetry_gap": 8}
    joy = [d for d in r.divergences if d["topic"] == JOY]
    assert len(joy) == r.divergent_by_topic[JOY] == r.divergent_frames > 0
    # Before the gap every command is the one the aircraft received, to the float32;
    # each that differs comes after the frames the gap skipped.
    assert {d["recorded_frames_skipped_before"] for d in joy} == {r.recorded_not_replayed}
    assert all(d["field"].startswith("axes.") for d in joy)


def _wrapper(x, y, z, yaw, flag):
    """dji_sdk_node_control.cpp's flightControl: REP 103 setpoint to the FC's frames."""
    hori, frame = flag & 0xC0, flag & 0x06
    if hori in (0x40, 0x80):
        cmd_x, cmd_y = (y, x) if frame == 0x00 else (x, -y)
    else:
        cmd_x, cmd_y = math.degrees(x), math.degrees(-y)
    yaw_cmd = math.degrees(-yaw) if flag & 0x08 else None
    return cmd_x, cmd_y, z, yaw_cmd


@pytest.mark.parametrize(
    ("mode", "frame"), [(1, 1), (1, 0), (0, 1)], ids=["velocity-body", "velocity-ground", "angle"]
)
def test_the_wrapper_turns_our_setpoint_back_into_hils_virtual_stick_values(mode, frame):
    fc = new(
        "hil_msgs/msg/FlightControl",
        pitch=0.7,
        roll=-1.3,
        yaw=12.0,
        vertical_throttle=-0.5,
        roll_pitch_mode=mode,
        yaw_mode=1,
        vertical_mode=0,
        coordinate_system=frame,
    )
    x, y, z, yaw, flag = setpoint_axes(fc)
    cmd_x, cmd_y, cmd_z, cmd_yaw = _wrapper(x, y, z, yaw, flag)
    # The FC reads north-east (ground) or forward-right (body) velocities, which DJI's
    # virtual stick puts in roll and pitch; in angle mode roll (right) and pitch (FRD:
    # nose up), degrees, as the virtual stick's.
    assert (cmd_x, cmd_y) == pytest.approx((fc.roll, fc.pitch))
    assert cmd_z == pytest.approx(fc.vertical_throttle)
    assert cmd_yaw == pytest.approx(fc.yaw)
    assert flag & 0xC0 == (0x40 if mode == 1 else 0x00)
    assert flag & 0x06 == (0x02 if frame == 1 else 0x00)


def test_a_yaw_angle_command_is_not_compared():
    fc = new("hil_msgs/msg/FlightControl", yaw_mode=0)
    assert setpoint_axes(fc) is None


def test_topics_that_leave_the_commands_out_compare_nothing(joy_logs):
    from hil.log import load_topic_map

    spec = load_topic_map("dji-osdk").telemetry_spec
    state = [f.topic for name, f in spec.fields.items() if name != "commands"]
    r = replay(
        joy_logs / "joy_ros2", topic_map="dji-osdk", speed_mps=SPEED, only_topics=[CAMERA, *state]
    )
    assert r.compared_frames == 0
    assert JOY not in r.divergent_by_topic
    assert r.frames_processed > 40  # scheduled as the runner would, every 125 ms
