"""A ``rosbag record`` of a ROS controller's ``hil up --ros1`` run: replayed and budgeted.

Real parts only: Debian's roscore and ``rosbag record`` (the real recorder, as a user
records the aircraft's ``/dji_sdk`` topics), the example controller under Debian's
Python, and ``hil up --ros1 --external jetson-runner --scenario linear`` with its
nodes as processes. The bag holds what the controller sees (the camera as
image_transport's ``compressed``, which the bridge encodes only while subscribed:
raw 1280x720 frames are 83 MB/s; the telemetry the ``dji-osdk`` preset reads) and
what it sends (``flight_control_setpoint_generic``, each Joy stamped with its
frame's capture stamp, and ``gimbal_angle_cmd``). ``hil replay --topic-map
dji-osdk`` compares hil's pipeline with those setpoints; ``hil budget --topic-map
dji-osdk`` reads the same setpoints the same way and judges their end to end.
``hil replay --ros1`` plays the bag to the example itself, unchanged, and compares
its setpoints with the log's; a changed release of it diverges, named by frame.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.json_contract import check_documented
from tests.ros1.support import (
    hil_ros1,
    hil_up_ros1,
    ros_env,
    roscore,
    run_controller,
    wait_ros1_line,
)

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ros1" / "dji_landing_controller.py"
JOY = "/dji_sdk/flight_control_setpoint_generic"
#: What the controller sees and sends, and the telemetry the dji-osdk preset reads.
RECORDED = (
    "/dji_sdk/main_camera_images/compressed",
    JOY,
    "/dji_sdk/gimbal_angle_cmd",
    "/dji_sdk/attitude",
    "/dji_sdk/velocity",
    "/dji_sdk/height_above_takeoff",
    "/dji_sdk/gimbal_angle",
    "/dji_sdk/local_position",
    "/dji_sdk/gps_position",
    "/dji_sdk/flight_status",
)


def _wait_recording(bag: Path, timeout_s: float = 30.0) -> None:
    """``rosbag record`` writes ``NAME.bag.active`` once it subscribed and opened it."""
    deadline = time.monotonic() + timeout_s
    active = bag.with_name(bag.name + ".active")
    while not active.exists():
        assert time.monotonic() < deadline, "rosbag record never opened its bag"
        time.sleep(0.2)


def _fly_and_record(tmp_path: Path, bag: Path) -> tuple[dict, str]:
    """The example lands through hil up while rosbag records; hil up's JSON, its stdout."""
    args = ("--scenario", "linear", "--json", "--quiet", "--join-timeout", "60")
    with roscore() as uri, hil_up_ros1(uri, *args) as up:
        rec = None
        try:
            _, types = wait_ros1_line(up, 60.0)
            ros = {**ros_env(uri), "PYTHONPATH": types, "ROS_HOME": str(tmp_path)}
            rec = subprocess.Popen(
                ["rosbag", "record", "--lz4", "-O", str(bag), *RECORDED],
                env=ros,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                start_new_session=True,  # SIGINT to its group: it closes the bag
            )
            _wait_recording(bag)
            example = subprocess.run(
                ["/usr/bin/python3", str(EXAMPLE)],
                env=ros,
                capture_output=True,
                text=True,
                timeout=120,
            )
            out, err = up.communicate(timeout=120)
        finally:
            if rec is not None:
                os.killpg(rec.pid, signal.SIGINT)
                rec.wait(timeout=30)
    assert up.returncode == 0, err[-600:] + out[-1500:]
    return json.loads(out), example.stdout


def _hil(*args: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-m", "hil.cli", *args, "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode in (0, 1), done.stderr[-800:]
    return json.loads(done.stdout)


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict, str]:
    """One recorded run for the module: the bag, hil up's JSON, the example's stdout."""
    tmp = tmp_path_factory.mktemp("ros1bag")
    bag = tmp / "ros1.bag"
    doc, example_out = _fly_and_record(tmp, bag)
    return bag, doc, example_out


def _replay_to(bag: Path, controller: Path, tmp: Path) -> tuple[dict, str]:
    """``hil replay --ros1`` of ``bag`` with ``controller`` started on its line."""
    cmd = [sys.executable, "-m", "hil.cli", "replay", str(bag), "--topic-map", "dji-osdk"]
    with roscore() as uri, hil_ros1(uri, *cmd, "--ros1", "--json") as replay:
        _, types = wait_ros1_line(replay, 60.0)
        example = run_controller(controller, uri, types, tmp, 180.0)
        out, err = replay.communicate(timeout=60)
    assert replay.returncode == 0, err[-800:]
    return json.loads(out), example


def test_a_rosbag_of_a_ros1_run_replays_and_gets_its_latency(flown: tuple[Path, dict, str]) -> None:
    bag, doc, example_out = flown
    assert doc["verdict"] == "PASS", doc
    assert doc["commanded_by"] == "jetson_runner (external)"
    assert "landed True" in example_out, example_out
    size_mb = bag.stat().st_size / 1e6
    replayed = _hil("replay", str(bag), "--topic-map", "dji-osdk", "--quiet")
    budget = _hil("budget", str(bag), "--topic-map", "dji-osdk")
    compared, divergent = replayed["compared_frames"], replayed["divergent_frames"]
    print(
        f"\nros1 bag {size_mb:.1f} MB; replay: {divergent} of {compared} frames divergent "
        f"({divergent / compared:.0%}), by topic {replayed['divergent_by_topic']}; "
        f"budget: e2e {budget['e2e']}, {budget['unmatched_commands']} unmatched"
    )
    # The replay compared the example's own setpoints, frame by frame.
    assert JOY in replayed["divergent_by_topic"]
    assert compared > 50
    assert replayed["frames_lost"] == 0
    # The budget reads the setpoints as the replay does: one latency per frame compared.
    assert budget["source"] == "stamps"
    assert budget["e2e"]["count"] == compared
    # Capture (the frame's record time) to the setpoint's: at least the controller's
    # own work (a red mask in plain Python), below the run's 20 s.
    assert 0 < budget["e2e"]["p50_ms"] < budget["e2e"]["max_ms"] < 20_000


def test_the_bag_replays_through_the_unchanged_controller(
    flown: tuple[Path, dict, str], tmp_path: Path
) -> None:
    """The example, as it flew, answers the bag's frames as the log says it did."""
    bag, _, _ = flown
    body, example = _replay_to(bag, EXAMPLE, tmp_path)
    n, d = body["compared_frames"], body["divergent_frames"]
    print(f"\nhil replay --ros1: {d} of {n} frames divergent, {body['player']}")
    check_documented(body)  # exactly the keys docs/json.md lists for hil-replay-ros1
    assert body["decided_by"] == "ROS 1 controller (external)"
    assert n > 50
    assert body["player"]["authority_requests"] >= 1  # it took control as on the aircraft
    assert body["unanswered_frames"] == 0, example
    assert d <= 0.15 * n, body["divergences"][:5]


def test_a_changed_release_of_the_controller_diverges_at_its_first_changed_frame(
    flown: tuple[Path, dict, str], tmp_path: Path
) -> None:
    """The same controller with its forward gain raised by half: the replay names where."""
    bag, _, _ = flown
    source = EXAMPLE.read_text(encoding="utf-8")
    changed, n = re.subn(r"gain = 0\.08 \*", "gain = 0.12 *", source)
    assert n == 1
    release = tmp_path / "dji_landing_controller.py"
    release.write_text(changed, encoding="utf-8")
    body, _ = _replay_to(bag, release, tmp_path)
    print(
        f"\nchanged release: {body['divergent_frames']} of {body['compared_frames']} divergent, "
        f"first {body['first_divergence']}"
    )
    assert body["divergent_frames"] > 0.15 * body["compared_frames"]
    first = body["first_divergence"]
    assert first["field"] == "axes.0"  # body x: the forward axis, the one changed
    assert abs(first["replayed"]) > abs(first["recorded"])
