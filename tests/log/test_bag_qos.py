"""A rosbag2 folder whose metadata.yaml QoS text differs from its .db3 still reads whole.

rosbag2 writes infinite QoS durations into the ``.db3`` as (2147483647, 4294967295)
and may write them as 0 into ``metadata.yaml`` (ros2/rosbag2's own ``talker`` test
bag is such a folder); rosbags pairs the two only when the texts are equal, so
without care the bag reads as 0 messages with no problem reported.
"""

from __future__ import annotations

import sqlite3

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore

from hil.log.reader import open_log

QOS_DB = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
    "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false"
)


def _talker(path):
    store = get_typestore(Stores.ROS2_HUMBLE)
    string = store.types["std_msgs/msg/String"]
    with Writer(path, version=8, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conn = writer.add_connection(
            "/topic", "std_msgs/msg/String", typestore=store, offered_qos_profiles=parse_qos(QOS_DB)
        )
        for i in range(20):
            data = store.serialize_cdr(string(data=f"Hello World: {i}"), "std_msgs/msg/String")
            writer.write(conn, 1_585_866_235_000_000_000 + i * 500_000_000, data)
    meta = path / "metadata.yaml"
    text = meta.read_text()
    assert "2147483647" in text  # the writer put the .db3's text there: make them differ
    meta.write_text(text.replace("2147483647", "0").replace("4294967295", "0"))
    return store


def test_every_message_is_read_when_the_yaml_qos_differs_from_the_db3(tmp_path):
    store = _talker(tmp_path / "talker")
    with open_log(tmp_path / "talker") as log:
        assert log.message_counts == {"/topic": 20}
        got = list(log.messages())
        assert log.problems == []
    assert [m.log_time_ns for m in got] == [
        1_585_866_235_000_000_000 + i * 500_000_000 for i in range(20)
    ]
    texts = [store.deserialize_cdr(m.data, "std_msgs/msg/String").data for m in got]
    assert texts == [f"Hello World: {i}" for i in range(20)]


def test_messages_the_metadata_counts_but_the_db3_lacks_are_a_problem(tmp_path):
    _talker(tmp_path / "talker")
    (db,) = (tmp_path / "talker").glob("*.db3")
    with sqlite3.connect(db) as conn:
        conn.execute("DELETE FROM messages WHERE id > 15")
    with open_log(tmp_path / "talker") as log:
        got = list(log.messages())
        problems = [(p.kind, p.topic, p.messages) for p in log.problems]
    assert len(got) == 15
    assert problems == [("missing", "/topic", 5)]
