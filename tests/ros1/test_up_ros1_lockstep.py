"""``hil up --ros1 --lockstep``: the unchanged rospy example lands twice with one digest.

Real parts only: Debian's roscore and rosparam, the example controller under Debian's
Python with ``use_sim_time`` set on the master (as a user sets it), and ``hil up`` with
its nodes as processes in lockstep. The ROS bridge steps the world on the example's
answers (`hil_adapters.ros1_lockstep`); the digest is over the commands it forwarded.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
from pathlib import Path
from typing import Any

from tests.ros1.support import HIL_UP_ROS1, require_ros1, ros_env, roscore, wait_ros1_line

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "ros1" / "dji_landing_controller.py"


def _land_in_lockstep(tmp: Path) -> tuple[dict[str, Any], str]:
    """One ``hil up --ros1 --lockstep`` run with the example: its JSON, the example's stdout."""
    with roscore() as uri:
        ros = ros_env(uri)
        done = subprocess.run(
            ["rosparam", "set", "/use_sim_time", "true"], env=ros, capture_output=True, timeout=20
        )
        assert done.returncode == 0, done.stderr
        env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1"}
        cmd = [*HIL_UP_ROS1, "--lockstep", "--scenario", "linear", "--json", "--quiet"]
        up = subprocess.Popen(
            cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        try:
            _, types = wait_ros1_line(up, 60.0)
            example = subprocess.run(
                ["/usr/bin/python3", str(EXAMPLE)],
                env={**ros, "PYTHONPATH": types, "ROS_HOME": str(tmp)},
                capture_output=True,
                text=True,
                timeout=120,
            )
            out, err = up.communicate(timeout=60)
        finally:
            if up.poll() is None:
                up.kill()
                up.communicate()
    assert up.returncode == 0, err[-800:] + out[-1500:]
    return json.loads(out), example.stdout + example.stderr[-600:]


def test_example_lands_in_lockstep_twice_with_one_digest(tmp_path: Path) -> None:
    require_ros1("rosparam")
    runs = [_land_in_lockstep(tmp_path / str(i)) for i in range(2)]
    for doc, example in runs:
        assert doc["mode"] == "lockstep"
        assert doc["verdict"] == "PASS", example
        assert doc["inside_target"] is True
        assert doc["commanded_by"] == "jetson_runner (external)"
        ros1 = doc["ros1"]
        # Every tick's frame answered, but the last when the touchdown came before it.
        assert ros1["lockstep_steps"] in (doc["ticks"] - 1, doc["ticks"])
        assert ros1["setpoints_forwarded"] == ros1["lockstep_steps"] > 50
        assert ros1["setpoints_unmatched"] == 0
        assert doc["frames_processed"] == ros1["lockstep_steps"]
        assert doc["digest"] == ros1["digest"] != hashlib.sha256().hexdigest()
    (a, _), (b, _) = runs
    assert a["digest"] == b["digest"]
    assert (a["dx_m"], a["dy_m"], a["time_s"]) == (b["dx_m"], b["dy_m"], b["time_s"])
    assert a["ticks"] == b["ticks"]


def test_a_frame_left_unanswered_stalls_the_run_naming_the_runner(tmp_path: Path) -> None:
    """A controller that never answers frame 0 (its setpoints stamped 0): one line, exit 2.

    The controller is Debian's ``rostopic``: ``echo`` subscribes the camera, two ``pub``
    connect a Joy and a gimbal command stamped 0 (no frame's stamp), counted unmatched.
    """
    require_ros1("rostopic")
    launch = tmp_path / "launch.toml"
    launch.write_text("[run]\nready_timeout_s = 12.0\n", encoding="utf-8")
    with roscore() as uri:
        ros = ros_env(uri)
        env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1"}
        cmd = [*HIL_UP_ROS1, "--lockstep", "--scenario", "linear", "--json", "--quiet"]
        up = subprocess.Popen(
            [*cmd, str(launch)],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        ros = {**ros, "PYTHONPATH": wait_ros1_line(up, 60.0)[1], "ROS_HOME": str(tmp_path)}
        joy = ("sensor_msgs/Joy", "{axes: [0.0, 0.0, 0.0, 0.0, 75.0]}")
        gimbal = ("dji_sdk/Gimbal", "{mode: 1}")
        tools = [
            ["rostopic", "echo", "--noarr", "/dji_sdk/main_camera_images"],
            ["rostopic", "pub", "-r", "2", "/dji_sdk/flight_control_setpoint_generic", *joy],
            ["rostopic", "pub", "-r", "2", "/dji_sdk/gimbal_angle_cmd", *gimbal],
        ]
        procs = [
            subprocess.Popen(t, env=ros, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            for t in tools
        ]
        try:
            out, err = up.communicate(timeout=90)
        finally:
            for proc in procs:
                proc.kill()
                proc.wait()
            if up.poll() is None:
                up.kill()
                up.communicate()
    assert up.returncode == 2, err[-800:] + out[-800:]
    assert "stalled at tick 0" in err, err[-800:]
    assert "waiting for jetson_runner (step on frame 0)" in err, err[-800:]
