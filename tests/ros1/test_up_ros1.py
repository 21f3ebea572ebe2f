"""``hil up --ros1``: an unchanged rospy dji_sdk controller lands through the ROS 1 bridge.

Real parts only: Debian's roscore, rosservice and rostopic, the example controller
under Debian's Python, and ``hil up`` with its nodes as processes. The master is the
test's (``ROS_MASTER_URI``: hil up joins it); the controller is started as a user
would, from the line ``hil up --ros1`` prints (the master and the PYTHONPATH of the
``dji_sdk`` classes).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from tests.ros1.support import require_ros1, ros_env, roscore

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ros1" / "dji_landing_controller.py"
_UP = (sys.executable, "-m", "hil.cli", "up", "--ros1", "--external", "jetson-runner")
_PUB = ("rostopic", "pub", "-1", "/dji_sdk/flight_control_setpoint_generic")
_LINE = re.compile(r"hil up: --ros1: ROS_MASTER_URI=(\S+) PYTHONPATH=(\S+)")


def _wait_line(proc: subprocess.Popen[str], timeout_s: float) -> tuple[str, str]:
    assert proc.stderr is not None
    deadline = time.monotonic() + timeout_s
    seen = []
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        if m := _LINE.search(line):
            return m.group(1), m.group(2)
    raise AssertionError(f"hil up printed no --ros1 line: {''.join(seen)[-800:]}")


def _ros(cmd: list[str], env: dict[str, str], timeout: float = 30) -> str:
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{cmd}: {done.stderr[-400:]}"
    return done.stdout


def _wait_service(name: str, env: dict[str, str], timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        out = subprocess.run(
            ["rosservice", "list"], env=env, capture_output=True, text=True, timeout=20
        )
        if name in out.stdout.split():
            return
        time.sleep(0.3)
    raise AssertionError(f"{name} never served")


def test_example_lands_through_hil_up_ros1(tmp_path: Path) -> None:
    require_ros1("rosservice")
    with roscore() as uri:
        env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1"}
        up = subprocess.Popen(
            [*_UP, "--scenario", "linear", "--json", "--quiet", "--join-timeout", "60"],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            master, types = _wait_line(up, 60.0)
            assert master == uri
            ros = {**ros_env(uri), "PYTHONPATH": types, "ROS_HOME": str(tmp_path)}
            _wait_service("/dji_sdk/sdk_control_authority", ros)
            # A stick without authority: the flight controller ignores it (counted).
            _ros(
                [*_PUB, "sensor_msgs/Joy", "{axes: [1.0, 0.0, 0.0, 0.0, 75.0]}"],
                ros,
            )
            # The wrapper's answer: result, the Control set's setControl, OBTAIN_CONTROL_SUCCESS.
            answer = _ros(["rosservice", "call", "/dji_sdk/sdk_control_authority", "1"], ros)
            fields = dict(line.split(": ", 1) for line in answer.strip().splitlines())
            assert fields == {"result": "True", "cmd_set": "1", "cmd_id": "0", "ack_data": "2"}
            try:
                example = subprocess.run(
                    ["/usr/bin/python3", str(EXAMPLE)],
                    env=ros,
                    capture_output=True,
                    text=True,
                    timeout=120,
                )
            except subprocess.TimeoutExpired as exc:
                up.kill()
                raise AssertionError(f"the example hung: {exc.stdout!r} {exc.stderr!r}") from None
            out, err = up.communicate(timeout=120)
        finally:
            if up.poll() is None:
                up.kill()
                up.communicate()
    assert example.returncode == 0, example.stdout[-400:] + example.stderr[-800:]
    assert "landed True" in example.stdout
    assert up.returncode == 0, err[-600:] + out[-1500:]
    doc = json.loads(out)
    assert doc["verdict"] == "PASS"
    assert doc["commanded_by"] == "jetson_runner (external)"
    assert doc["inside_target"] is True
    ros1 = doc["ros1"]
    assert ros1["setpoints_refused"].get("no_authority", 0) >= 1
    assert ros1["setpoints_forwarded"] > 10
    assert ros1["authority_requests"] == 2
    # LAND once the pad fills the picture, or flown down to the touch: no task refused.
    assert all(task == {"task": 6, "result": True} for task in ros1["tasks"])
