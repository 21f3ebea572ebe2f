"""What hil writes, as ROS 2 tools read it: rosbag2's QoS metadata and ROS 2 type names.

Every bag here is written by the test with rosbags (ROS 1 and ROS 2 writers) and every
MCAP is decoded with mcap-ros2-support, the decoder Foxglove's Python tools use.
"""

from __future__ import annotations

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Reader as Reader2
from rosbags.rosbag2 import Writer as Writer2
from rosbags.rosbag2.metadata import dump_qos_v8, parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from hil.cli import main
from hil.log import McapWriter, convert, open_log
from hil.log.qos import HIL_PROFILE, LATCHED_PROFILE, dump_profiles
from hil.log.type_names import is_ros2_name, plan_names, valid_name
from hil.msgs import DETECTION, encode, header, new, rihs01

T0 = 1_700_000_000_000_000_000

# ROS 1 definitions as a Noetic bag carries them (tf/tfMessage is not in rosbags' store).
TF_MESSAGE = "geometry_msgs/TransformStamped[] transforms\n"
FOO_STATUS = "uint8 OK=0\nstd_msgs/Header header\nuint8 level\nstring text\n"


def _ros1_store():
    store = get_typestore(Stores.ROS1_NOETIC)
    store.register(get_types_from_msg(TF_MESSAGE, "tf/msg/tfMessage"))
    store.register(get_types_from_msg(FOO_STATUS, "my_pkg/msg/fooStatus"))
    return store


def _write_ros1(path):
    store = _ros1_store()
    tf_cls = store.types["tf/msg/tfMessage"]
    ts_cls = store.types["geometry_msgs/msg/TransformStamped"]
    hdr = store.types["std_msgs/msg/Header"]
    stamp = store.types["builtin_interfaces/msg/Time"]
    tr = store.types["geometry_msgs/msg/Transform"]
    vec = store.types["geometry_msgs/msg/Vector3"]
    quat = store.types["geometry_msgs/msg/Quaternion"]
    foo = store.types["my_pkg/msg/fooStatus"]
    log = store.types["rosgraph_msgs/msg/Log"]
    with Writer1(path) as w:
        conns = {}
        for topic, typename, latching in (
            ("/tf", "tf/msg/tfMessage", 0),
            ("/status", "my_pkg/msg/fooStatus", 1),
            ("/rosout", "rosgraph_msgs/msg/Log", 0),
        ):
            msgdef, md5 = store.generate_msgdef(typename, ros_version=1)
            conns[topic] = w.add_connection(
                topic, typename, msgdef=msgdef, md5sum=md5, latching=latching
            )
        for i in range(3):
            t = T0 + i * 100_000_000
            h = hdr(seq=i, stamp=stamp(sec=t // 10**9, nanosec=t % 10**9), frame_id="map")
            tfs = tf_cls(
                transforms=[
                    ts_cls(
                        header=h,
                        child_frame_id="base_link",
                        transform=tr(
                            translation=vec(x=float(i), y=0.0, z=1.0),
                            rotation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                        ),
                    )
                ]
            )
            w.write(conns["/tf"], t, store.serialize_ros1(tfs, "tf/msg/tfMessage"))
            status = foo(header=h, level=i, text=f"s{i}")
            w.write(conns["/status"], t, store.serialize_ros1(status, "my_pkg/msg/fooStatus"))
            entry = log(
                header=h,
                level=2,
                name="n",
                msg="m",
                file="f",
                function="g",
                line=1,
                topics=["/tf"],
            )
            w.write(conns["/rosout"], t, store.serialize_ros1(entry, "rosgraph_msgs/msg/Log"))


def _decoded(path):
    seen = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            seen.setdefault(channel.topic, []).append((schema.name, channel.metadata, decoded))
    return seen


def test_a_ros1_bag_converted_to_mcap_names_its_types_the_ros2_way_and_decodes(tmp_path):
    _write_ros1(tmp_path / "in.bag")
    report = convert(tmp_path / "in.bag", tmp_path / "out.mcap")
    seen = _decoded(tmp_path / "out.mcap")
    assert report.messages == 9
    tf = seen["/tf"]
    assert [s for s, _, _ in tf] == ["tf2_msgs/msg/TFMessage"] * 3
    assert [m.transforms[0].transform.translation.x for *_, m in tf] == [0.0, 1.0, 2.0]
    assert tf[0][1]["original_type"] == "tf/msg/tfMessage"
    status = seen["/status"]
    assert status[0][0] == "my_pkg/msg/FooStatus"
    assert [m.text for *_, m in status] == ["s0", "s1", "s2"]
    assert status[0][1]["original_type"] == "my_pkg/msg/fooStatus"
    rosout = seen["/rosout"]
    assert rosout[0][0] == "rosgraph_msgs/msg/Log"  # valid, and no equivalent of its shape
    assert "original_type" not in rosout[0][1]
    notes = "\n".join(report.notes)
    assert "tf/msg/tfMessage written as tf2_msgs/msg/TFMessage" in notes
    assert "my_pkg/msg/fooStatus has no ROS 2 equivalent" in notes
    assert "my_pkg/msg/FooStatus" in notes


def test_a_latched_ros1_topic_is_transient_local_in_the_mcap_and_the_ros2_bag(tmp_path):
    _write_ros1(tmp_path / "in.bag")
    convert(tmp_path / "in.bag", tmp_path / "out.mcap")
    seen = _decoded(tmp_path / "out.mcap")
    (latched,) = parse_qos(seen["/status"][0][1]["offered_qos_profiles"])
    assert latched.durability == QosDurability.TRANSIENT_LOCAL
    assert latched.reliability == QosReliability.RELIABLE
    (plain,) = parse_qos(seen["/tf"][0][1]["offered_qos_profiles"])
    assert plain.durability == QosDurability.VOLATILE
    convert(tmp_path / "in.bag", tmp_path / "out2")
    with Reader2(tmp_path / "out2") as reader:
        by_topic = {c.topic: c for c in reader.connections}
    assert by_topic["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
    assert by_topic["/status"].msgtype == "my_pkg/msg/FooStatus"
    qos = by_topic["/status"].ext.offered_qos_profiles
    assert [q.durability for q in qos] == [QosDurability.TRANSIENT_LOCAL]


def test_the_cli_says_which_types_it_renamed(tmp_path, capsys):
    _write_ros1(tmp_path / "in.bag")
    assert main(["convert", str(tmp_path / "in.bag"), str(tmp_path / "out.mcap")]) == 0
    err = capsys.readouterr().err
    assert "note: type tf/msg/tfMessage written as tf2_msgs/msg/TFMessage" in err


def test_hil_mcap_channels_carry_rosbag2s_qos_and_type_hash(tmp_path):
    path = tmp_path / "a.mcap"
    with McapWriter(path) as w:
        msg = new(DETECTION, header=header(5, "cam"), frame_seq=1)
        w.write_message("/hil/detection", DETECTION, encode(msg, DETECTION), 5, 5)
    ((schema, meta, decoded),) = _decoded(path)["/hil/detection"]
    assert schema == DETECTION
    assert decoded.frame_seq == 1
    assert meta["topic_type_hash"] == rihs01(DETECTION)
    (qos,) = parse_qos(meta["offered_qos_profiles"])
    assert qos.history == QosHistory.KEEP_LAST
    assert qos.depth == 10
    assert qos.reliability == QosReliability.RELIABLE
    assert qos.durability == QosDurability.VOLATILE
    assert qos.liveliness == QosLiveliness.AUTOMATIC
    assert qos.deadline == QosTime(9_223_372_036, 854_775_807)  # rmw's infinite
    with open_log(path) as log:
        assert log.qos == {"/hil/detection": dump_profiles([HIL_PROFILE])}


def test_the_qos_text_is_what_a_version_8_bag_writes():
    # Integer policies, not version 9's names: Humble's player reads integers only
    # and throws on a name, so a bare hil MCAP writes what a version-8 folder holds
    # (rosbags' dump_qos_v8, the function write_rosbag2's folders are written with).
    text = dump_profiles([LATCHED_PROFILE])
    assert text == dump_qos_v8(parse_qos(text))
    (item,) = yaml.safe_load(text)
    assert (item["history"], item["depth"], item["reliability"], item["durability"]) == (
        1,  # keep_last
        1,
        1,  # reliable
        1,  # transient_local
    )
    assert item["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert item["avoid_ros_namespace_conventions"] is False
    # The reader accepts both: version 9's named policies parse to the same profile.
    named = "- history: keep_last\n  depth: 1\n  reliability: reliable\n"
    named += "  durability: transient_local\n  deadline: {sec: 9223372036, nsec: 854775807}\n"
    named += "  lifespan: {sec: 9223372036, nsec: 854775807}\n  liveliness: automatic\n"
    named += "  liveliness_lease_duration: {sec: 9223372036, nsec: 854775807}\n"
    named += "  avoid_ros_namespace_conventions: false"
    assert parse_qos(named) == parse_qos(text)


def _write_ros2(path):
    """A ROS 2 bag of std_msgs/String offered best effort, depth 5; returns the QoS."""
    store = get_typestore(Stores.ROS2_JAZZY)
    best_effort = Qos(
        QosHistory.KEEP_LAST,
        5,
        QosReliability.BEST_EFFORT,
        QosDurability.VOLATILE,
        QosTime(0, 0),
        QosTime(0, 0),
        QosLiveliness.AUTOMATIC,
        QosTime(0, 0),
        False,
    )
    string = store.types["std_msgs/msg/String"]
    with Writer2(path, version=9) as w:
        conn = w.add_connection(
            "/chatter", "std_msgs/msg/String", typestore=store, offered_qos_profiles=[best_effort]
        )
        for i in range(3):
            w.write(conn, T0 + i, store.serialize_cdr(string(data=f"hi {i}"), conn.msgtype))
    return best_effort


def test_a_ros2_bags_qos_survives_conversion_to_mcap_and_back(tmp_path):
    best_effort = _write_ros2(tmp_path / "in")
    convert(tmp_path / "in", tmp_path / "mid.mcap")
    ((_, meta, decoded), *_) = _decoded(tmp_path / "mid.mcap")["/chatter"]
    assert decoded.data == "hi 0"
    (qos,) = parse_qos(meta["offered_qos_profiles"])
    assert (qos.reliability, qos.depth) == (QosReliability.BEST_EFFORT, 5)
    convert(tmp_path / "mid.mcap", tmp_path / "out")
    with Reader2(tmp_path / "out") as reader:
        (conn,) = reader.connections
        assert conn.ext.offered_qos_profiles == [best_effort]


def test_type_names_follow_rosidls_rules():
    assert is_ros2_name("tf2_msgs/msg/TFMessage")
    for bad in ("tf/msg/tfMessage", "My_pkg/msg/A", "a__b/msg/A", "a_/msg/A", "a/msg/A_b"):
        assert not is_ros2_name(bad)
    for name in ("tf/msg/tfMessage", "My-Pkg/msg/foo_bar", "9x/msg/_a", "a__b_/msg/x"):
        assert is_ros2_name(valid_name(name)), name


def test_a_renamed_type_keeps_its_fields_and_decodes_the_same_bytes():
    # The CDR does not change: the renamed type decodes the bytes as the original did.
    store = _ros1_store()
    from hil.msgs.typestore import get_typestore as hil_store

    ours = hil_store()
    text = store.generate_msgdef("my_pkg/msg/fooStatus", ros_version=2)[0]
    ours.register(
        {
            k: v
            for k, v in get_types_from_msg(text, "my_pkg/msg/fooStatus").items()
            if k not in ours.fielddefs
        }
    )
    naming = plan_names({"/status": "my_pkg/msg/fooStatus"})
    new_name = naming.name_of("my_pkg/msg/fooStatus")
    assert new_name == "my_pkg/msg/FooStatus"
    cls = ours.types["my_pkg/msg/fooStatus"]
    msg = cls(
        header=ours.types["std_msgs/msg/Header"](
            stamp=ours.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="x"
        ),
        level=np.uint8(3),
        text="t",
    )
    data = ours.serialize_cdr(msg, "my_pkg/msg/fooStatus")
    back = ours.deserialize_cdr(data, new_name)
    assert (back.level, back.text, back.header.frame_id) == (3, "t", "x")
    # Planned again (a second conversion in the same process): the same name.
    assert (
        plan_names({"/status": "my_pkg/msg/fooStatus"}).name_of("my_pkg/msg/fooStatus") == new_name
    )
