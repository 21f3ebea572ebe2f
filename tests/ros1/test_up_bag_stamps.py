"""A ``hil up --record`` recording as a ROS 1 bag: header stamps on the bag's clock.

hil up's nodes stamp stream time (from 0) and the recorder logs the receive time
(the real-time clock); the recording carries ``stamp_clock = stream`` in its ``hil``
metadata, so ``hil convert``'s bag moves the stamps by its first stamped message's
log time less its stamp. Read with Debian's real ``rosbag`` API: every header stamp
within a second of its bag time (before: 0 to 30 s against dates in 2020s).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil.bus import SessionError, ZenohConfig, ZenohTransport
from hil.log.conversion import convert
from hil.log.reader import open_log
from hil.up import Launch, run_up
from tests.ros1.support import require_ros1, run_ros_python

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"

_STAMPS = """
import json, sys
import rosbag
worst, n, stamped = 0.0, 0, 0
for topic, msg, t in rosbag.Bag(sys.argv[1]).read_messages():
    n += 1
    if hasattr(msg, 'header'):
        stamped += 1
        worst = max(worst, abs(msg.header.stamp.to_sec() - t.to_sec()))
print(json.dumps({'messages': n, 'stamped': stamped, 'worst_s': worst}))
"""


def test_a_hil_up_recording_converts_to_a_bag_whose_stamps_agree_with_its_times(tmp_path):
    require_ros1()
    try:
        ZenohTransport(ZenohConfig.loopback(0), node="probe").close()
    except SessionError as exc:
        pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
    log = tmp_path / "up.mcap"
    run_up(Launch(scenario=str(FIXTURE), grace_s=3.0), work_dir=tmp_path, record=log)
    with open_log(log) as reader:
        assert reader.metadata["hil"]["stamp_clock"] == "stream"
        assert "start_time_ns" not in reader.metadata["hil"]
    bag = tmp_path / "up.bag"
    convert(log, bag)
    done = run_ros_python(_STAMPS, str(bag))
    assert done.returncode == 0, done.stderr
    got = json.loads(done.stdout)
    print(f"\nhil up bag: {got}")
    assert got["stamped"] > 100, got
    assert got["worst_s"] < 1.0, got
    # hil reads its own bag back with the stamps it recorded (stream time).
    with open_log(log) as mcap, open_log(bag) as ros1:
        first = next(m for m in mcap.messages(topics=["/uav/state"]))
        again = next(m for m in ros1.messages(topics=["/uav/state"]))
        assert first.decode().header.stamp == again.decode().header.stamp
