"""Field logs in standard messages: the topic map's [telemetry] section and the presets.

The logs are written here with rosbags (ROS 1 and ROS 2 bags) from the committed
hil-native landing: its frames, and its aircraft state re-expressed as the DJI
Onboard SDK ROS wrapper publishes it (`hil/log/presets/dji-osdk.toml`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from hil.cli import main
from hil.commands.replay import summary as _replay_summary
from hil.log import McapWriter, open_log
from hil.log.errors import TopicMapError
from hil.log.telemetry import TelemetryTrack
from hil.log.telemetry_spec import telemetry_from_mapping
from hil.log.topic_map import PRESETS, load_topic_map, preset_text, topic_map_from_mapping
from hil.msgs import UAV_STATE, encode, new
from hil.replay import replay

ROOT = Path(__file__).resolve().parents[2]
NATIVE = ROOT / "fixtures" / "logs" / "landing.mcap"
CAMERA = "/dji_sdk/main_camera_images"
SPEED = 1.0  # the fixture's branch speed (bags carry no hil metadata)
WINDOW_S = 3.5  # the first half of the landing: enough frames, half the time

ROS2 = get_typestore(Stores.ROS2_JAZZY)
ROS1 = get_typestore(Stores.ROS1_NOETIC)


def _native():
    """The fixture's frames and states: [(log_ns, stamp_ns, msg)] each."""
    frames, states = [], []
    with open_log(NATIVE) as log:
        for m in log.messages(topics=["/camera/image/compressed", "/uav/state"]):
            d = m.decode()
            stamp = d.header.stamp.sec * 10**9 + d.header.stamp.nanosec
            (frames if m.topic.startswith("/camera") else states).append((m.log_time_ns, stamp, d))
    return frames, states


def _quat(yaw_deg):
    half = math.radians(yaw_deg) / 2
    return (0.0, 0.0, math.sin(half), math.cos(half))


def _yaw_of(q):
    x, y, z, w = q
    return math.degrees(math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _dji_stream(states, *, drop=None):
    """The DJI wrapper's messages for each state: (topic, type, stamp_ns, fields)."""
    out = []
    for _, stamp, s in states:
        if drop is not None and drop[0] <= stamp < drop[1]:
            continue
        out += [
            ("/dji_sdk/attitude", "geometry_msgs/msg/QuaternionStamped", stamp, _quat(s.yaw_deg)),
            (
                "/dji_sdk/velocity",
                "geometry_msgs/msg/Vector3Stamped",
                stamp,
                (s.velocity.x, s.velocity.y, s.velocity.z),
            ),
            ("/dji_sdk/height_above_takeoff", "std_msgs/msg/Float32", stamp, s.altitude_m),
            (
                "/dji_sdk/gimbal_angle",
                "geometry_msgs/msg/Vector3Stamped",
                stamp,
                (s.gimbal_pitch_deg, 0.0, 0.0),  # the subscription path: x pitch, y roll
            ),
            ("/dji_sdk/flight_status", "std_msgs/msg/UInt8", stamp, 1 if s.landed else 2),
        ]
    return out


def _pitch_quat(pitch_deg):
    """MAVROS's quaternion_from_rpy(0, pitch, 0) of MOUNT_ORIENTATION (pitch up +)."""
    half = math.radians(pitch_deg) / 2
    return (0.0, math.sin(half), 0.0, math.cos(half))


def _pitch_of(q):
    x, y, z, w = q
    return math.degrees(math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x)))))


def _mavros_stream(states):
    out = []
    for _, stamp, s in states:
        out += [
            (
                "/mavros/local_position/pose",
                "geometry_msgs/msg/PoseStamped",
                stamp,
                (_quat(s.yaw_deg), s.altitude_m),
            ),
            (
                "/mavros/local_position/velocity_local",
                "geometry_msgs/msg/TwistStamped",
                stamp,
                (s.velocity.x, s.velocity.y, s.velocity.z),
            ),
            (
                "/mavros/mount_control/orientation",
                "geometry_msgs/msg/Quaternion",
                stamp,
                _pitch_quat(s.gimbal_pitch_deg),
            ),
        ]
    return out


def _msg(store, typename, stamp, value, ros1):
    t = store.types
    time = t["builtin_interfaces/msg/Time"](sec=stamp // 10**9, nanosec=stamp % 10**9)
    hdr = (
        t["std_msgs/msg/Header"](seq=0, stamp=time, frame_id="ground_ENU")
        if ros1
        else t["std_msgs/msg/Header"](stamp=time, frame_id="ground_ENU")
    )
    if typename == "geometry_msgs/msg/QuaternionStamped":
        x, y, z, w = value
        return t[typename](
            header=hdr, quaternion=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
        )
    if typename == "geometry_msgs/msg/Vector3Stamped":
        x, y, z = value
        return t[typename](header=hdr, vector=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z))
    if typename == "geometry_msgs/msg/PoseStamped":
        (x, y, z, w), height = value
        pose = t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=height),
            orientation=t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        )
        return t[typename](header=hdr, pose=pose)
    if typename == "geometry_msgs/msg/TwistStamped":
        x, y, z = value
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        linear = t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)
        return t[typename](
            header=hdr, twist=t["geometry_msgs/msg/Twist"](linear=linear, angular=zero)
        )
    if typename == "geometry_msgs/msg/Quaternion":
        x, y, z, w = value
        return t[typename](x=x, y=y, z=z, w=w)
    if typename == "std_msgs/msg/Float32":
        return t[typename](data=np.float32(value))
    if typename == "std_msgs/msg/UInt8":
        return t[typename](data=np.uint8(value))
    data, fmt = value
    return t[typename](header=hdr, format=fmt, data=np.frombuffer(data, dtype=np.uint8))


def write_dji_bag(path, *, ros1, drop=None, wrapper="dji-osdk"):
    """A DJI-wrapper (or MAVROS) field log of the fixture's landing, ROS 1 or ROS 2 bag."""
    frames, states = _native()
    camera = CAMERA if wrapper == "dji-osdk" else "/camera/image_raw"
    rows = [
        (log_ns, camera, "sensor_msgs/msg/CompressedImage", stamp, (bytes(d.data), d.format))
        for log_ns, stamp, d in frames
    ]
    stream = _dji_stream(states, drop=drop) if wrapper == "dji-osdk" else _mavros_stream(states)
    # The aircraft logs every stream on one clock: the native log's (its dated start on).
    offset = frames[0][0] - frames[0][1]
    rows += [(stamp + offset, topic, ty, stamp, v) for topic, ty, stamp, v in stream]
    rows.sort(key=lambda r: r[0])
    store = ROS1 if ros1 else ROS2
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    with writer:
        conns = {}
        for log_ns, topic, ty, stamp, value in rows:
            if topic not in conns:
                if ros1:
                    msgdef, md5 = store.generate_msgdef(ty, ros_version=1)
                    conns[topic] = writer.add_connection(topic, ty, msgdef=msgdef, md5sum=md5)
                else:
                    conns[topic] = writer.add_connection(topic, ty, typestore=store)
            msg = _msg(store, ty, stamp, value, ros1)
            raw = store.serialize_ros1(msg, ty) if ros1 else store.serialize_cdr(msg, ty)
            writer.write(conns[topic], log_ns, raw)
    return path


def write_equal_native(path, wrapper="dji-osdk"):
    """The hil-native log of the same inputs: frames and states as the streams give them."""
    frames, states = _native()
    dji = wrapper == "dji-osdk"
    with McapWriter(path, metadata=None) as w:
        rows = [(log_ns, "f", d) for log_ns, _, d in frames] + [
            (log_ns, "s", d) for log_ns, _, d in states
        ]
        # A field log numbers its frames by their place in the log.
        index = {stamp: i for i, (_, stamp, _) in enumerate(frames)}
        for log_ns, kind, d in sorted(rows, key=lambda r: (r[0], r[1])):
            if kind == "f":
                w.write_message(
                    "/camera/image/compressed",
                    "sensor_msgs/msg/CompressedImage",
                    encode(d, "sensor_msgs/msg/CompressedImage"),
                    log_ns,
                    log_ns,
                )
                continue
            state = new(
                UAV_STATE,
                header=d.header,
                frame_seq=index[d.header.stamp.sec * 10**9 + d.header.stamp.nanosec],
                velocity=d.velocity,
                yaw_deg=_yaw_of(_quat(d.yaw_deg)),
                gimbal_pitch_deg=d.gimbal_pitch_deg
                if dji
                else _pitch_of(_pitch_quat(d.gimbal_pitch_deg)),
                altitude_m=float(np.float32(d.altitude_m)) if dji else d.altitude_m,
                landed=d.landed and dji,  # MAVROS's landed state is not a standard type
            )
            w.write_message("/uav/state", UAV_STATE, encode(state, UAV_STATE), log_ns, log_ns)
    return path


@pytest.fixture(scope="module")
def equal_native_digest(tmp_path_factory):
    path = write_equal_native(tmp_path_factory.mktemp("native") / "native.mcap")
    result = replay(path, speed_mps=SPEED, end_s=WINDOW_S)
    assert result.frames_processed > 20
    return result


@pytest.fixture(scope="module")
def mavros_native(tmp_path_factory):
    path = write_equal_native(tmp_path_factory.mktemp("mavros") / "n.mcap", "mavros")
    return replay(path, speed_mps=SPEED, end_s=WINDOW_S)


@pytest.mark.parametrize("ros1", [True, False], ids=["ros1", "ros2"])
def test_a_mavros_log_replays_with_the_preset_to_the_native_logs_decisions(
    tmp_path, mavros_native, ros1
):
    # PoseStamped (yaw and height), TwistStamped, a bare Quaternion placed at its log time.
    native = mavros_native
    bag = write_dji_bag(tmp_path / ("m.bag" if ros1 else "m"), ros1=ros1, wrapper="mavros")
    result = replay(bag, topic_map="mavros", speed_mps=SPEED, end_s=WINDOW_S)
    assert result.frames_processed == native.frames_processed > 20
    assert result.digest == native.digest


def test_a_gimbal_quaternion_gives_the_pitch_in_the_frame_the_map_says():
    spec = dict(SPEC, gimbal={"topic": "/q", "frame": "frd"})
    for frame, sign in (("frd", 1), ("flu", -1)):
        track = _track(dict(spec, gimbal={"topic": "/q", "frame": frame}))
        _add(track, 0, skip=("/g",))
        x, y, z, w = _pitch_quat(-60.0)
        q = ROS2.types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
        track.add("/q", "geometry_msgs/msg/Quaternion", q, 0)
        assert track.at(0)[0].gimbal_pitch_deg == pytest.approx(sign * -60.0)


@pytest.mark.parametrize("ros1", [True, False], ids=["ros1", "ros2"])
def test_a_dji_log_replays_with_the_preset_to_the_native_logs_decisions(
    tmp_path, equal_native_digest, ros1
):
    bag = write_dji_bag(tmp_path / ("dji.bag" if ros1 else "dji"), ros1=ros1)
    result = replay(bag, topic_map="dji-osdk", speed_mps=SPEED, end_s=WINDOW_S)
    assert result.frames_processed == equal_native_digest.frames_processed
    assert result.digest == equal_native_digest.digest
    assert result.telemetry_gaps == []
    assert result.frames_in_telemetry_gap == 0


def test_a_telemetry_gap_is_reported_and_its_frames_skipped_not_bridged(tmp_path, capsys):
    # The attitude, velocity... streams stop for 1.5 s (frames keep coming).
    bag = write_dji_bag(tmp_path / "gap.bag", ros1=True, drop=(2_000_000_000, 3_500_000_000))
    result = replay(bag, topic_map="dji-osdk", speed_mps=SPEED, end_s=4.0)
    fields = sorted({g["field"] for g in result.telemetry_gaps})
    assert fields == ["attitude", "gimbal", "height", "landed", "velocity"]
    assert all(1.5 <= g["length_s"] <= 1.7 for g in result.telemetry_gaps)
    # Every frame strictly inside the gap is skipped: a gap is never bridged.
    (gap, *_) = result.telemetry_gaps
    start, end = gap["start_s"], gap["start_s"] + gap["length_s"]
    inside = [st for _, st, _ in _native()[0] if start < st / 1e9 < end]
    assert result.frames_in_telemetry_gap == len(inside) > 8
    assert result.frames_processed == result.frames - len(inside)
    out = _replay_summary(result)  # what the CLI prints (the CLI is run in test_field_log)
    assert "telemetry   5 gaps over the map's max_gap_s" in out
    assert "attitude  /dji_sdk/attitude at 1.867 s: 1.633 s" in out


# --- the rule at a frame's stamp ---------------------------------------------------------

SPEC = {
    "max_gap_s": 0.5,
    "attitude": {"topic": "/a", "frame": "enu"},
    "velocity": {"topic": "/v", "frame": "enu"},
    "height": {"topic": "/h", "frame": "up"},
    "gimbal": {"topic": "/g", "frame": "frd", "axis": "y", "unit": "deg"},
}


def _track(spec=SPEC):
    return TelemetryTrack(telemetry_from_mapping(spec, "test.toml"))


def _add(track, t_ns, *, yaw=0.0, v=(0.0, 0.0), h=10.0, pitch=-60.0, skip=()):
    ty = ROS2.types
    hdr = ty["std_msgs/msg/Header"](
        stamp=ty["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
        frame_id="",
    )
    x, y, z, w = _quat(yaw)
    q = ty["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)
    vec = ty["geometry_msgs/msg/Vector3"]
    msgs = {
        "/a": (
            "geometry_msgs/msg/QuaternionStamped",
            ty["geometry_msgs/msg/QuaternionStamped"](header=hdr, quaternion=q),
        ),
        "/v": (
            "geometry_msgs/msg/Vector3Stamped",
            ty["geometry_msgs/msg/Vector3Stamped"](header=hdr, vector=vec(x=v[0], y=v[1], z=0.0)),
        ),
        "/h": ("std_msgs/msg/Float64", ty["std_msgs/msg/Float64"](data=h)),
        "/g": (
            "geometry_msgs/msg/Vector3Stamped",
            ty["geometry_msgs/msg/Vector3Stamped"](header=hdr, vector=vec(x=0.0, y=pitch, z=0.0)),
        ),
    }
    for topic, (typename, msg) in msgs.items():
        if topic not in skip:
            track.add(topic, typename, msg, t_ns)


@given(
    a=st.floats(-100, 100),
    b=st.floats(-100, 100),
    f=st.floats(0, 1),
    dt=st.integers(1, 500_000_000),
)
def test_between_two_samples_continuous_fields_are_interpolated_linearly(a, b, f, dt):
    track = _track()
    _add(track, 10**9, h=a, v=(a, b), pitch=b)
    _add(track, 10**9 + dt, h=b, v=(b, a), pitch=a)
    t = 10**9 + round(f * dt)
    tel, why = track.at(t)
    assert why == ""
    g = (t - 10**9) / dt
    assert tel.height_m == pytest.approx(a + (b - a) * g, abs=1e-9)
    assert tel.velocity_mps[0] == pytest.approx(a + (b - a) * g, abs=1e-9)
    assert tel.gimbal_pitch_deg == pytest.approx(b + (a - b) * g, abs=1e-9)


@given(y0=st.floats(-179, 179), d=st.floats(-179, 179), f=st.floats(0, 1))
def test_yaw_is_interpolated_the_shorter_way_round(y0, d, f):
    track = _track()
    _add(track, 0, yaw=y0)
    _add(track, 100_000_000, yaw=y0 + d)
    tel, _ = track.at(round(f * 100_000_000))
    g = round(f * 100_000_000) / 100_000_000
    expect = (y0 + d * g + 180) % 360 - 180
    diff = (tel.yaw_deg - expect + 180) % 360 - 180
    assert abs(diff) < 1e-6


def test_before_after_and_inside_gaps_the_frame_has_no_telemetry():
    track = _track()
    for t in (1.0, 1.1, 1.2, 2.0, 2.1):  # a 0.8 s gap after 1.2 s
        _add(track, round(t * 1e9), h=t)
    assert track.at(round(0.9e9)) == (None, "before")
    assert track.at(round(1.15e9))[0].height_m == pytest.approx(1.15)
    assert track.at(round(1.6e9)) == (None, "gap")
    assert track.at(round(2.5e9))[0].height_m == pytest.approx(2.1)  # held 0.5 s
    assert track.at(round(2.7e9)) == (None, "gap")
    gaps = [(g.field, g.start_ns, g.end_ns) for g in track.gaps(round(2.7e9))]
    assert ("height", round(1.2e9), round(2.0e9)) in gaps
    assert ("height", round(2.1e9), round(2.7e9)) in gaps


def test_out_of_order_samples_are_put_in_order_and_the_last_of_equal_stamps_wins():
    track = _track()
    _add(track, round(1.2e9), h=12.0)
    _add(track, round(1.0e9), h=10.0)
    _add(track, round(1.1e9), h=99.0)
    _add(track, round(1.1e9), h=11.0)
    assert track.at(round(1.05e9))[0].height_m == pytest.approx(10.5)
    assert track.at(round(1.15e9))[0].height_m == pytest.approx(11.5)


def test_frames_are_said_in_the_map_ned_yaw_and_body_velocity():
    spec = dict(SPEC, attitude={"topic": "/a", "frame": "ned"})
    spec["velocity"] = {"topic": "/v", "frame": "frd"}
    track = _track(spec)
    # NED yaw 0 (north, clockwise) is ENU yaw 90; a forward 2 m/s, right 1 m/s in FRD.
    _add(track, 0, yaw=0.0, v=(2.0, 1.0))
    tel, _ = track.at(0)
    assert tel.yaw_deg == pytest.approx(90.0)
    # Facing north: forward is +y (north), right is +x (east).
    assert tel.velocity_mps == pytest.approx((1.0, 2.0))


def test_landed_holds_the_earlier_status():
    spec = dict(SPEC, landed={"topic": "/s", "values": [1]})
    track = _track(spec)
    u8 = ROS2.types["std_msgs/msg/UInt8"]
    for t, status in ((0, 2), (100_000_000, 1)):
        _add(track, t)
        track.add("/s", "std_msgs/msg/UInt8", u8(data=np.uint8(status)), t)
    assert track.at(50_000_000)[0].landed is False
    assert track.at(100_000_000)[0].landed is True


# --- presets and bad input -------------------------------------------------------------


def test_every_preset_loads_and_names_its_topics():
    for name in PRESETS:
        tm = load_topic_map(name)
        assert tm.source == f"preset {name}"
        assert tm.explicit == frozenset()
    dji = load_topic_map("dji-osdk")
    assert dji.camera == CAMERA
    assert dji.telemetry_spec.topics() == {
        "attitude": "/dji_sdk/attitude",
        "velocity": "/dji_sdk/velocity",
        "height": "/dji_sdk/height_above_takeoff",
        "gimbal": "/dji_sdk/gimbal_angle",
        "position": "/dji_sdk/local_position",
        "landed": "/dji_sdk/flight_status",
        "commands": "/dji_sdk/flight_control_setpoint_generic",
    }
    # Not every field log recorded the commands, the local position (it needs the
    # set_local_pos_ref service called) or the flight status: the preset does not
    # demand them (without a landed stream the aircraft is never landed).
    assert dji.telemetry_spec.optional == frozenset({"commands", "position", "landed"})
    mavros = load_topic_map("mavros").telemetry_spec.topics()
    assert mavros["position"] == "/mavros/local_position/pose"
    assert mavros["gimbal"] == "/mavros/mount_control/orientation"
    assert mavros["landed"] == "/mavros/extended_state"
    assert load_topic_map("hil").telemetry_spec is None
    assert "[telemetry.attitude]" in preset_text("dji-osdk")


def _map_file(tmp_path, text):
    path = tmp_path / "map.toml"
    path.write_text(preset_text("dji-osdk") if text is None else text)
    return path


def _edited(old, new):
    text = preset_text("dji-osdk")
    assert old in text
    return text.replace(old, new)


@pytest.mark.parametrize(
    ("old", "new", "needles"),
    [
        (
            'topic = "/dji_sdk/velocity"\nframe = "enu"',
            'topic = "/dji_sdk/velocity"\nframe = "east-north"',
            ["telemetry.velocity.frame", "enu, ned, flu, frd", "unknown frame word 'east-north'"],
        ),
        (
            'topic = "/dji_sdk/attitude"',
            'topic = "/dji/attitude"',
            ["telemetry.attitude.topic", "topic /dji/attitude in the log", "the log has"],
        ),
        (
            'topic = "/dji_sdk/height_above_takeoff"',
            'topic = "/dji_sdk/flight_status"',
            [
                "telemetry.height.topic",
                "a type that gives the height",
                "type std_msgs/msg/UInt8",
            ],
        ),
    ],
)
def test_a_bad_map_is_one_line_naming_the_map_the_key_and_what_the_log_has(
    tmp_path, capsys, old, new, needles
):
    bag = write_dji_bag(tmp_path / "dji.bag", ros1=True)
    path = _map_file(tmp_path, _edited(old, new))
    assert main(["replay", str(bag), "--topic-map", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert err.startswith(f"error: {path}")
    for needle in needles:
        assert needle in err


def test_a_log_without_hils_topics_lists_the_presets_and_how_to_write_a_map(tmp_path, capsys):
    bag = write_dji_bag(tmp_path / "dji.bag", ros1=True)
    assert main(["replay", str(bag)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "/camera/image/compressed" in err
    assert "/dji_sdk/attitude (geometry_msgs/msg/QuaternionStamped)" in err
    assert "--topic-map with a preset (dji-osdk, dji-osdk-broadcast, dji-osdk-ros4, mavros, " in err
    assert "[telemetry] section" in err


def test_the_section_checks_its_keys():
    base = {"topics": {"camera": "/c"}, "telemetry": dict(SPEC)}
    with pytest.raises(TopicMapError, match=r"telemetry\.landed"):
        topic_map_from_mapping(
            {**base, "telemetry": {**SPEC, "landed": {"topic": "/s", "values": []}}}
        )
    with pytest.raises(TopicMapError, match=r"telemetry\.gimbal: expected a table"):
        topic_map_from_mapping(
            {**base, "telemetry": {k: v for k, v in SPEC.items() if k != "gimbal"}}
        )
    with pytest.raises(TopicMapError, match=r"telemetry\.max_gap_s"):
        topic_map_from_mapping({**base, "telemetry": {**SPEC, "max_gap_s": -1}})
    with pytest.raises(TopicMapError, match=r"either topics\.telemetry"):
        topic_map_from_mapping({"topics": {"telemetry": "/s"}, "telemetry": dict(SPEC)})
    for bad in (-0.1, "0.05", math.nan, 11):
        commands = {"topic": "/j", "tolerance": bad}
        with pytest.raises(TopicMapError, match=r"telemetry\.commands\.tolerance"):
            topic_map_from_mapping({**base, "telemetry": {**SPEC, "commands": commands}})
    good = {**SPEC, "commands": {"topic": "/j", "tolerance": 0.05}}
    tmap = topic_map_from_mapping({**base, "telemetry": good})
    assert tmap.telemetry_spec is not None
    assert tmap.telemetry_spec.fields["commands"].tolerance == 0.05


# --- every type, ROS 1 and ROS 2 ---------------------------------------------------------


#: MAVROS's own types the section reads, their fields as mavros_msgs/msg/*.msg has them
#: (the constants left out: they are not on the wire). A log carries the definitions.
MAVROS_MSGS = {
    "mavros_msgs/msg/GimbalDeviceAttitudeStatus": (
        "std_msgs/Header header\nuint8 target_system\nuint8 target_component\n"
        "uint16 flags\ngeometry_msgs/Quaternion q\nfloat32 angular_velocity_x\n"
        "float32 angular_velocity_y\nfloat32 angular_velocity_z\nuint32 failure_flags\n"
    ),
    "mavros_msgs/msg/ExtendedState": (
        "std_msgs/Header header\nuint8 vtol_state\nuint8 landed_state\n"
    ),
}


def _every_type(store, ros1):
    """One message of each type the section reads: yaw 30, velocity (1, 2), height 7,
    pitch -45 (the quaternions of the gimbal rows) and status 1, where the type has them."""
    from rosbags.typesys import get_types_from_msg

    for name, text in MAVROS_MSGS.items():
        if name not in store.fielddefs:
            store.register(get_types_from_msg(text, name))
    t = store.types
    g = "geometry_msgs/msg/"
    time = t["builtin_interfaces/msg/Time"](sec=5, nanosec=0)
    hdr = t["std_msgs/msg/Header"](**({"seq": 0} if ros1 else {}), stamp=time, frame_id="map")
    vec = t[g + "Vector3"]
    q = t[g + "Quaternion"](*_quat(30.0))
    qp = t[g + "Quaternion"](*_pitch_quat(-45.0))
    point = t[g + "Point"](x=3.0, y=4.0, z=7.0)
    pose = t[g + "Pose"](position=point, orientation=q)
    cov = np.zeros(36, dtype=np.float64)
    linear, still = vec(x=1.0, y=2.0, z=0.0), vec(x=0.0, y=0.0, z=0.0)
    twist = t[g + "Twist"](linear=linear, angular=still)
    pwc = t[g + "PoseWithCovariance"](pose=pose, covariance=cov)
    twc = t[g + "TwistWithCovariance"](twist=twist, covariance=cov)
    nine = np.zeros(9, dtype=np.float64)
    imu = t["sensor_msgs/msg/Imu"](
        header=hdr,
        orientation=q,
        orientation_covariance=nine,
        angular_velocity=still,
        angular_velocity_covariance=nine,
        linear_acceleration=still,
        linear_acceleration_covariance=nine,
    )
    odom = t["nav_msgs/msg/Odometry"](header=hdr, child_frame_id="base", pose=pwc, twist=twc)
    return {
        "attitude": {
            g + "QuaternionStamped": t[g + "QuaternionStamped"](header=hdr, quaternion=q),
            g + "PoseStamped": t[g + "PoseStamped"](header=hdr, pose=pose),
            g + "PoseWithCovarianceStamped": t[g + "PoseWithCovarianceStamped"](
                header=hdr, pose=pwc
            ),
            "nav_msgs/msg/Odometry": odom,
            "sensor_msgs/msg/Imu": imu,
            g + "Quaternion": q,
        },
        "velocity": {
            g + "Vector3Stamped": t[g + "Vector3Stamped"](header=hdr, vector=linear),
            g + "TwistStamped": t[g + "TwistStamped"](header=hdr, twist=twist),
            g + "TwistWithCovarianceStamped": t[g + "TwistWithCovarianceStamped"](
                header=hdr, twist=twc
            ),
            "nav_msgs/msg/Odometry": odom,
            g + "Vector3": linear,
        },
        "height": {
            "std_msgs/msg/Float32": t["std_msgs/msg/Float32"](data=np.float32(7.0)),
            "std_msgs/msg/Float64": t["std_msgs/msg/Float64"](data=7.0),
            g + "PoseStamped": t[g + "PoseStamped"](header=hdr, pose=pose),
            g + "PoseWithCovarianceStamped": t[g + "PoseWithCovarianceStamped"](
                header=hdr, pose=pwc
            ),
            "nav_msgs/msg/Odometry": odom,
            g + "PointStamped": t[g + "PointStamped"](header=hdr, point=point),
        },
        "gimbal": {
            g + "Vector3Stamped": t[g + "Vector3Stamped"](
                header=hdr, vector=vec(x=0.0, y=-45.0, z=0.0)
            ),
            g + "Vector3": vec(x=0.0, y=-45.0, z=0.0),
            g + "QuaternionStamped": t[g + "QuaternionStamped"](header=hdr, quaternion=qp),
            g + "Quaternion": qp,
            "mavros_msgs/msg/GimbalDeviceAttitudeStatus": t[
                "mavros_msgs/msg/GimbalDeviceAttitudeStatus"
            ](
                header=hdr,
                target_system=1,
                target_component=154,
                flags=12,
                q=qp,
                angular_velocity_x=np.float32(0.0),
                angular_velocity_y=np.float32(0.0),
                angular_velocity_z=np.float32(0.0),
                failure_flags=0,
            ),
        },
        "position": {
            g + "PointStamped": t[g + "PointStamped"](header=hdr, point=point),
            g + "PoseStamped": t[g + "PoseStamped"](header=hdr, pose=pose),
            g + "PoseWithCovarianceStamped": t[g + "PoseWithCovarianceStamped"](
                header=hdr, pose=pwc
            ),
            "nav_msgs/msg/Odometry": odom,
        },
        "landed": {
            "std_msgs/msg/UInt8": t["std_msgs/msg/UInt8"](data=np.uint8(1)),
            "std_msgs/msg/Int8": t["std_msgs/msg/Int8"](data=np.int8(1)),
            "std_msgs/msg/Bool": t["std_msgs/msg/Bool"](data=True),
            "mavros_msgs/msg/ExtendedState": t["mavros_msgs/msg/ExtendedState"](
                header=hdr, vtol_state=0, landed_state=1
            ),
        },
    }


EXPECTED = {
    "attitude": 30.0,
    "velocity": (1.0, 2.0, 0.0),
    "height": 7.0,
    "position": (3.0, 4.0, 7.0),
    "gimbal": -45.0,
    "landed": True,
}
FRAMES = {
    "attitude": "enu",
    "velocity": "enu",
    "height": "up",
    "gimbal": "frd",
    "position": "enu",
    "landed": "",
}


@pytest.mark.parametrize("ros1", [True, False], ids=["ros1", "ros2"])
def test_every_type_a_field_takes_reads_from_a_ros1_and_a_ros2_bag(tmp_path, ros1):
    from hil.log.telemetry import _value
    from hil.log.telemetry_spec import FIELD_TYPES, FieldSpec

    store = ROS1 if ros1 else ROS2
    msgs = _every_type(store, ros1)
    # Every type the section reads is here (the commands are compared, not read).
    assert {f: set(types) for f, types in FIELD_TYPES.items() if f != "commands"} == {
        f: set(m) for f, m in msgs.items()
    }
    rows = [(field, ty, msg) for field, by_type in msgs.items() for ty, msg in by_type.items()]
    path = tmp_path / ("all.bag" if ros1 else "all")
    writer = Writer1(path) if ros1 else Writer2(path, version=9)
    with writer:
        for i, (_, ty, msg) in enumerate(rows):
            if ros1:
                msgdef, md5 = store.generate_msgdef(ty, ros_version=1)
                conn = writer.add_connection(f"/t{i}", ty, msgdef=msgdef, md5sum=md5)
                writer.write(conn, 5 * 10**9, store.serialize_ros1(msg, ty))
            else:
                conn = writer.add_connection(f"/t{i}", ty, typestore=store)
                writer.write(conn, 5 * 10**9, store.serialize_cdr(msg, ty))
    with open_log(path) as log:
        got = {int(m.topic[2:]): m for m in log.messages()}
        assert log.problems == []
    assert len(got) == len(rows)
    for i, (field, ty, _) in enumerate(rows):
        m = got[i]
        assert m.typename == ty  # a ROS 1 name reads as the ROS 2 one
        spec = FieldSpec(field, m.topic, frame=FRAMES[field])
        assert _value(spec, ty, m.decode()) == pytest.approx(EXPECTED[field]), (field, ty)
