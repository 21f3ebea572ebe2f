"""Foxglove's own readers decode what hil writes and converts (tools/foxglove_decode).

@mcap/core reads the container, @foxglove/rosmsg parses the ros2msg schemas and
@foxglove/rosmsg2-serialization the CDR: what Foxglove Studio does with a file. The
logs are written here: a ROS 1 bag with tf/tfMessage, a latched topic and a type
with an invalid ROS 2 name, and a ROS 2 bag with its own QoS, both converted to
MCAP; hil's own recording; and the DJI field log. Skipped without node or without
`make foxglove` (the pinned npm packages).
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from hil.log import convert

from .fieldlog import write_field_log
from .test_ros2_tooling import _write_ros1, _write_ros2

TOOL = Path(__file__).resolve().parents[2] / "tools" / "foxglove_decode"
NATIVE = Path(__file__).resolve().parents[2] / "fixtures" / "logs" / "landing.mcap"

pytestmark = pytest.mark.skipif(
    shutil.which("node") is None or not (TOOL / "node_modules" / "@mcap" / "core").is_dir(),
    reason="needs node and `make foxglove` (tools/foxglove_decode)",
)


def test_foxglove_decodes_every_message_of_every_log_hil_writes_or_converts(tmp_path):
    _write_ros1(tmp_path / "ros1.bag")
    convert(tmp_path / "ros1.bag", tmp_path / "from_ros1.mcap")
    _write_ros2(tmp_path / "ros2")
    convert(tmp_path / "ros2", tmp_path / "mid.mcap")
    write_field_log(tmp_path / "field.mcap")
    files = [tmp_path / "from_ros1.mcap", tmp_path / "mid.mcap", tmp_path / "field.mcap", NATIVE]
    run = subprocess.run(
        ["node", str(TOOL / "decode.mjs"), *map(str, files)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    results = [json.loads(line) for line in run.stdout.splitlines()]
    assert run.returncode == 0, run.stdout + run.stderr
    assert [Path(r["file"]).name for r in results] == [f.name for f in files]
    for result in results:
        for topic, entry in result["topics"].items():
            assert entry["error"] is None, (result["file"], topic, entry)
            assert entry["decoded"] > 0, (result["file"], topic)
    ros1 = results[0]["topics"]
    assert ros1["/tf"]["schema"] == "tf2_msgs/msg/TFMessage"
    assert ros1["/status"]["schema"] == "my_pkg/msg/FooStatus"
    for result in results[:3]:  # written by this release: rosbag2's channel metadata
        for entry in result["topics"].values():
            assert {"offered_qos_profiles", "topic_type_hash"} <= set(entry["metadata"])
