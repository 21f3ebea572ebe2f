"""``hil up --ros1``: an unchanged rospy dji_sdk controller lands through the ROS 1 bridge.

Real parts only: Debian's roscore, rosservice and rostopic, the example controller
under Debian's Python, and ``hil up`` with its nodes as processes. The master is the
test's (``ROS_MASTER_URI``: hil up joins it); the controller is started as a user
would, from the line ``hil up --ros1`` prints (the master and the PYTHONPATH of the
``dji_sdk`` classes).
"""

from __future__ import annotations

import itertools
import json
import subprocess
import time
from pathlib import Path
from typing import Any

import pytest

from tests.ros1.support import hil_up_ros1, require_ros1, ros_env, roscore, wait_ros1_line

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ros1" / "dji_landing_controller.py"
PROBE = Path(__file__).with_name("dji_probe.py")
PROBE_SPAN_S = 2.0  # of simulation time
_PUB = ("rostopic", "pub", "-1", "/dji_sdk/flight_control_setpoint_generic")
#: The wrapper's packages (dji_sdk_node.cpp, initDataSubscribeFromFC; imu the 400 Hz one).
_RATES = {
    "attitude": 100,
    "imu": 400,
    "angular_velocity_fused": 100,
    "acceleration_ground_fused": 100,
    "gps_position": 50,
    "velocity": 50,
    "gimbal_angle": 50,
}
_FRAMES = {
    "attitude": "body_FLU",
    "imu": "body_FLU",
    "angular_velocity_fused": "body_FLU",
    "acceleration_ground_fused": "ground_ENU",
    "gps_position": "/gps",
    "velocity": "ground_ENU",
    "gimbal_angle": "",
}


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


def _fields(answer: str) -> dict[str, str]:
    return dict(line.split(": ", 1) for line in answer.strip().splitlines())


def _median_gap_ms(stamps: list[int]) -> float:
    gaps = sorted(b - a for a, b in itertools.pairwise(stamps))
    return gaps[len(gaps) // 2] / 1e6


def _check_probe(doc: dict[str, Any]) -> None:
    """The wrapper's rates on the simulation clock, its frames, and the tasks' answers.

    Rates are read from the header stamps (the simulation clock), not wall time: a loaded
    machine delays or, rarely, drops a message, which only widens a gap, so the median gap
    is the package's period exactly and the count may fall short of it (70 % allowed),
    never above one per period.
    """
    for name, hz in _RATES.items():
        stamps = doc["stamped"][name]
        assert len(stamps) > 1, f"{name}: {len(stamps)} stamps"
        span_s = (stamps[-1] - stamps[0]) / 1e9
        assert _median_gap_ms(stamps) == pytest.approx(1000.0 / hz, abs=0.01), name
        assert 0.7 * hz * span_s <= len(stamps) - 1 <= hz * span_s + 1e-6, (name, len(stamps))
    assert doc["frames"] == _FRAMES
    # The header-less 50 Hz topics come with gps_position, in the same package: each is
    # counted against the gps_position messages since its own first one (links come up
    # one by one on a loaded machine).
    for name, (n, gps) in doc["headerless"].items():
        assert gps > 10, (name, n, gps)
        assert 0.7 * gps <= n <= 1.3 * gps, (name, n, gps)
    assert doc["values"]["gps_health"] == [5]
    assert set(doc["values"]["display_mode"]) <= {6, 12, 17}
    assert 17 in doc["values"]["display_mode"]  # NAVI_SDK_CTRL: the controller flies
    # Take-off in the air: IN_AIR (3); go-home: NO_HOMEPOINT (5); both false.
    assert doc["tasks"] == {"4": [False, 1, 1, 3], "1": [False, 1, 1, 5]}


def test_example_lands_through_hil_up_ros1(tmp_path: Path) -> None:
    require_ros1("rosservice")
    args = ("--scenario", "linear", "--json", "--quiet", "--join-timeout", "60")
    with roscore() as uri, hil_up_ros1(uri, *args) as up:
        probe = None
        try:
            master, types = wait_ros1_line(up, 60.0)
            assert master == uri
            ros = {**ros_env(uri), "PYTHONPATH": types, "ROS_HOME": str(tmp_path)}
            _wait_service("/dji_sdk/sdk_control_authority", ros)
            # A stick without authority: the flight controller ignores it (counted).
            _ros(
                [*_PUB, "sensor_msgs/Joy", "{axes: [1.0, 0.0, 0.0, 0.0, 75.0]}"],
                ros,
            )
            # A task without authority: false, CommonACK::NO_RIGHTS_ERROR (0xff02).
            answer = _ros(["rosservice", "call", "/dji_sdk/drone_task_control", "6"], ros)
            assert _fields(answer) == {
                "result": "False",
                "cmd_set": "1",
                "cmd_id": "1",
                "ack_data": str(0xFF02),
            }
            # The wrapper's answer: result, the Control set's setControl, OBTAIN_CONTROL_SUCCESS.
            answer = _ros(["rosservice", "call", "/dji_sdk/sdk_control_authority", "1"], ros)
            assert _fields(answer) == {
                "result": "True",
                "cmd_set": "1",
                "cmd_id": "0",
                "ack_data": "2",
            }
            # Beside the controller: a rospy node measuring the telemetry, asking the tasks.
            probe = subprocess.Popen(
                ["/usr/bin/python3", str(PROBE), str(PROBE_SPAN_S)],
                env=ros,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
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
            probe_out, probe_err = probe.communicate(timeout=120)
            out, err = up.communicate(timeout=120)
        finally:
            if probe is not None and probe.poll() is None:
                probe.kill()
                probe.communicate()
    assert probe.returncode == 0, probe_out[-400:] + probe_err[-800:]
    _check_probe(json.loads(probe_out.strip().splitlines()[-1]))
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
    # The probe's setpoints in modes hil's aircraft does not fly: refused, by mode.
    refused = ros1["setpoints_refused"]
    assert refused.get("horizontal_position") == 1
    assert refused.get("vertical_thrust") == 1
    assert refused.get("frame") == 1
    assert ros1["setpoints_by_mode"] == {"velocity/velocity/rate/body": ros1["setpoints_forwarded"]}
    # The refused tasks (no authority; the probe's take-off and go-home), and no LAND:
    # the example flies down to the touch (DJI's LAND descends on the spot).
    assert ros1["tasks"] == [
        {"task": 6, "result": False},
        {"task": 4, "result": False},
        {"task": 1, "result": False},
    ]
