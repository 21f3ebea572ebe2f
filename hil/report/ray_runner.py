"""Suites on a Ray cluster: every (scenario, seed) a Ray task (``hil suite --ray``).

`run_on_ray` connects to a cluster (``auto``: the one ``ray start`` left on this
machine, or ``HOST:PORT`` of its head, which must accept a connection and answer as
a gRPC server within `CONNECT_TIMEOUT_S`, and be joined within `JOIN_TIMEOUT_S`: a
port that accepts and stays silent is one line, not a wait for ever), checks that
every alive node runs the same hil as the driver, the same version and the same
source (`source_digest`: a sha256 over the package's files), and refuses the
cluster in one `ClusterError` line otherwise; then it runs each job
(`hil.report.runner.run_job`) as a task of one CPU and returns the outcomes in job
order, so that the records, the digests and every report are those of ``--jobs``.
Workers import hil from their own installation: an image or a venv built from the
same commit (docs/suites.md).
"""

from __future__ import annotations

import hashlib
import logging
import socket
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import hil
from hil.report.errors import ClusterError
from hil.report.suite import Job
from hil.report.trace import Trace
from hil.results import Record, RunError

__all__ = ["run_on_ray", "source_digest"]

#: How long a ``HOST:PORT`` may take to accept a TCP connection and answer as a
#: gRPC server, s (Ray itself retries an unreachable or silent head for ever).
CONNECT_TIMEOUT_S = 5.0
#: How long joining the cluster (``ray.init``) may take once the head answers, s.
JOIN_TIMEOUT_S = 60.0
#: HTTP/2's client connection preface and an empty SETTINGS frame (RFC 9113 §3.4):
#: a Ray head's GCS is a gRPC server, which answers with its own SETTINGS frame.
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])
_H2_SETTINGS = 4


def source_digest() -> str:
    """A sha256 over hil's installed source: its files' paths and bytes, sorted.

    Returns:
        The first 16 hex digits: equal on two machines with the same commit installed.
    """
    root = Path(hil.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*")):
        if path.suffix in (".py", ".toml", ".msg") and "__pycache__" not in path.parts:
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _identity() -> tuple[str, str]:
    return hil.__version__, source_digest()


def _check_reachable(address: str) -> None:
    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--ray: expected auto or HOST:PORT of a Ray head, found {address!r}")
    deadline = time.monotonic() + CONNECT_TIMEOUT_S
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S) as sock:
            answer = _h2_answer(sock, deadline)
    except OSError as exc:
        raise ClusterError(
            f"--ray {address}: no Ray cluster can be reached there ({exc.strerror or exc})"
        ) from None
    if len(answer) < 9 or answer[3] != _H2_SETTINGS:
        said = (
            f"did not answer within {CONNECT_TIMEOUT_S:g} s"
            if not answer
            else (f"answered {answer!r}")
        )
        raise ClusterError(
            f"--ray {address}: something accepts connections there but {said} "
            "(a Ray head is a gRPC server)"
        )


def _h2_answer(sock: socket.socket, deadline: float) -> bytes:
    """Send HTTP/2's preface; return the first 9 bytes back (a frame header), or fewer."""
    sock.sendall(_H2_PREFACE)
    answer = b""
    while len(answer) < 9:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        sock.settimeout(left)
        try:
            chunk = sock.recv(9 - len(answer))
        except TimeoutError:
            break
        if not chunk:  # closed
            break
        answer += chunk
    return answer


def _init(ray: Any, address: str) -> None:
    """``ray.init``, given up after `JOIN_TIMEOUT_S` (it may retry a head for ever)."""
    failure: list[BaseException] = []

    def join() -> None:
        try:
            ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
        except BaseException as exc:  # handed to the caller's thread
            failure.append(exc)

    thread = threading.Thread(target=join, name="ray-init", daemon=True)
    thread.start()
    thread.join(JOIN_TIMEOUT_S)
    if thread.is_alive():
        raise ClusterError(
            f"--ray {address}: the head answers but joining the cluster took over "
            f"{JOIN_TIMEOUT_S:g} s"
        )
    if failure:
        raise failure[0]


def _connect(address: str) -> Any:
    _check_reachable(address)  # first: a bad address is the same line with or without Ray
    try:
        import ray
    except ImportError:
        raise ClusterError("--ray: Ray is not installed: pip install 'hil[ray]'") from None
    try:
        _init(ray, address)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ClusterError(f"--ray {address}: cannot join the Ray cluster: {detail}") from None
    return ray


def _check_nodes(ray: Any) -> int:
    """Refuse a node whose hil is not the driver's; return the cluster's CPUs."""
    from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

    mine = _identity()
    probe = ray.remote(num_cpus=0)(_identity)
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    refs = [
        probe.options(
            scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
        ).remote()
        for n in nodes
    ]
    for node, theirs in zip(nodes, ray.get(refs), strict=True):
        if tuple(theirs) != mine:
            where = node.get("NodeManagerAddress", "?")
            raise ClusterError(
                f"--ray: node {node['NodeID'][:12]} at {where} runs hil {theirs[0]} "
                f"(source {theirs[1]}), this driver hil {mine[0]} (source {mine[1]}): "
                "install the same commit on every node"
            )
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


Outcome = tuple[Record, Trace | None]


def run_on_ray(
    work: Sequence[Job],
    address: str,
    run_job: Callable[[Job], Outcome],
    done: Callable[[Job, Outcome], None],
) -> int:
    """Run jobs as Ray tasks; call ``done`` as each finishes.

    Args:
        work: The jobs.
        address: ``auto`` or the head's ``HOST:PORT``.
        run_job: What each task runs (`hil.report.runner.run_job`).
        done: Called with each job and its outcome, in completion order.

    Returns:
        The cluster's CPUs (the suite's ``jobs``).

    Raises:
        ClusterError: Ray is missing, the cluster is unreachable, or a node's hil
            differs from this one's.
    """
    ray = _connect(address)
    try:
        cpus = _check_nodes(ray)
        task = ray.remote(num_cpus=1, max_retries=0)(run_job)
        pending = {task.remote(job): job for job in work}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except Exception as exc:  # the task or its worker died
                    error = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:500]
                    outcome = (RunError(job.scenario.name, job.seed, job.policy, error), None)
                done(job, outcome)
        return cpus
    finally:
        ray.shutdown()
