"""The field-log presets against the wrappers' real data paths (docs/field-logs.md).

The DJI Onboard SDK ROS wrapper fills ``gimbal_angle`` from two paths
(dji-sdk/Onboard-SDK-ROS, dji_sdk/src/modules/dji_sdk_node_publisher.cpp): the
subscription path (A3, N3, M600, M210: ``publish50HzData``) copies the flight
controller's ``TOPIC_GIMBAL_ANGLES`` as it is, x pitch, y roll, z yaw; the broadcast
path (M100) writes roll, pitch, yaw into x, y, z. The logs here are written by hil;
tests/ros1/test_dji_field_log.py replays one the real ``rosbag record`` wrote.
"""

from __future__ import annotations

import math

import pytest

from hil.cli import main as hil
from hil.log import McapWriter, open_log
from hil.log.telemetry import TelemetryTrack
from hil.log.topic_map import PRESETS, check_topic_map, compressed_topic, load_topic_map
from hil.msgs import encode, new
from hil.msgs.cdr import header

from .fieldlog import NATIVE

CAMERA = "/dji_sdk/main_camera_images"


def test_the_subscription_and_broadcast_presets_read_the_pitch_where_each_path_puts_it():
    sub = load_topic_map("dji-osdk").telemetry_spec.fields
    m100 = load_topic_map("dji-osdk-broadcast").telemetry_spec.fields
    assert (sub["gimbal"].axis, m100["gimbal"].axis) == ("x", "y")
    assert sub["gimbal"].topic == m100["gimbal"].topic == "/dji_sdk/gimbal_angle"
    # A3/N3 flight status: 0 stopped, 1 on ground (2 in air); M100: 1 standby, 5 finishing.
    assert sub["landed"].values == (0, 1)
    assert m100["landed"].values == (1, 5)


def test_the_height_is_not_offset_twice_on_the_subscription_path():
    # publish50HzData publishes TOPIC_HEIGHT_FUSION on height_above_takeoff: the fused
    # height above what is under the aircraft, the deck over the platform. Subtracting
    # the deck's height as well would put the camera that much too low.
    for name in ("dji-osdk", "dji-osdk-ros4"):
        height = load_topic_map(name).telemetry_spec.fields["height"]
        assert height.topic.endswith("/height_above_takeoff")
        assert (height.frame, height.offset_m) == ("up", 0.0)


def test_the_osdk_ros_4_preset_names_the_dji_osdk_ros_topics():
    tm = load_topic_map("dji-osdk-ros4")
    assert tm.camera == "/dji_osdk_ros/main_camera_images"
    topics = tm.telemetry_spec.topics()
    assert all(t.startswith("/dji_osdk_ros/") for t in topics.values())
    assert tm.telemetry_spec.fields["gimbal"].axis == "x"  # its publish50HzData copies x, y, z


def test_mavros_reads_the_landed_state_and_the_gimbal_v2_attitude():
    mavros = load_topic_map("mavros").telemetry_spec.fields
    assert mavros["landed"].topic == "/mavros/extended_state"
    assert mavros["landed"].values == (1,)  # LANDED_STATE_ON_GROUND
    v2 = load_topic_map("mavros-gimbal-v2").telemetry_spec.fields
    assert v2["gimbal"].topic == "/mavros/gimbal_control/device/attitude_status"
    assert v2["gimbal"].frame == "frd"


def test_image_transport_names_its_compressed_topic_after_the_camera():
    assert compressed_topic(CAMERA) == CAMERA + "/compressed"
    assert compressed_topic(CAMERA + "/") == CAMERA + "/compressed"
    assert compressed_topic(CAMERA + "/compressed") == CAMERA + "/compressed"


def _dji_log(path, camera_topic, pitch_axis="x"):
    """One second of the wrapper's topics at 10 Hz and a camera on ``camera_topic``."""
    jpeg = NATIVE.read_bytes()  # any bytes: only the topics and types are checked
    with McapWriter(path, metadata=None, chunk_log_s=None, chunk_wall_s=None) as w:
        for k in range(10):
            t = 10**9 + k * 100_000_000
            hdr = header(t)
            q = new("geometry_msgs/msg/Quaternion", w=1.0)
            angles = {"x": 0.0, "y": 0.0, "z": 0.0, pitch_axis: -60.0}
            rows = [
                ("/dji_sdk/attitude", "geometry_msgs/msg/QuaternionStamped",
                 new("geometry_msgs/msg/QuaternionStamped", header=hdr, quaternion=q)),
                ("/dji_sdk/velocity", "geometry_msgs/msg/Vector3Stamped",
                 new("geometry_msgs/msg/Vector3Stamped", header=hdr,
                     vector=new("geometry_msgs/msg/Vector3", x=0.5))),
                ("/dji_sdk/height_above_takeoff", "std_msgs/msg/Float32",
                 new("std_msgs/msg/Float32", data=3.0)),
                ("/dji_sdk/gimbal_angle", "geometry_msgs/msg/Vector3Stamped",
                 new("geometry_msgs/msg/Vector3Stamped", header=hdr,
                     vector=new("geometry_msgs/msg/Vector3", **angles))),
                (camera_topic, "sensor_msgs/msg/CompressedImage",
                 new("sensor_msgs/msg/CompressedImage", header=hdr,
                     format="rgb8; jpeg compressed bgr8", data=jpeg[:64])),
            ]  # fmt: skip
            for topic, typename, msg in rows:
                w.write_message(topic, typename, encode(msg, typename), t, t)


def test_the_camera_is_found_as_image_transports_compressed_topic(tmp_path):
    path = tmp_path / "dji.mcap"
    _dji_log(path, CAMERA + "/compressed")
    tm = load_topic_map("dji-osdk")
    with open_log(path) as log:
        assert check_topic_map(tm, log).camera == CAMERA + "/compressed"
        assert tm.camera_topic(log) == CAMERA + "/compressed"


@pytest.mark.parametrize(("preset", "axis", "pitch"), [
    ("dji-osdk", "x", -60.0),
    ("dji-osdk-broadcast", "y", -60.0),
    ("dji-osdk-broadcast", "x", 0.0),  # the subscription path read as the M100's: level
])  # fmt: skip
def test_each_preset_reads_its_paths_pitch(tmp_path, preset, axis, pitch):
    path = tmp_path / "dji.mcap"
    _dji_log(path, CAMERA, pitch_axis=axis)
    spec = load_topic_map(preset).telemetry_spec
    track = TelemetryTrack(spec)
    with open_log(path) as log:
        for m in log.messages(topics=track.topics()):
            track.add(m.topic, m.typename, m.decode(), m.log_time_ns)
    state, why = track.at(1_500_000_000)
    assert why == ""
    # No flight status in this log: the preset does not demand it, never landed.
    assert state is not None
    assert state.landed is False
    assert math.isclose(state.gimbal_pitch_deg, pitch)
    assert state.height_m == pytest.approx(3.0)


@pytest.mark.parametrize("verb", ["replay", "resim"])
def test_a_bad_preset_key_is_one_line_naming_the_presets_exit_2(verb, capsys):
    assert hil([verb, str(NATIVE), "--topic-map", "dji-osdk-m100"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "dji-osdk-m100" in err
    assert all(p in err for p in PRESETS)
    assert "no such preset or file" in err
    assert "Traceback" not in err
