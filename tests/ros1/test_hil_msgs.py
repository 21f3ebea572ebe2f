"""ros/hil_msgs builds in a real catkin workspace, and ROS 1 reads hil's types with it.

Debian's ``catkin_make`` builds the committed package (genmsg and genpy, the steps
every catkin workspace runs); then, in Debian's Python: the MD5 sum of each generated
class and of ``rosmsg md5`` equal the ones hil writes into its ROS 1 bag
(``hil convert`` of the fixture MCAP; the real ``rosbag`` API reads the connection
records), the generated classes deserialize every hil_msgs message of that bag, as
the real ``rosbag`` API's ``read_messages`` reads it (roslz4 chunks), to the values
rosbags decodes with the bag's own definitions, and so does ``rosbag``'s own class
of each connection; ``rostopic echo -b`` shows every hil detection of the bag; and a
rospy node publishing one with the generated class is shown by the real ``rostopic
echo``.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hil.log import convert
from hil.msgs import HIL_TYPES

from .support import require_ros1, ros_env, roscore

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "ros" / "hil_msgs"
LANDING = ROOT / "fixtures" / "logs" / "landing.mcap"
ROS1_NAMES = {t.replace("/msg/", "/") for t in HIL_TYPES}


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Path:
    """A catkin workspace with ros/hil_msgs, built by Debian's catkin_make."""
    require_ros1("catkin_make", "cmake")
    ws = tmp_path_factory.mktemp("catkin_ws")
    shutil.copytree(PACKAGE, ws / "src" / "hil_msgs")
    env = ros_env() | {"ROS_VERSION": "1"}
    done = subprocess.run(
        ["catkin_make", "-C", str(ws), "-j1"],
        cwd=ws,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    return ws


def _env(ws: Path, uri: str | None = None) -> dict[str, str]:
    """A ROS 1 tool's environment with the workspace's devel space on its paths."""
    return ros_env(uri) | {
        "PYTHONPATH": str(ws / "devel" / "lib" / "python3" / "dist-packages"),
        "ROS_PACKAGE_PATH": f"{ws / 'src'}:/usr/share",
        "ROS_VERSION": "1",
    }


def _plain(value: object) -> object:
    """A rosbags message as JSON-ready values (the stamp in nanoseconds)."""
    if dataclasses.is_dataclass(value):
        # rosbags keeps constants (UPPER_CASE) as fields; genpy as class attributes.
        names = [f.name for f in dataclasses.fields(value) if f.name[0].islower()]
        fields = {f: _plain(getattr(value, f)) for f in names}
        if set(fields) == {"sec", "nanosec"}:
            return int(fields["sec"]) * 10**9 + int(fields["nanosec"])  # type: ignore[call-overload]
        return fields
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


@pytest.fixture(scope="module")
def hil_bag(tmp_path_factory) -> tuple[Path, Path]:
    """hil's ROS 1 bag of the fixture, and a JSON of its hil_msgs messages.

    The JSON holds, per topic, the type, the MD5 sum, each message's bytes (hex) and
    the values rosbags decodes from them with the bag's own definitions.
    """
    tmp = tmp_path_factory.mktemp("hil_bag")
    bag = tmp / "landing.bag"
    convert(LANDING, bag)
    found: dict[str, dict[str, object]] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.msgtype in HIL_TYPES]
        for conn in conns:
            found[conn.topic] = {"type": conn.msgtype, "md5": conn.digest, "raw": [], "values": []}
        for conn, _, raw in reader.messages(connections=conns):
            entry = found[conn.topic]
            entry["raw"].append(bytes(raw).hex())  # type: ignore[attr-defined]
            entry["values"].append(_plain(reader.deserialize(raw, conn.msgtype)))  # type: ignore[attr-defined]
    assert {e["type"] for e in found.values()} == set(HIL_TYPES)
    data = tmp / "messages.json"
    data.write_text(json.dumps(found))
    return bag, data


# Debian's Python: each connection's MD5 from rosbag's index, and the generated
# classes' MD5s and decoded values.
_DECODE = r"""
import importlib, json, sys
import genpy, rosbag

def plain(v):
    if isinstance(v, genpy.TVal):
        return v.to_nsec()
    if hasattr(v, "_slot_types"):
        return {s: plain(getattr(v, s)) for s in v.__slots__}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v

bag, data = sys.argv[1:3]
expected = json.load(open(data))
raw, own = {t: [] for t in expected}, {t: [] for t in expected}
with rosbag.Bag(bag) as b:
    bag_md5 = {c.topic: (c.datatype, c.md5sum) for c in b._get_connections()}
    # rosbag's own reading: the bytes (raw=True), and its class from the bag's text.
    for topic, (datatype, body, md5, _, _), _ in b.read_messages(topics=list(expected), raw=True):
        raw[topic].append((datatype, md5, body.hex()))
    for topic, msg, _ in b.read_messages(topics=list(expected)):
        own[topic].append(plain(msg))
out = {}
for topic, entry in expected.items():
    pkg, name = entry["type"].split("/msg/")
    cls = getattr(importlib.import_module(pkg + ".msg"), name)
    values = [plain(cls().deserialize(bytes.fromhex(r[2]))) for r in raw[topic]]
    out[topic] = {"bag": bag_md5[topic], "class": [cls._type, cls._md5sum], "values": values,
                  "read": [list(r) for r in raw[topic]], "own": own[topic]}
print(json.dumps(out))
"""


def test_the_generated_classes_have_hils_md5s_and_decode_its_bag(workspace, hil_bag):
    bag, data = hil_bag
    done = subprocess.run(
        ["/usr/bin/python3", "-c", _DECODE, str(bag), str(data)],
        env=_env(workspace),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    seen = json.loads(done.stdout)
    expected = json.loads(data.read_text())
    assert {s["bag"][0] for s in seen.values()} == ROS1_NAMES
    for topic, got in seen.items():
        assert got["class"] == got["bag"], topic  # ROS 1 type name and MD5 sum
        # rosbag read the bytes rosbags reads, under the generated class's type and MD5.
        assert [r[2] for r in got["read"]] == expected[topic]["raw"], topic
        assert {(r[0], r[1]) for r in got["read"]} == {tuple(got["class"])}, topic
        assert got["values"] == expected[topic]["values"], topic
        assert got["own"] == expected[topic]["values"], topic
        assert len(got["values"]) == 56


def test_rostopic_echo_b_shows_every_hil_detection_of_the_bag(workspace, hil_bag):
    bag, data = hil_bag
    values = json.loads(data.read_text())["/hil/detection"]["values"]
    echo = subprocess.run(
        ["rostopic", "echo", "-b", str(bag), "/hil/detection"],
        env=_env(workspace),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert echo.returncode == 0, echo.stderr[-2000:]
    shown = [
        line.split(":")[1].strip()
        for line in echo.stdout.splitlines()
        if line.startswith("frame_seq:")
    ]
    assert shown == [str(v["frame_seq"]) for v in values]


def test_rosmsg_computes_the_md5s_hil_writes(workspace, hil_bag):
    _, data = hil_bag
    md5s = {
        e["type"].replace("/msg/", "/"): e["md5"] for e in json.loads(data.read_text()).values()
    }
    for name, md5 in sorted(md5s.items()):
        done = subprocess.run(
            ["rosmsg", "md5", name],
            env=_env(workspace),
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip() == md5, name


_PUBLISH = r"""
import sys, rospy
from hil_msgs.msg import Detection
rospy.init_node("hil_detection_pub", disable_signals=True)
msg = Detection().deserialize(bytes.fromhex(sys.argv[1]))
pub = rospy.Publisher("/hil/detection", Detection, queue_size=1, latch=True)
pub.publish(msg)
rospy.sleep(60)
"""


def test_rostopic_echo_shows_a_hil_detection(workspace, hil_bag):
    _, data = hil_bag
    entry = json.loads(data.read_text())["/hil/detection"]
    frame_seq = entry["values"][5]["frame_seq"]
    with roscore() as uri:
        env = _env(workspace, uri)
        pub = subprocess.Popen(
            ["/usr/bin/python3", "-c", _PUBLISH, entry["raw"][5]],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        try:
            echo = subprocess.run(
                ["rostopic", "echo", "-n", "1", "/hil/detection"],
                env=env,
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
            kind = subprocess.run(
                ["rostopic", "type", "/hil/detection"],
                env=env,
                capture_output=True,
                text=True,
                timeout=30,
                check=False,
            )
        finally:
            pub.terminate()
            pub.wait(timeout=10)
    assert echo.returncode == 0, echo.stderr
    assert f"frame_seq: {frame_seq}" in echo.stdout
    assert f"found: {entry['values'][5]['found']}" in echo.stdout
    assert kind.stdout.strip() == "hil_msgs/Detection"
