"""``hil budget LOG --topic-map``: a foreign bag's end to end from its setpoints' stamps.

The bag is written by Debian's real ``rosbag`` API, as a ``rosbag record`` of the DJI
wrapper's topics would hold them: the camera (image_transport's compressed) stamped on
a simulation clock that starts at 0, and the generic setpoint (``sensor_msgs/Joy``)
stamped with its frame's capture stamp, each message at its record time on the
recorder's own clock (here 1000 s later). Every latency is known by construction.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hil.budget import log_budget
from hil.errors import UsageError
from tests.ros1.support import require_ros1, run_ros_python

ROOT = Path(__file__).resolve().parents[2]
CAMERA = "/dji_sdk/main_camera_images/compressed"
JOY = "/dji_sdk/flight_control_setpoint_generic"
#: The recorder's clock less the frames' stamps for the soonest frame (s).
OFFSET_S = 1000.0

_WRITE = """
import json, sys
import rosbag, rospy
from sensor_msgs.msg import CompressedImage, Joy
spec = json.loads(sys.argv[2])
with rosbag.Bag(sys.argv[1], "w") as bag:
    for stamp, delay in spec["frames"]:
        img = CompressedImage(format="jpeg", data=b"\\xff\\xd8\\xff\\xd9")
        img.header.stamp = rospy.Time.from_sec(stamp)
        bag.write(spec["camera"], img, rospy.Time.from_sec(stamp + spec["offset"] + delay))
    for stamp, record in spec["joys"]:
        joy = Joy(axes=[0.5, 0.0, 0.0, 0.0, 75.0])
        joy.header.stamp = rospy.Time.from_sec(stamp)
        bag.write(spec["joy"], joy, rospy.Time.from_sec(record))
"""


def _bag(path: Path, frames: list[tuple[float, float]], joys: list[tuple[float, float]]) -> Path:
    require_ros1()
    done = run_ros_python(
        _WRITE,
        str(path),
        json.dumps(
            {"frames": frames, "joys": joys, "camera": CAMERA, "joy": JOY, "offset": OFFSET_S}
        ),
    )
    assert done.returncode == 0, done.stderr[-800:]
    return path


def test_each_frame_is_judged_once_from_its_capture_stamp_to_its_first_setpoint(tmp_path):
    # Frames every 125 ms; the first reaches the recorder at once, the others 5 ms late.
    frames = [(1.0 + 0.125 * i, 0.0 if i == 0 else 0.005) for i in range(4)]
    at = OFFSET_S
    joys = [
        (1.0, at + 1.040),  # frame 0: 40 ms
        (1.0, at + 1.100),  # frame 0 again (the sender kept its last setpoint): a repeat
        (1.125, at + 1.125 + 0.060),  # frame 1: 60 ms
        (1.375, at + 1.375 + 0.090),  # frame 3: 90 ms (frame 2 never answered)
        (9.0, at + 9.1),  # a frame the bag lacks: frame 3 named again, a repeat
        (0.5, at + 0.6),  # before the first frame: no frame of its own, counted
    ]
    bag = _bag(tmp_path / "dji.bag", frames, joys)
    found = log_budget(bag, 8.0, None, "dji-osdk")
    assert found.source == "stamps"
    e2e = found.report.e2e
    assert e2e.count == 3
    assert e2e.max_ns == pytest.approx(90e6, abs=1e3)
    assert e2e.p50_ns == pytest.approx(60e6, abs=1e3)
    assert found.unmatched == 1


def test_without_the_topic_map_the_bag_has_no_commands_to_judge(tmp_path):
    bag = _bag(tmp_path / "dji.bag", [(1.0, 0.0)], [(1.0, OFFSET_S + 1.05)])
    with pytest.raises(UsageError, match="no /dji/flight_control command"):
        log_budget(bag, 8.0)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", "budget", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_the_cli_prints_the_latency_and_refuses_a_bad_map_in_one_line(tmp_path):
    bag = _bag(tmp_path / "dji.bag", [(1.0, 0.0)], [(1.0, OFFSET_S + 1.05)])
    done = _cli(str(bag), "--topic-map", "dji-osdk", "--json")
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["e2e"]["p50_ms"] == pytest.approx(50.0, abs=1e-3)
    bad = _cli(str(bag), "--topic-map", "no-such-preset")
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1, bad.stderr
    assert "--topic-map" in bad.stderr
    live = _cli("--live", "--topic-map", "dji-osdk")
    assert live.returncode == 2, live.stderr
    assert "--topic-map" in live.stderr
