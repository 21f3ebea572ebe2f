"""Every ROS 1 bag hil writes is read in full by Debian's real ROS 1 (ros_comm 1.15.15).

For each bag (``hil convert`` of the fixture MCAP with each ``--compression``, and
the committed fixtures/logs/landing.bag): ``rosbag check`` says no migration is
needed, the ``rosbag`` Python API deserializes every message (counts per topic equal
``hil info``'s; standard types carry Noetic's MD5; header stamps are on the log's
clock and ``header.seq`` counts from 1), and ``rosbag play`` on a real roscore
delivers every message to a rospy node that subscribes to every topic with
``AnyMsg`` and counts.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from hil.log.conversion import convert
from hil.log.info import log_info
from tests.ros1.msg_packages import python_messages
from tests.ros1.support import ROS_PYTHON, require_ros1, ros_env, roscore, run_ros_python

ROOT = Path(__file__).resolve().parents[2]
FIXTURE_MCAP = ROOT / "fixtures" / "logs" / "landing.mcap"
FIXTURE_BAG = ROOT / "fixtures" / "logs" / "landing.bag"
BAGS = ("lz4", "bz2", "none", "fixture")


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    require_ros1()
    root = tmp_path_factory.mktemp("ros1bags")
    bags = {"fixture": FIXTURE_BAG}
    for compression in ("lz4", "bz2", "none"):
        bags[compression] = root / f"{compression}.bag"
        convert(FIXTURE_MCAP, bags[compression], compression=compression)
    return bags, python_messages(root)


def _env(pythonpath: Path, uri: str | None = None) -> dict[str, str]:
    env = ros_env(uri)
    env["PYTHONPATH"] = str(pythonpath)
    return env


def _counts(path: Path) -> dict[str, int]:
    return {t.topic: t.count for t in log_info(path).topics}


@pytest.mark.parametrize("name", BAGS)
def test_rosbag_check_needs_no_migration(made, name):
    bags, pythonpath = made
    done = subprocess.run(
        ["rosbag", "check", str(bags[name])],
        env=_env(pythonpath),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "Bag file does not need any migrations." in done.stdout, done.stdout


_READ = """
import collections, json, sys
import rosbag
import sensor_msgs.msg, geometry_msgs.msg
bag = rosbag.Bag(sys.argv[1])
counts, seqs, stamps, md5 = collections.Counter(), collections.defaultdict(list), [], {}
for conn in bag._connections.values():
    md5[conn.topic] = (conn.datatype, conn.md5sum)
for topic, msg, t in bag.read_messages():
    counts[topic] += 1
    if hasattr(msg, 'header'):
        seqs[topic].append(msg.header.seq)
        if topic == '/camera/camera_info':
            stamps.append((msg.header.stamp.to_nsec(), t.to_nsec()))
known = {'sensor_msgs/CameraInfo': sensor_msgs.msg.CameraInfo._md5sum,
         'geometry_msgs/PointStamped': geometry_msgs.msg.PointStamped._md5sum,
         'sensor_msgs/CompressedImage': sensor_msgs.msg.CompressedImage._md5sum}
print(json.dumps({'counts': counts, 'seqs': seqs, 'stamps': stamps, 'md5': md5, 'known': known}))
"""


@pytest.mark.parametrize("name", BAGS)
def test_the_rosbag_api_reads_every_message(made, name):
    bags, _ = made
    done = run_ros_python(_READ, str(bags[name]))
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    assert got["counts"] == _counts(bags[name])
    for _topic, (datatype, md5) in got["md5"].items():
        if datatype in got["known"]:
            assert md5 == got["known"][datatype], datatype
    for topic, seqs in got["seqs"].items():
        assert seqs == list(range(1, len(seqs) + 1)), topic
    # The capture stamp is the log time of the camera's messages: the log's clock.
    assert got["stamps"]
    assert all(stamp == t for stamp, t in got["stamps"])


def test_hil_info_counts_header_seq_gaps_of_a_ros1_bag(made):
    bags, _ = made
    for topic in log_info(bags["lz4"]).topics:
        if topic.type == "foxglove_msgs/msg/ImageAnnotations":
            assert topic.lost is None  # no Header, no frame_seq: unknown
            continue
        assert topic.lost == 0, topic
        assert topic.lost_source in ("header-seq", "frame_seq"), topic


_SUBSCRIBE = """
import json, sys, time
import rospy
want = json.loads(sys.argv[1])  # every topic's count in the bag: done once all came
topics = sorted(want)
counts = dict.fromkeys(topics, 0)
def counter(topic):
    def cb(_msg):
        counts[topic] += 1
    return cb
rospy.init_node('hil_count', anonymous=True, disable_signals=True)
subs = [rospy.Subscriber(t, rospy.AnyMsg, counter(t), queue_size=10000) for t in topics]
print('ready', flush=True)
deadline, last, total = time.monotonic() + 90, time.monotonic(), 0
while time.monotonic() < deadline and counts != want:
    time.sleep(0.1)
    now = sum(counts.values())
    if now != total:
        total, last = now, time.monotonic()
    elif total and time.monotonic() - last > 3.0:
        break  # silent for 3 s with some missing: say what came
time.sleep(0.3)  # one more that should not be there would show
print(json.dumps(counts), flush=True)
"""


@pytest.mark.parametrize("name", ["lz4", "bz2", "fixture"])
def test_rosbag_play_delivers_every_message(made, name):
    bags, pythonpath = made
    expected = _counts(bags[name])
    with roscore() as uri:
        sub = subprocess.Popen(
            [ROS_PYTHON, "-c", _SUBSCRIBE, json.dumps(expected)],
            env=_env(pythonpath, uri),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert sub.stdout is not None
            assert sub.stdout.readline().strip() == "ready"
            play = subprocess.run(
                ["rosbag", "play", "-q", "-d", "2", "-r", "2", str(bags[name])],
                env=_env(pythonpath, uri),
                capture_output=True,
                text=True,
                timeout=120,
                check=False,
            )
            assert play.returncode == 0, play.stderr
            out, err = sub.communicate(timeout=120)
        finally:
            if sub.poll() is None:
                sub.kill()
                sub.wait()
    assert sub.returncode == 0, err
    assert json.loads(out.strip().splitlines()[-1]) == expected
