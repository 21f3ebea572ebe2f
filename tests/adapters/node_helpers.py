"""The test's own Zenoh peer and ``hil node`` processes joined to it, over loopback.

The test peer listens first and every node connects to it, never the reverse: a node
then finds a listener that is already up, and joins within its first connect. The
other way round the test depends on Zenoh's connect retries (1 s, doubling to 4 s)
against a node still starting, which CI once saw miss a 20 s wait. A node that dies
or never matches fails the test with its exit status and stderr, so the next such
failure says why.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from hil.bus import Publisher, SessionError, ZenohConfig, ZenohTransport, free_loopback_port

WAIT_S = 20.0


@contextlib.contextmanager
def listening_peer(node: str = "tester") -> Iterator[tuple[ZenohTransport, int]]:
    """Open the test's peer on a free loopback port: ``(transport, port)``.

    Retries on another port when one is taken between choosing and binding it.
    """
    for _ in range(5):
        port = free_loopback_port()
        try:
            bus = ZenohTransport(ZenohConfig.loopback(port), node=node)
        except SessionError:
            continue
        break
    else:
        raise RuntimeError("no free loopback port after 5 tries")
    with bus:
        yield bus, port


def start_node(cli_name: str, tester_port: int, *extra: str) -> subprocess.Popen[bytes]:
    """Start ``hil node <cli_name>`` in its own process group, connected to the tester.

    It listens on a loopback port of its own choosing (the CLI's default).
    """
    cmd = [sys.executable, "-m", "hil.cli", "node", cli_name]
    cmd += ["--connect", f"tcp/127.0.0.1:{tester_port}", *extra]
    return subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )


def group_gone(pgid: int) -> bool:
    """Return whether no process of group ``pgid`` is left."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return True
    return False


def kill_group(proc: subprocess.Popen[bytes]) -> None:
    """SIGKILL what is left of ``proc``'s group and reap it."""
    if not group_gone(proc.pid):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def fail_with_stderr(proc: subprocess.Popen[bytes], what: str) -> None:
    """Stop ``proc`` and fail the test with ``what``, its exit status and stderr."""
    alive = proc.poll() is None
    kill_group(proc)
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    status = "still running" if alive else f"exited {proc.returncode}"
    pytest.fail(f"{what} (node {status}); stderr: {err[-2000:]!r}")


def wait_matched(pub: Publisher, proc: subprocess.Popen[bytes], what: str) -> None:
    """Wait until ``pub`` sees the node's subscriber; fail early if the node dies."""
    deadline = time.monotonic() + WAIT_S
    while not pub.matched():
        if proc.poll() is not None or time.monotonic() >= deadline:
            fail_with_stderr(proc, what)
        time.sleep(0.005)
