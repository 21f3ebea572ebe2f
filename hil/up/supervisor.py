"""The nodes of ``hil up`` as child processes: watched while they run, stopped at the end.

Every node runs in its own process group (session); `stop_children` sends SIGTERM
to each group and SIGKILL after a grace period, and `sigterm_as_interrupt` turns the
launcher's own SIGTERM into ``KeyboardInterrupt`` so that the stop in a ``finally``
always runs: Ctrl-C or SIGTERM of ``hil up`` leaves no orphan.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from hil.up.errors import UpError

__all__ = [
    "Child",
    "check_alive",
    "read_report",
    "sigterm_as_interrupt",
    "stop_children",
    "wait_ready",
]


@dataclass
class Child:
    """One started node.

    Attributes:
        name: Its ROS 2 node name.
        proc: Its process (the leader of its own session).
        stderr_path: Where its stderr goes.
        report_path: Where it writes its JSON report at the end.
    """

    name: str
    proc: subprocess.Popen[bytes]
    stderr_path: Path
    report_path: Path

    def stderr_tail(self) -> str:
        """The last non-blank line of its stderr ("" when there is none)."""
        try:
            lines = self.stderr_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        lines = [line for line in lines if line.strip()]
        return lines[-1] if lines else ""


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    """Send ``sig`` to a child's process group (it leads its own session)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def stop_children(children: list[Child], grace_s: float) -> None:
    """SIGTERM every child's group, wait up to ``grace_s``, then SIGKILL what is left."""
    for child in children:
        if child.proc.poll() is None:
            _signal_group(child.proc, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for child in children:
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.proc.wait(max(0.0, deadline - time.monotonic()))
    for child in children:
        # Kill the whole group, also if the leader has exited and left children behind.
        _signal_group(child.proc, signal.SIGKILL)
        if child.proc.poll() is None:
            child.proc.wait()


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt in the main thread, so ``finally`` runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def read_report(path: Path) -> dict[str, Any]:
    """A node's JSON report; empty when it is missing or not a JSON object."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def check_alive(children: list[Child]) -> None:
    """Raise `UpError` naming the first node that has exited."""
    for child in children:
        code = child.proc.poll()
        if code is not None:
            raise UpError(
                f"hil up: node {child.name} exited early with {code}: "
                f"{child.stderr_tail() or 'no message'}"
            )


def wait_ready(launcher: Any, children: list[Child], timeout_s: float) -> None:
    """Wait until every node's liveliness token is visible, or fail naming the missing."""
    deadline = time.monotonic() + timeout_s
    wanted = {child.name for child in children}
    while True:
        check_alive(children)
        seen: set[str] = launcher.alive_nodes(timeout_s=0.5)
        if wanted <= seen:
            return
        if time.monotonic() >= deadline:
            missing = ", ".join(sorted(wanted - seen))
            raise UpError(f"hil up: nodes not ready after {timeout_s:g} s: {missing}")
        time.sleep(0.05)
