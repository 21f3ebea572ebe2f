"""Debian's ROS 1 (ros_comm 1.15.15) for the interop tests: found, or skipped saying why.

``make test`` installs the Debian packages where it runs as root (the Makefile's
``ros1`` target). Where they are missing a test skips with the reason, except where
``HIL_REQUIRE_ROS1=1`` is set (``.ci/run`` sets it): there a missing tool fails the
test, so CI can never pass by skipping the real tools.
"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

#: Debian's interpreter, whose dist-packages hold rosbag, rospy and the messages.
ROS_PYTHON = "/usr/bin/python3"
#: ``hil up --ros1`` with the ROS controller as the runner (docs/ros1.md).
HIL_UP_ROS1 = (sys.executable, "-m", "hil.cli", "up", "--ros1", "--external", "jetson-runner")
_LINE = re.compile(r"hil (?:up|replay): --ros1: ROS_MASTER_URI=(\S+) PYTHONPATH=(\S+)")
_MODULES = ("rosbag", "rospy", "roslz4", "sensor_msgs.msg", "geometry_msgs.msg")


def missing_ros1(*tools: str) -> str | None:
    """What of Debian's ROS 1 (and of ``tools``) is missing here, in words, or None."""
    for tool in ("rosbag", "roscore", "rostopic", *tools):
        if shutil.which(tool) is None:
            return f"{tool} not found (Debian's ros-core / python3-rosbag not installed)"
    if not Path(ROS_PYTHON).exists():
        return f"{ROS_PYTHON} not found"
    probe = subprocess.run(
        [ROS_PYTHON, "-c", "import " + ", ".join(_MODULES)],
        capture_output=True,
        text=True,
        check=False,
    )
    if probe.returncode != 0:
        lines = probe.stderr.strip().splitlines() or ["no message"]
        return f"{ROS_PYTHON} cannot import ROS 1's modules: {lines[-1]}"
    return None


def require_ros1(*tools: str) -> None:
    """Skip the calling test when ROS 1 (or one of ``tools``, e.g. ``catkin_make``) is
    missing, or fail under ``HIL_REQUIRE_ROS1=1``."""
    why = missing_ros1(*tools)
    if why is None:
        return
    if os.environ.get("HIL_REQUIRE_ROS1") == "1":
        pytest.fail(f"HIL_REQUIRE_ROS1=1 but {why}", pytrace=False)
    pytest.skip(f"Debian's ROS 1 is needed: {why}")


def run_ros_python(
    code: str, *args: str, timeout: float = 120.0
) -> subprocess.CompletedProcess[str]:
    """Run ``code`` in Debian's Python (the real rosbag/rospy), with ``args`` as argv[1:]."""
    return subprocess.run(
        [ROS_PYTHON, "-c", code, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
        env=ros_env(),
    )


def ros_env(master_uri: str | None = None) -> dict[str, str]:
    """The environment for a ROS 1 tool: loopback only, no user's PYTHONPATH or venv."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = "/usr/bin:/bin"
    env["ROS_IP"] = "127.0.0.1"
    env["ROS_HOME"] = env.get("ROS_HOME", str(Path(tempfile.gettempdir()) / "hil-ros-home"))
    if master_uri is not None:
        env["ROS_MASTER_URI"] = master_uri
    return env


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextmanager
def roscore() -> Iterator[str]:
    """A real ``roscore`` on a free loopback port; yields its ``ROS_MASTER_URI``."""
    require_ros1()
    port = _free_port()
    uri = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen(
        ["roscore", "-p", str(port)],
        env=ros_env(uri),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30.0
        while True:
            probe = subprocess.run(
                ["rosparam", "get", "/run_id"],
                env=ros_env(uri),
                capture_output=True,
                timeout=10,
                check=False,
            )
            if probe.returncode == 0:
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
                raise RuntimeError(f"roscore did not start on port {port}: {err[-400:]}")
            time.sleep(0.3)
        yield uri
    finally:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()


@contextmanager
def hil_ros1(uri: str, *cmd: str) -> Iterator[subprocess.Popen[str]]:
    """A hil command (``cmd``, from the repository root) joined to the master at ``uri``.

    Its stdout and stderr are pipes (`wait_ros1_line` reads the line it prints); one
    still running when the block ends is killed.
    """
    env = {**os.environ, "ROS_MASTER_URI": uri, "ROS_IP": "127.0.0.1"}
    proc = subprocess.Popen(
        list(cmd),
        env=env,
        cwd=Path(__file__).resolve().parents[2],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@contextmanager
def hil_up_ros1(uri: str, *args: str) -> Iterator[subprocess.Popen[str]]:
    """``hil up --ros1`` (`HIL_UP_ROS1` and ``args``) joined to the master at ``uri``."""
    with hil_ros1(uri, *HIL_UP_ROS1, *args) as up:
        yield up


def run_controller(script: Path, uri: str, types: str, home: Path, timeout_s: float) -> str:
    """A rospy controller under Debian's Python on the master: its stdout and stderr's end."""
    ros = {**ros_env(uri), "PYTHONPATH": types, "ROS_HOME": str(home)}
    done = subprocess.run(
        [ROS_PYTHON, str(script)], env=ros, capture_output=True, text=True, timeout=timeout_s
    )
    return done.stdout + done.stderr[-600:]


def wait_ros1_line(proc: subprocess.Popen[str], timeout_s: float) -> tuple[str, str]:
    """The master and the ``dji_sdk`` classes' PYTHONPATH that ``hil up --ros1`` prints."""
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
