"""Faults of a live ``hil up`` run, when the run ends after one, and the verdict's reasons.

A fault mid-flight is not bad input: the run gets the documented safe behaviour,
a FAIL verdict naming the fault, its JSON, and exit 1. `FaultLog` is what the
launcher's loop (`hil.up.run.supervise`) keeps:

* a node that died (`Fault` ``node_died``): the others keep running for
  `FaultLog.hold_s` (the bridge's command timeout and `HOVER_SETTLE_S`), so the
  bridge flies the hover the fault calls for (camera gone: the runner holds in
  LOST_HOVER; runner gone: the command timeout) and reports it; a dead bridge ends
  the run at once (nothing flies any more);
* a node whose heartbeat stays silent past its stall limit (`hil.up.supervisor.Stall`)
  for `FaultLog.hold_s` after the stall was reported ends the run the same way;
* a recording that can no longer be written (``recording``,
  `hil.bus.record.LiveRecorder.error`) ends the run at once.

`verdict_reasons` lists why a run failed, each in one line; no reason is a PASS.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from hil.node_specs import node_spec
from hil.up.hearing import blind_reason
from hil.up.launch import Launch, NodeLaunch
from hil.up.supervisor import Child, StallWatch, stall_span

__all__ = ["HOVER_SETTLE_S", "Fault", "FaultLog", "hold_s", "verdict_reasons"]

#: After a fault, how long past the bridge's command timeout the run goes on: the
#: velocity loop's decay from the fastest command (√2 m/s, time constant 0.35 s,
#: below 0.05 m/s in 1.2 s) with margin, so the hover shows in the bridge's states.
HOVER_SETTLE_S = 2.5


@dataclass(frozen=True)
class Fault:
    """One fault of a run.

    Attributes:
        kind: ``node_died`` (a node exited while the run flew, or with an error at
            the end), ``recording`` (the ``--record`` file could not be written) or
            ``denied_peer`` (an external node joined with a certificate of another
            role, `hil.up.external.denied_peers`);
            a stall is a `hil.up.supervisor.Stall` of its own.
        node: The node (``hil_up`` for the recording).
        at_s: When the launcher saw it, in seconds since the stall watch started
            (just before the ready check: the clock of the stalls' ``at_s``); None
            when found only at the end.
        detail: The exit code and the node's last stderr line, or the write error.
    """

    kind: str
    node: str
    at_s: float | None
    detail: str

    def to_json(self) -> dict[str, Any]:
        """The fault as a JSON object."""
        return {
            "kind": self.kind,
            "node": self.node,
            "at_s": None if self.at_s is None else round(self.at_s, 3),
            "detail": self.detail,
        }

    def describe(self) -> str:
        """One line naming the fault, e.g. ``node virtual_camera died at t=4.21 s (-9)``."""
        when = "at the end" if self.at_s is None else f"at t={self.at_s:.2f} s"
        if self.kind == "recording":
            return f"recording incomplete {when}: {self.detail}"
        if self.kind == "denied_peer":
            return f"denied peer {when}: {self.detail}"
        return f"node {self.node} died {when}: {self.detail}"


def hold_s(launch: Launch) -> float:
    """After a fault, how long the run goes on: the bridge's command timeout + the settle."""
    bridge = node_spec("dji_bridge")
    values: dict[str, object] = {option.key: option.default for option in bridge.options}
    values.update(launch.nodes.get(bridge.name, NodeLaunch()).values)
    timeout = values.get("command_timeout_s")
    return (float(timeout) if isinstance(timeout, int | float) else 0.5) + HOVER_SETTLE_S


def _exit_detail(child: Child, code: int) -> str:
    tail = child.stderr_tail()
    return f"exit {code}" + (f": {tail}" if tail else "")


class FaultLog:
    """The faults the launcher's loop finds, and when they end the run.

    Args:
        hold_s: How long the nodes left keep running after a death or an unended
            stall (the bridge's command timeout + `HOVER_SETTLE_S`).
        t0: The monotonic time the ``at_s`` of the faults count from.
        clock: Monotonic seconds (a test's clock).
    """

    def __init__(
        self, hold_s: float, t0: float | None = None, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.hold_s = hold_s
        self._clock = clock
        self.t0 = clock() if t0 is None else t0
        self.faults: list[Fault] = []
        self._end_at: float | None = None
        self._stalled: dict[str, float] = {}  # node -> when its stall was reported

    def _add(self, fault: Fault, end_at: float) -> None:
        self.faults.append(fault)
        self._end_at = end_at if self._end_at is None else min(self._end_at, end_at)

    def check_children(self, children: Iterable[Child]) -> list[Fault]:
        """Record each node that has exited since the last call; return the new faults."""
        now = self._clock()
        dead = {f.node for f in self.faults if f.kind == "node_died"}
        new = []
        for child in children:
            code = child.proc.poll()
            if code is None or child.name in dead:
                continue
            fault = Fault("node_died", child.name, now - self.t0, _exit_detail(child, code))
            # Nothing flies without the bridge: nothing left to watch.
            self._add(fault, now if child.name == "dji_bridge" else now + self.hold_s)
            new.append(fault)
        return new

    def stalled(self, node: str) -> None:
        """A stall of ``node`` was just reported: it ends the run if it lasts `hold_s`."""
        self._stalled.setdefault(node, self._clock())

    def denied(self, joined: Mapping[str, Mapping[str, Any]]) -> list[Fault]:
        """External nodes joined under a certificate of another role: each a fault.

        Access control drops what such a peer puts as the node, so nothing it does
        counts: the run ends after `hold_s` (the bridge's hover is seen).

        Args:
            joined: `hil.up.external.wait_joined`'s account.
        """
        from hil.up.external import denied_peers

        now = self._clock()
        new = [
            Fault("denied_peer", peer["node"], now - self.t0, peer["description"])
            for peer in denied_peers(joined)
        ]
        for fault in new:
            self._add(fault, now + self.hold_s)
            print(f"hil up: {fault.describe()}", file=sys.stderr, flush=True)
        return new

    def recording_failed(self, error: str) -> Fault:
        """The recording could not be written: the run ends now."""
        now = self._clock()
        fault = Fault("recording", "hil_up", now - self.t0, error)
        self._add(fault, now)
        return fault

    def look(self, children: Iterable[Child], watch: StallWatch, recorder: Any) -> None:
        """One look of the live loop: dead nodes, stalls, the recording; each said once.

        Args:
            children: The nodes.
            watch: Their heartbeats.
            recorder: The ``--record`` recorder (`hil.bus.record.LiveRecorder`), or None.
        """
        for fault in self.check_children(children):
            print(f"hil up: fault: {fault.describe()}", file=sys.stderr, flush=True)
        for stall in watch.check():
            print(f"hil up: stall: {stall.describe()}", file=sys.stderr, flush=True)
            self.stalled(stall.node)
        for span in watch.unwatched_news():  # the launcher itself fell behind
            end = span.at_s + span.length_s
            print(
                f"hil up: fell behind: could not watch from t={span.at_s:.2f} s to "
                f"t={end:.2f} s (its own heartbeat late by {span.late_s:.2f} s)",
                file=sys.stderr,
                flush=True,
            )
        error = None if recorder is None else recorder.error
        if error is not None and not any(f.kind == "recording" for f in self.faults):
            self.recording_failed(error)
            print(f"hil up: {error}", file=sys.stderr, flush=True)

    def due(self, silent: Iterable[str] = ()) -> bool:
        """Whether the run should end now.

        Args:
            silent: The nodes whose stall is still going on
                (`hil.up.supervisor.StallWatch.silent`).
        """
        now = self._clock()
        still = set(silent)
        for node in [n for n in self._stalled if n not in still]:
            del self._stalled[node]  # heard again: the stall is over, the run goes on
        if any(now - since >= self.hold_s for since in self._stalled.values()):
            return True
        return self._end_at is not None and now >= self._end_at

    def at_stop(self, children: Iterable[Child], ok_codes: Iterable[int]) -> list[Fault]:
        """After the stop: every node that exited with an error and is not named yet."""
        named = {f.node for f in self.faults if f.kind == "node_died"}
        ok = set(ok_codes)
        for child in children:
            code = child.proc.returncode
            if code is not None and code not in ok and child.name not in named:
                self.faults.append(Fault("node_died", child.name, None, _exit_detail(child, code)))
        return list(self.faults)


def verdict_reasons(landing: Any, extras: Mapping[str, Any] | None = None) -> list[str]:
    """Why a ``hil up`` run fails, one line each; empty: it passes.

    A run passes when it landed inside the target, the controller decided (frames
    were processed), no node stalled, no fault came, the launcher could watch
    throughout (no blind span longer than a stall limit, `hil.up.hearing`) and no
    second source spoke under the runner's identity (an intrusion: the link was not
    the runner's alone).

    Args:
        landing: The run's `hil.results.LandingResult`.
        extras: Its extra fields (``stalls``, ``faults``, ``intrusion``, as
            `hil.up.run.collect` gives).
    """
    extras = extras or {}
    reasons = []
    intrusion = extras.get("intrusion")
    if intrusion:
        reasons.append(f"intrusion: {intrusion.get('description')}")
    for fault in extras.get("faults") or ():
        reasons.append(Fault(**fault).describe())
    for stall in extras.get("stalls") or ():
        reasons.append(f"node {stall['node']} stalled: {stall['topic']} {stall_span(stall)}")
    # The launcher blind for longer than a stall: the stall verdict is unknown.
    lag = extras.get("launcher_lag") or {}
    for span in lag.get("blind") or ():
        if span.get("unwatched"):
            reasons.append(blind_reason(span, float(lag.get("limit_s") or 0.0)))
    # Commands under another GID than the runner's: the run was not its alone.
    for foreign in extras.get("foreign_publishers") or ():
        reasons.append(f"another publisher commanded: {foreign.get('description')}")
    if not landing.inside_target:
        reasons.append(landing.outcome())
    external = extras.get("external") or {}
    camera, runner = external.get("virtual_camera"), external.get("jetson_runner")
    if camera is not None and "frames_taken" in camera and not camera["frames_taken"]:
        reasons.append(
            "no frame taken from virtual_camera (external): "
            f"{camera.get('frames_ignored', 0)} from other publishers ignored "
            "(publish under the join file's publisher_gids)"
        )
    if runner is not None:  # no report of its frames: what the bridge took from it
        if not runner.get("commands_accepted"):
            reasons.append("no command accepted from jetson_runner (external): it did not fly it")
    elif landing.frames_processed <= 0:
        reasons.append("no frame processed: the controller under test did not fly it")
    return reasons
