"""The lockstep driver of ``hil up --lockstep``: the launcher publishes the clock.

`drive_lockstep` waits for every node's ready ack, then publishes tick after tick of
`hil.bus.clock` and waits for each to be acknowledged, so that the run follows
``hil land`` step for step: tick ``k`` at decision ``k``'s instant of the run's
`hil.sim.pipeline_timing.LoopSchedule` (the scenario's ``[pipeline]`` knobs); a
stalled tick names the node whose ack it waits for.

A node that dies before it is ready is a setup failure (`UpError`, exit 2). One that
dies once the clock runs, or a ``--record`` file that can no longer be written, is a
fault (`hil.up.faults.FaultLog`): the clock stops at that tick and the run ends at
once, with the fault (and the tick) named, for a FAIL verdict and exit 1. The world
does not move without the clock, so there is no hover to fly on to
(docs/decisions.md, "A node's death in lockstep ends the run at its tick").
"""

from __future__ import annotations

import sys
import time
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from hil.node_specs import launched_nodes
from hil.up.errors import UpError
from hil.up.faults import FaultLog
from hil.up.supervisor import Child, check_alive

if TYPE_CHECKING:
    from hil.sim.pipeline_timing import LoopSchedule

__all__ = ["drive_lockstep"]


def drive_lockstep(
    launcher: Any,
    board: Any,
    clock_pub: Any,
    children: list[Child],
    step_timeout_s: float,
    deadline: float | None,
    faults: FaultLog | None = None,
    recorder: Any = None,
    schedule: LoopSchedule | None = None,
) -> tuple[dict[str, Any] | None, int]:
    """Drive a lockstep run (`hil.bus.clock`) to the bridge's ``end`` ack, or a fault.

    Args:
        launcher: The launcher's session.
        board: The acks (`hil.bus.clock.AckBoard`).
        clock_pub: The clock's publisher.
        children: The nodes.
        step_timeout_s: How long the nodes' ready acks, and each tick's, may take.
        deadline: The wall-clock limit (monotonic), or None.
        faults: Where a fault once the clock runs goes (a fresh log when None);
            its ``t0`` is restarted when the clock starts.
        recorder: The ``--record`` recorder (`hil.bus.record.LiveRecorder`), or None.
        schedule: The run's decisions (`hil.sim.pipeline_timing.LoopSchedule`): tick
            ``k`` is published at decision ``k``'s instant (default: every 125 ms).

    Returns:
        The touchdown report (None: a fault ended the run first, named in
        ``faults``) and the number of ticks published.

    Raises:
        UpError: A node dies or is not ready within ``step_timeout_s``, a tick is not
            acknowledged within it, or the wall-clock ``deadline`` passes.
    """
    from hil.bus.clock import (
        CLOCK_TOPIC,
        clock_message,
        missing_subscribers,
        tick_time_ns,
    )

    wanted = {spec.name for spec in launched_nodes() if spec.in_lockstep}
    ready_by = time.monotonic() + step_timeout_s
    while True:
        check_alive(children)
        absent = wanted - board.nodes("ready")
        subs = missing_subscribers(launcher, (CLOCK_TOPIC,), 0.2) if not absent else {}
        if not absent and not subs:
            break
        if time.monotonic() >= ready_by:
            lacking = sorted(absent or subs.get(CLOCK_TOPIC, set()))
            raise UpError(
                f"hil up --lockstep: not ready after {step_timeout_s:g} s, "
                f"the clock did not start: no ready ack from {', '.join(lacking)}"
            )
        board.wait(lambda: wanted <= board.nodes("ready"), 0.2)
    log = faults if faults is not None else FaultLog(0.0)
    log.t0 = time.monotonic()  # the faults' at_s count from the clock's start
    k = 0
    while True:
        decision = None if schedule is None else schedule.decision(k)
        # Past the last decision the bridge has ended the run: the tick is never sent.
        t_k = tick_time_ns(k) if decision is None else decision.decided_ns
        clock_pub.publish(clock_message(t_k), time.time_ns())

        def done(k: int = k) -> bool:
            if board.find("dji_bridge", ("end",), k) is not None:
                return True
            applied = board.find("dji_bridge", ("applied",), k)
            return applied is not None and board.find("jetson_runner", ("step",), k) is not None

        stall_by = time.monotonic() + step_timeout_s
        while not board.wait(done, 0.2):
            if _faulted(log, children, recorder, k, t_k):
                return None, k + 1
            now = time.monotonic()
            if now >= stall_by or (deadline is not None and now >= deadline):
                why = "no ack" if now >= stall_by else "wall-clock limit"
                raise UpError(
                    f"hil up --lockstep: stalled at tick {k} (t = {t_k / 1e9:.3f} s, {why}): "
                    f"waiting for {_owed(board, k)}"
                )
        end = board.find("dji_bridge", ("end",), k)
        if end is not None:
            return dict(end.report), k + 1
        board.forget_before(k)
        k += 1


def _faulted(log: FaultLog, children: list[Child], recorder: Any, k: int, t_k: int) -> bool:
    """Record a node's death or the recording's error at tick ``k``; whether one came.

    Each fault is said on stderr once, with the tick the clock stopped at.
    """
    stopped_at = f"the clock stopped at tick {k}, t = {t_k / 1e9:.3f} s"
    for fault in log.check_children(children):
        named = replace(fault, detail=f"{fault.detail} ({stopped_at})")
        log.faults[log.faults.index(fault)] = named
        print(f"hil up: fault: {named.describe()}", file=sys.stderr, flush=True)
    error = None if recorder is None else recorder.error
    if error is not None and not any(f.kind == "recording" for f in log.faults):
        log.recording_failed(error)
        print(f"hil up: {error}", file=sys.stderr, flush=True)
    return bool(log.faults)


def _owed(board: Any, k: int) -> str:
    """Which node's ack tick ``k`` still waits for."""
    advanced = board.find("dji_bridge", ("advanced",), k)
    if advanced is None:
        return "dji_bridge (advance the world)"
    n = advanced.frame
    if board.find_frame("virtual_camera", "frame", n) is None:
        return f"virtual_camera (frame {n})"
    if board.find("jetson_runner", ("step",), k) is None:
        return f"jetson_runner (step on frame {n})"
    return f"dji_bridge (apply the commands of frame {n})"
