"""Stopping a long-running command cleanly on SIGINT and SIGTERM, or with its parent."""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

__all__ = ["PARENT_POLL_S", "exit_with_parent", "stop_on_signals"]


@contextmanager
def stop_on_signals(stop: threading.Event | None = None) -> Iterator[threading.Event]:
    """Yield an event that SIGINT and SIGTERM set (handlers only in the main thread).

    The previous handlers come back on exit, so a node or recorder closes its files
    and sessions itself instead of dying inside a write.

    Args:
        stop: An event to use (a test's); a fresh one when None.

    Yields:
        The stop event.
    """
    event = stop if stop is not None else threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield event
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        event.set()

    old = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield event
    finally:
        for sig, previous in old.items():
            signal.signal(sig, previous)


#: How often the parent watch looks at the parent's PID.
PARENT_POLL_S = 0.1
#: Linux's ``prctl`` option that signals a process when its parent thread exits.
_PR_SET_PDEATHSIG = 1


def exit_with_parent(parent_pid: int, grace_s: float = 0.5) -> None:
    """Make this process stop when ``parent_pid`` (its launcher) is gone.

    However the parent dies (SIGKILL included), the child gets SIGTERM, which its
    `stop_on_signals` turns into a clean stop; if it has not exited ``grace_s``
    later it exits at once. Two mechanisms, so that neither a missed signal nor a
    non-Linux system leaves an orphan: Linux's parent-death signal (``prctl``), and
    a daemon thread that sees the parent PID change (the orphan is re-parented).

    Args:
        parent_pid: The PID the process was started by.
        grace_s: How long a clean stop may take after the parent is gone.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent_pid:  # it died before the signal was asked for
        os.kill(os.getpid(), signal.SIGTERM)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(grace_s)
        os._exit(1)  # the clean stop did not finish: nothing may outlive the launcher

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()
