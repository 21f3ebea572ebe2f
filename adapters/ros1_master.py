"""The ROS 1 master the ``dji_sdk`` bridge joins, or starts (``roscore``) and stops."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from hil.errors import UsageError

__all__ = ["master_port", "on_master", "ros_master"]


def master_port(uri: str) -> int:
    """The port of ``http://HOST:PORT/``."""
    try:
        return int(uri.rstrip("/").rsplit(":", 1)[1])
    except (IndexError, ValueError):
        raise UsageError(f"ROS_MASTER_URI {uri!r}: no port") from None


def _wait_master(timeout_s: float) -> bool:
    import rosgraph

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if rosgraph.is_master_online():
            return True
        time.sleep(0.2)
    return False


@contextmanager
def ros_master(uri: str, start: bool, timeout_s: float = 30.0) -> Iterator[bool]:
    """Start ``roscore`` at ``uri``'s port when ``start``; yield whether a master answers.

    A master started here is stopped on the way out (SIGTERM, then SIGKILL after 10 s).
    """
    master = None
    if start:
        master = subprocess.Popen(
            ["roscore", "-p", str(master_port(uri))],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    try:
        yield _wait_master(timeout_s)
    finally:
        if master is not None:
            master.terminate()
            try:
                master.wait(10)
            except subprocess.TimeoutExpired:
                master.kill()


def on_master(prog: str, start: bool, serve: Callable[[], None]) -> int:
    """Run ``serve`` with a master at ``ROS_MASTER_URI`` (started here when ``start``).

    Returns:
        0, or 1 (said in one line) when no master answers within 30 s.
    """
    uri = os.environ.get("ROS_MASTER_URI", "http://127.0.0.1:11311")
    with ros_master(uri, start) as answers:
        if not answers:
            print(f"{prog}: no ROS master at {uri} after 30 s", file=sys.stderr)
            return 1
        serve()
    return 0
