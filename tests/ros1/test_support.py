"""The interop tests' own footing: Debian's real roscore starts and a rospy topic flows."""

from __future__ import annotations

import subprocess

from .support import ros_env, roscore


def test_a_real_roscore_carries_a_rospy_message_on_loopback() -> None:
    with roscore() as uri:
        echo = subprocess.Popen(
            ["rostopic", "echo", "-n", "1", "/hil_probe"],
            env=ros_env(uri),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        pub = subprocess.Popen(
            ["rostopic", "pub", "-r", "5", "/hil_probe", "std_msgs/String", "data: ok"],
            env=ros_env(uri),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        try:
            out, err = echo.communicate(timeout=60)
        finally:
            pub.terminate()
            pub.wait(timeout=10)
        assert echo.returncode == 0, err
        assert 'data: "ok"' in out or "data: ok" in out, out
