"""The lockstep driver of ``hil up --lockstep``: the launcher publishes the clock.

`drive_lockstep` waits for every node's ready ack, then publishes tick after tick of
`hil.bus.clock` and waits for each to be acknowledged, so that the run follows
``hil land`` step for step; a stalled tick names the node whose ack it waits for.
"""

from __future__ import annotations

import time
from typing import Any

from hil.node_specs import launched_nodes
from hil.up.errors import UpError
from hil.up.supervisor import Child, check_alive

__all__ = ["drive_lockstep"]


def drive_lockstep(
    launcher: Any,
    board: Any,
    clock_pub: Any,
    children: list[Child],
    step_timeout_s: float,
    deadline: float | None,
) -> tuple[dict[str, Any], int]:
    """Drive a lockstep run (`hil.bus.clock`) to the bridge's ``end`` ack.

    Returns:
        The touchdown report and the number of ticks published.

    Raises:
        UpError: A node is not ready within ``step_timeout_s``, a tick is not
            acknowledged within it, the wall-clock ``deadline`` passes, or a node dies.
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
    k = 0
    while True:
        t_k = tick_time_ns(k)
        clock_pub.publish(clock_message(t_k), time.time_ns())

        def done(k: int = k) -> bool:
            if board.find("dji_bridge", ("end",), k) is not None:
                return True
            applied = board.find("dji_bridge", ("applied",), k)
            return applied is not None and board.find("jetson_runner", ("step",), k) is not None

        stall_by = time.monotonic() + step_timeout_s
        while not board.wait(done, 0.2):
            check_alive(children)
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
