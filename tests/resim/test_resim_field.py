"""``hil resim --topic-map``: re-flying a field log as a DJI aircraft writes it.

The field log is the committed landing as the DJI Onboard SDK ROS wrapper's topics
carry it (tests/log/fieldlog.py: own rates and clocks, jitter, a dropped burst, late
samples, a 1 s telemetry gap), with the local position on ``/dji_sdk/local_position``
and only the commands the aircraft received (no recorded detection: the detector
runs over the log's frames). The truth is the native log's ``/sim/platform``: the
field log has none, the test knows it because it made the log.
"""

from __future__ import annotations

import math

import pytest

from hil.cli import main as hil
from hil.commands.resim import summary as _summary
from hil.log import McapWriter, convert, open_log
from hil.msgs import encode, new
from hil.resim.fieldlog import NOTHING_TO_PLACE, integrate_velocity, read_field_log
from hil.resim.run import resim

from ..log.fieldlog import JOY, LOCAL_REF, NATIVE, SHIFT_NS, write_field_log

#: Measured on both bags: 0.51 cm RMS, 1.2 cm at worst (from the position topic).
POSITION_RMS_BOUND_M = 0.02
#: The wind's scatter in the still air of the fixture, measured on both bags with each
#: setpoint in force from its header stamp (the tick it was sent at): 0.078 m/s, under
#: the 0.1 m/s gust floor. Placed 0-125 ms off (the frames' capture stamps) it was 0.33.
STILL_AIR_SCATTER_BOUND_MPS = 0.1
#: With the velocity integrated: 0.7-1.2 cm before the telemetry gap, 19-20 cm after
#: it (the 1 s gap is bridged by a straight line while the aircraft accelerates):
#: 11.6 cm RMS, 20.3 cm at worst.
VELOCITY_RMS_BOUND_M = 0.15


def _stamp(d):
    return d.header.stamp.sec * 10**9 + d.header.stamp.nanosec


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    root = tmp_path_factory.mktemp("resim-field")
    mcap = root / "field.mcap"
    write_field_log(mcap, outputs="joy")
    convert(mcap, root / "field.bag")
    convert(mcap, root / "field_ros2")
    blind = root / "blind.mcap"  # no local position: the velocity is integrated
    write_field_log(blind, outputs="joy", position=False)
    convert(blind, root / "blind.bag")
    with open_log(NATIVE) as log:
        truth = {
            _stamp(d) + SHIFT_NS: (d.point.x, d.point.y)
            for d in (m.decode() for m in log.messages(topics=["/sim/platform"]))
        }
        uav = {
            _stamp(d) + SHIFT_NS: (d.position.x, d.position.y)
            for d in (m.decode() for m in log.messages(topics=["/uav/state"]))
        }
    return root, truth, uav


def _error(result, truth, origin):
    t = result.track
    errors = [
        math.hypot(x - (truth[s][0] - origin[0]), y - (truth[s][1] - origin[1]))
        for s, x, y in zip(t.t_ns, t.x, t.y, strict=True)
        if s in truth
    ]
    assert len(errors) >= 20
    return math.sqrt(sum(e * e for e in errors) / len(errors)), max(errors)


@pytest.mark.parametrize("name", ["field.bag", "field_ros2"])
def test_a_dji_field_log_is_reconstructed_from_its_local_position_and_re_flown(logs, name):
    root, truth, _ = logs
    result = resim(root / name, topic_map="dji-osdk")
    assert result.sources.aircraft == "position"
    assert result.sources.aircraft_topic == "/dji_sdk/local_position"
    assert (result.sources.detections, result.sources.detector) == ("detected", "fused")
    # The local frame's zero is the take-off reference, not the simulator's origin.
    rms, worst = _error(result, truth, LOCAL_REF)
    assert rms < POSITION_RMS_BOUND_M
    assert worst < 2 * POSITION_RMS_BOUND_M
    # Still air that day, and the commands were the setpoints the aircraft received.
    assert result.wind is not None
    assert math.hypot(*result.wind.mean_mps) < 0.05
    # No phantom gusts: the setpoints are in force from when they were sent.
    assert result.wind.scatter_mps < STILL_AIR_SCATTER_BOUND_MPS
    assert result.wind.gust_mps == 0.0
    assert result.logged.landed
    assert result.logged.inside_target
    assert result.reflown.landed
    assert result.reflown.inside_target
    body = result.to_json()["reconstruction"]
    assert body["aircraft_source"] == "position"
    assert body["detections_source"] == "detected"


def test_without_a_position_topic_the_velocity_is_integrated_and_said(logs):
    root, truth, uav = logs
    log = root / "blind.bag"
    data = read_field_log(log, "dji-osdk", detector="hsv")
    assert data.sources.aircraft == "velocity"
    assert any("grows with time" in n for n in data.notes)
    assert any("bridged" in n for n in data.notes)  # the telemetry gap
    # Dead reckoning starts at (0, 0) at the first placed frame.
    first = data.states[0]
    assert first.position[:2] == (0.0, 0.0)
    result = resim(log, topic_map="dji-osdk")
    rms, _ = _error(result, truth, uav[first.t_ns])
    assert POSITION_RMS_BOUND_M < rms < VELOCITY_RMS_BOUND_M
    assert result.reflown.landed
    out = _summary(result.to_json())
    assert "/dji_sdk/velocity integrated" in out
    assert "detected by fused" in out  # the default detector


def test_a_log_that_starts_mid_flight_is_re_flown_from_its_velocity(logs, tmp_path):
    root, _, _ = logs
    late = tmp_path / "late.mcap"
    cut = SHIFT_NS + 2_000_000_000  # two seconds into the descent
    with open_log(root / "field.mcap") as reader, McapWriter(late, fsync=False) as writer:
        for m in reader.messages():
            if m.log_time_ns >= cut:
                writer.write_message(m.topic, m.typename, m.data, m.log_time_ns, m.log_time_ns)
    data = read_field_log(late, "dji-osdk", detector="hsv")
    vx, vy, vz = data.states[0].velocity
    assert math.hypot(vx, vy) > 0.1  # moving when the log starts
    result = resim(late, topic_map="dji-osdk")
    start = result.scenario.uav.start_velocity_mps
    assert start == pytest.approx((vx, vy, vz), abs=1e-4)
    assert result.scenario.uav.start_m[2] == pytest.approx(data.states[0].position[2], abs=1e-4)
    assert result.to_json()["start_velocity_mps"] == list(start)
    assert result.reflown.landed


def test_a_setpoint_off_the_tick_grid_takes_effect_at_its_stamp_as_it_is(logs, tmp_path):
    # A real sender is on no 125 ms grid: every setpoint stamped 7 ms after hil's
    # tick, and one with no stamp at all (placed at its log time on the stamp clock).
    root, _, _ = logs
    odd = tmp_path / "odd.mcap"
    off = 7_000_000
    sent, logged = [], []
    with open_log(root / "field.mcap") as reader, McapWriter(odd, fsync=False) as writer:
        for m in reader.messages():
            data = m.data
            if m.topic == JOY:
                d = m.decode()
                stamp = _stamp(d) + off if sent else 0
                d.header.stamp = new(
                    "builtin_interfaces/msg/Time", sec=stamp // 10**9, nanosec=stamp % 10**9
                )
                data = encode(d, m.typename)
                sent.append(stamp)
                logged.append(m.log_time_ns)
            writer.write_message(m.topic, m.typename, data, m.log_time_ns, m.log_time_ns)
        stamp_to_log = next(
            m.log_time_ns - _stamp(m.decode())
            for m in reader.messages(topics=["/dji_sdk/main_camera_images"])
        )
    assert all(s % 125_000_000 == off for s in sent[1:])
    data = read_field_log(odd, "dji-osdk", detector="hsv")
    assert [c.t_ns for c in data.commands] == [logged[0] - stamp_to_log, *sent[1:]]
    assert any("1 setpoints" in n and "without a stamp" in n for n in data.notes)


def test_integration_is_exact_for_a_constant_acceleration_and_lists_its_gaps():
    # v = (t, 2) m/s sampled every 0.1 s but for a 0.6 s hole: x = t^2/2, y = 2 t.
    ns = 10**9
    samples = [(k * ns // 10, k / 10, 2.0, 0.0) for k in range(31) if not 10 < k < 16]
    stamps, path, bridged = integrate_velocity(samples, ns // 2, ns // 2)
    assert stamps[0] == ns // 2
    assert path[0] == (0.0, 0.0)
    for t, (x, y) in zip(stamps, path, strict=True):
        s = t / ns
        assert x == pytest.approx((s * s - 0.25) / 2)
        assert y == pytest.approx(2 * (s - 0.5))
    assert bridged == [(ns, 16 * ns // 10)]


def test_nothing_to_place_the_aircraft_with_is_one_line_exit_2(logs, tmp_path, capsys):
    root, _, _ = logs
    bare = tmp_path / "camera-only.toml"
    bare.write_text('[topics]\ncamera = "/dji_sdk/main_camera_images"\n')
    assert hil(["resim", str(root / "field.bag"), "--topic-map", str(bare)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert NOTHING_TO_PLACE in err
    assert "[telemetry]" in err
    # Without a map, a field log's missing hil state names the way out.
    assert hil(["resim", str(root / "field.bag")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--topic-map" in err
    assert "dji-osdk" in err


def test_a_position_stream_is_read_by_the_rule_but_left_out_of_the_replayed_state():
    from hil.log.telemetry import TelemetryTrack
    from hil.log.telemetry_spec import telemetry_from_mapping
    from hil.msgs import new

    table = {
        "max_gap_s": 2.0,
        "attitude": {"topic": "/a", "frame": "enu"},
        "velocity": {"topic": "/v", "frame": "enu"},
        "height": {"topic": "/h", "frame": "up"},
        "gimbal": {"topic": "/g", "frame": "frd"},
        "position": {"topic": "/p", "frame": "ned"},
    }
    track = TelemetryTrack(telemetry_from_mapping(table, "map"))
    ns = 10**9
    q = new("geometry_msgs/msg/Quaternion", w=1.0)
    v = new("geometry_msgs/msg/Vector3")
    for t in (0, ns):
        hdr = new("std_msgs/msg/Header", stamp=new("builtin_interfaces/msg/Time", sec=t // ns))
        track.add(
            "/a",
            "geometry_msgs/msg/QuaternionStamped",
            new("geometry_msgs/msg/QuaternionStamped", header=hdr, quaternion=q),
            t,
        )
        track.add(
            "/v",
            "geometry_msgs/msg/Vector3Stamped",
            new("geometry_msgs/msg/Vector3Stamped", header=hdr, vector=v),
            t,
        )
        track.add("/h", "std_msgs/msg/Float32", new("std_msgs/msg/Float32", data=5.0), t)
        track.add(
            "/g",
            "geometry_msgs/msg/Vector3Stamped",
            new("geometry_msgs/msg/Vector3Stamped", header=hdr, vector=v),
            t,
        )
    # NED north 2 -> 4, east 1, down 3: ENU (1, 2 -> 4, -3); the stream stops at 1 s.
    for t, north in ((0, 2.0), (ns, 4.0)):
        hdr = new("std_msgs/msg/Header", stamp=new("builtin_interfaces/msg/Time", sec=t // ns))
        point = new("geometry_msgs/msg/Point", x=north, y=1.0, z=3.0)
        track.add(
            "/p",
            "geometry_msgs/msg/PointStamped",
            new("geometry_msgs/msg/PointStamped", header=hdr, point=point),
            t,
        )
    assert track.position_at(ns // 4) == (pytest.approx((1.0, 2.5, -3.0)), "")
    # The state and its gaps are the same with or without the position stream.
    assert track.position_at(4 * ns)[0] is None
    assert track.at(ns)[0] is not None
    assert [g.field for g in track.gaps(4 * ns)] == ["attitude", "gimbal", "height", "velocity"]
    assert "position" in [g.field for g in track.gaps(4 * ns, extra=True)]
