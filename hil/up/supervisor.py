"""The nodes of ``hil up`` as child processes: watched while they run, stopped at the end.

Every node runs in its own process group (session); `stop_children` sends SIGTERM
to each group and SIGKILL after a grace period, and `sigterm_as_interrupt` turns the
launcher's own SIGTERM into ``KeyboardInterrupt`` so that the stop in a ``finally``
always runs: Ctrl-C or SIGTERM of ``hil up`` leaves no orphan. A launcher that dies
without running it (SIGKILL, a crash) takes its nodes along: each is started with
``--exit-with`` the launcher's PID (`hil.signals.exit_with_parent`).

`Touchdown` takes the bridge's end-of-flight report off the bus, from its publisher
only. While a live run flies, `StallWatch` listens to each node's heartbeat: the stream
it publishes steadily (`HEARTBEATS`), from before the nodes are ready (`watch_nodes`).
A heartbeat silent for longer than the node's stall limit (`STALL_LIMITS_S`) is a
`Stall`: the run fails with it in the summary, the JSON and the recording, whatever
the landing gave. Only the silence the
launcher heard counts: a span when the launcher itself fell behind (`hil.up.hearing`,
its own heartbeat late) is the launcher's lag, not the nodes' stall.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from hil.derived import derived
from hil.node_specs import heartbeats, launched_nodes, stall_limits
from hil.up.errors import UpError
from hil.up.hearing import SELF_PERIOD_S, BlindSpan, SelfBeat, watched_silence

__all__ = [
    "HEARTBEATS",
    "STALL_LIMITS_S",
    "Child",
    "Stall",
    "StallWatch",
    "Touchdown",
    "check_alive",
    "read_report",
    "sigterm_as_interrupt",
    "stall_span",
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
            # A stopped (stalled) node takes its SIGTERM, and writes its report, too.
            _signal_group(child.proc, signal.SIGCONT)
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
    """Raise `UpError` naming the first node that has exited (before it was ready).

    A setup failure, not a fault: one line, exit 2 (a death once the run flies is a
    `hil.up.faults.Fault`).
    """
    for child in children:
        code = child.proc.poll()
        if code is not None:
            raise UpError(
                f"hil up: node {child.name} exited with {code} before it was ready: "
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


#: Per node, the topic it publishes steadily while it works (its heartbeat; the
#: catalog's ``heartbeat``, `hil.node_specs.heartbeats`).
HEARTBEATS: Mapping[str, str] = derived(heartbeats)

#: Per node, the longest silence of its heartbeat that is not a stall (the catalog's
#: ``stall_s``, `hil.node_specs.stall_limits`).
STALL_LIMITS_S: Mapping[str, float] = derived(stall_limits)


@dataclass(frozen=True)
class Stall:
    """A node's heartbeat silent past its limit.

    Attributes:
        node: The node.
        topic: Its heartbeat topic.
        at_s: When the silence began, in seconds since the watch started.
        length_s: How long it lasted (until the next heartbeat, or the end).
        ongoing: The node had not been heard again when the watch ended.
    """

    node: str
    topic: str
    at_s: float
    length_s: float
    ongoing: bool = False

    def to_json(self) -> dict[str, Any]:
        """The stall as a JSON object (rounded to the millisecond)."""
        return {
            "node": self.node,
            "topic": self.topic,
            "at_s": round(self.at_s, 3),
            "length_s": round(self.length_s, 3),
            "ongoing": self.ongoing,
        }

    def describe(self) -> str:
        """One line: who, when, how long, and whether it was heard again."""
        return f"{self.node} {stall_span(self.to_json())}"


def stall_span(stall: Mapping[str, Any]) -> str:
    """What a stall (`Stall.to_json`'s object) was: its silence, when, and how it ended.

    ``silent 1.20 s from t=3.10 s to t=4.30 s, then heard again``, or for one not over
    when the watch ended ``..., never heard again before the run ended``. The times are
    seconds since the watch started (`watch_nodes`, just before the nodes' ready check).
    """
    at, length = float(stall["at_s"]), float(stall["length_s"])
    end = "never heard again before the run ended" if stall.get("ongoing") else "then heard again"
    return f"silent {length:.2f} s from t={at:.2f} s to t={at + length:.2f} s, {end}"


class StallWatch:
    """Which nodes' heartbeats fell silent past their limit (thread-safe).

    `beat` is called from the bus on each heartbeat; a node is watched from its first
    one. `check` (from the launcher's loop) reports a silence as soon as it passes
    the limit; `finish` closes the watch and returns every stall, with its length.
    With ``hearing``, a silence counts only as far as the launcher heard it
    (`hil.up.hearing.watched_silence`): one the launcher's blind spans cover is
    excused (`excused`, `lag`), not a stall.

    Args:
        limits_s: Node -> stall limit in seconds (`STALL_LIMITS_S`).
        clock: Monotonic seconds (a test's clock).
        hearing: The launcher's own heartbeat, on the same clock; stopped by `finish`.
    """

    def __init__(
        self,
        limits_s: Mapping[str, float] | None = None,
        clock: Any = time.monotonic,
        hearing: SelfBeat | None = None,
    ) -> None:
        self._limits = dict(STALL_LIMITS_S if limits_s is None else limits_s)
        self._clock = clock
        self._hearing = hearing
        self._blind: list[tuple[float, float]] = []
        self._excused: list[Stall] = []
        self._said = 0  # unwatched spans already said by `unwatched_news`
        self._lock = threading.Lock()
        self._t0 = clock()
        self._last: dict[str, float] = {}
        self._stalls: list[Stall] = []
        self._open: dict[str, float] = {}  # node -> start of a silence already reported
        self._finished: list[Stall] | None = None

    def beat(self, node: str, now: float | None = None) -> None:
        """Record a heartbeat of ``node``."""
        t = self._clock() if now is None else now
        with self._lock:
            if self._finished is not None:
                return
            last = self._last.get(node)
            if last is not None and t - last > self._limits.get(node, math.inf):
                self._open.pop(node, None)
                self._stalls.append(
                    Stall(node, HEARTBEATS.get(node, ""), last - self._t0, t - last)
                )
            self._last[node] = t

    def check(self, now: float | None = None) -> list[Stall]:
        """The silences past their limit now, not yet ended (each reported once)."""
        t = self._clock() if now is None else now
        new: list[Stall] = []
        blind = [] if self._hearing is None else self._hearing.spans(t)
        with self._lock:
            for node, last in self._last.items():
                limit = self._limits.get(node, math.inf)
                if node not in self._open and watched_silence(last, t, blind) > limit:
                    self._open[node] = last
                    new.append(
                        Stall(node, HEARTBEATS.get(node, ""), last - self._t0, t - last, True)
                    )
        return new

    @property
    def t0(self) -> float:
        """When the watch started: the clock every ``at_s`` counts from."""
        return float(self._t0)

    def silent(self) -> set[str]:
        """The nodes whose stall `check` reported and who have not been heard since."""
        with self._lock:
            return set(self._open)

    def finish(self, now: float | None = None) -> list[Stall]:
        """Stop watching; every stall, in order of its start (ongoing ones to ``now``).

        A silence whose heard part (outside the launcher's blind spans) is within the
        node's limit is no stall: it is in `excused`.
        """
        t = self._clock() if now is None else now
        blind = [] if self._hearing is None else self._hearing.stop()
        with self._lock:
            if self._finished is not None:
                return list(self._finished)
            stalls = list(self._stalls)
            for node, last in self._last.items():
                if t - last > self._limits.get(node, math.inf):
                    stalls.append(
                        Stall(node, HEARTBEATS.get(node, ""), last - self._t0, t - last, True)
                    )
            kept: list[Stall] = []
            for stall in sorted(stalls, key=lambda s: (s.at_s, s.node)):
                start = self._t0 + stall.at_s
                heard = watched_silence(start, start + stall.length_s, blind)
                limit = self._limits.get(stall.node, math.inf)
                (kept if heard > limit else self._excused).append(stall)
            self._blind, self._finished = blind, kept
        return list(kept)

    @property
    def excused(self) -> list[Stall]:
        """The silences `finish` did not count: the launcher's blind spans cover them."""
        with self._lock:
            return list(self._excused)

    def _shortest_limit(self) -> float:
        watched = [self._limits[n] for n in self._last if n in self._limits]
        return min(watched or list(self._limits.values()) or [math.inf])

    def _spans(self, blind: list[tuple[float, float]]) -> list[BlindSpan]:
        limit = self._shortest_limit()
        period = SELF_PERIOD_S if self._hearing is None else self._hearing.period_s
        return [
            BlindSpan(b0 - self._t0, b1 - b0, b1 - b0 - period, b1 - b0 > limit) for b0, b1 in blind
        ]

    def unwatched_news(self) -> list[BlindSpan]:
        """The blind spans longer than the shortest stall limit not said before."""
        blind = [] if self._hearing is None else self._hearing.spans(include_open=False)
        closed = [s for s in self._spans(blind) if s.unwatched]
        new, self._said = closed[self._said :], max(self._said, len(closed))
        return new

    def lag(self) -> dict[str, Any]:
        """The launcher's lag once finished: its blind spans and the silences excused.

        ``blind``: each span (`hil.up.hearing.BlindSpan.to_json`); ``limit_s``: the
        shortest stall limit (a longer span is ``unwatched``); ``longest_late_s``;
        ``excused``: the silences not counted as stalls (`Stall.to_json`);
        ``through_bus``: its heartbeat was heard through the bus (false: a thread's
        wakes, `hil.up.hearing.SelfBeat.over_bus`; null: no hearing).
        """
        with self._lock:
            spans = self._spans(self._blind)
            excused = [stall.to_json() for stall in self._excused]
        limit = self._shortest_limit()
        return {
            "blind": [span.to_json() for span in spans],
            "limit_s": None if math.isinf(limit) else limit,
            "longest_late_s": round(max((s.late_s for s in spans), default=0.0), 3),
            "excused": excused,
            "through_bus": None if self._hearing is None else self._hearing.through_bus,
        }


class Touchdown:
    """The bridge's touchdown report, taken only from its publisher (the end of ``hil up``)."""

    def __init__(self, gid: bytes) -> None:
        self.gid = gid
        self.reports: list[dict[str, Any]] = []
        self.forged = 0
        self.event = threading.Event()
        self.closed = False
        # A sample being counted while the launcher closes is counted before it closes.
        self._lock = threading.Lock()

    def close(self) -> None:
        """Stop counting: what comes after the nodes stopped is outside the run."""
        with self._lock:
            self.closed = True

    def on_sample(self, sample: Any) -> None:
        """Take one touchdown sample: count it forged unless from the bridge's GID."""
        from hil.msgs import decode

        with self._lock:
            if self.closed:
                return
            if sample.attachment is None or sample.attachment.gid != self.gid:
                self.forged += 1
                return
        try:
            self.reports.append(json.loads(decode(sample.data, "std_msgs/msg/String").data))
        except ValueError:
            return
        self.event.set()


def _beat(watch: StallWatch, node: str, gid: bytes) -> Callable[[Any], None]:
    """A subscriber callback that records a heartbeat of ``node`` from its publisher only.

    Any peer can publish on the heartbeat topics; a sample from another publisher
    must not keep a stalled node looking alive.
    """

    def on_sample(sample: Any) -> None:
        if sample.attachment is not None and sample.attachment.gid == gid:
            watch.beat(node)

    return on_sample


def watch_nodes(
    launcher: Any,
    endpoint: str,
    limits_s: Mapping[str, float] | None,
    names: Iterable[str],
    keys: Mapping[str, bytes],
) -> StallWatch:
    """A `StallWatch` hearing the named nodes' heartbeats and the launcher's own.

    Args:
        launcher: The launcher's bus session (`hil.bus.ZenohTransport`).
        endpoint: Its listening endpoint (the launcher's own heartbeat links there).
        limits_s: Node -> stall limit (None: `STALL_LIMITS_S`).
        names: The nodes to watch (hil's own started ones and the external ones).
        keys: Node -> its peer key, from which each heartbeat's publisher GID derives.
    """
    from hil.bus.transport import derived_gid

    watch = StallWatch(limits_s, hearing=SelfBeat.over_bus(launcher, endpoint))
    wanted = set(names)
    for spec in launched_nodes():
        if spec.name in wanted and spec.heartbeat is not None:
            beat = _beat(watch, spec.name, derived_gid(keys[spec.name], spec.heartbeat))
            launcher.subscribe(spec.heartbeat, spec.heartbeat_msg_type, beat)
    return watch
