"""The bridge's account of the flight: the touchdown report and the hover watch.

What `hil_adapters.dji_bridge` says of the world it flew, kept apart from the loops
that fly it: the touchdown report (``/hil/touchdown`` and the node's report, the
verdict's source) and since when the aircraft hovers (the safe behaviour a fault
calls for, `HoverWatch`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hil.sim.world import World

__all__ = ["STILL_MPS", "TOUCHDOWN_GATE_KEYS", "HoverWatch", "touchdown_report"]


def touchdown_report(world: World, timed_out: bool) -> dict[str, Any]:
    """The JSON report of the end of the flight.

    Args:
        world: The world at the end.
        timed_out: Whether the scenario's timeout ended it.

    Returns:
        ``landed``, ``timed_out``, ``t_ns``, ``time_s``, ``dx_m``, ``dy_m``,
        ``deviation_m``, ``inside_target``, ``on_platform`` (NaN offsets become None).
    """
    td = world.touchdown
    t_ns = td.t_ns if td is not None else world.t_ns
    return {
        "landed": td is not None,
        "timed_out": timed_out,
        "t_ns": t_ns,
        "time_s": t_ns / 1e9,
        "dx_m": td.dx if td else None,
        "dy_m": td.dy if td else None,
        "deviation_m": td.deviation_m if td else None,
        "inside_target": bool(td and td.inside_target),
        "on_platform": bool(td and td.on_platform),
    }


#: The command gate's counts the touchdown report carries (`hil.bus.command_gate`).
TOUCHDOWN_GATE_KEYS = ("commands_accepted", "commands_rejected", "commands_by_publisher")

#: "Still": horizontal and vertical speed below this (m/s), the hover of `HoverWatch`.
STILL_MPS = 0.05


class HoverWatch:
    """Since when the aircraft hovers, from the states the bridge publishes.

    Two accounts, each the start of the stretch of states that runs to the last one
    (None when the last state is not in it): ``hover_timeout_since_s``, the command
    timeout's hover (the state's ``hovering_timeout``: no fresh command, a runner
    gone); ``still_since_s``, flying with horizontal and vertical speed below
    `STILL_MPS` (also a hover the runner commands, as LOST_HOVER when the camera
    is gone). Both in stream seconds, with the last state's altitude and speed.
    """

    def __init__(self) -> None:
        self.timeout_since_ns: int | None = None
        self.still_since_ns: int | None = None
        self.altitude_m = math.nan
        self.speed_mps = math.nan

    def observe(self, msg: Any, stamp_ns: int) -> None:
        """Take one published ``UavState`` message, stamped ``stamp_ns``."""
        v = msg.velocity
        self.speed_mps = math.hypot(float(v.x), float(v.y))
        self.altitude_m = float(msg.altitude_m)
        timeout = bool(msg.hovering_timeout) and bool(msg.flying)
        still = bool(msg.flying) and self.speed_mps < STILL_MPS and abs(float(v.z)) < STILL_MPS
        if not timeout:
            self.timeout_since_ns = None
        elif self.timeout_since_ns is None:
            self.timeout_since_ns = stamp_ns
        if not still:
            self.still_since_ns = None
        elif self.still_since_ns is None:
            self.still_since_ns = stamp_ns

    def report(self) -> dict[str, Any]:
        """The watch's part of the bridge's report."""

        def seconds(ns: int | None) -> float | None:
            return None if ns is None else ns / 1e9

        return {
            "hover_timeout_since_s": seconds(self.timeout_since_ns),
            "still_since_s": seconds(self.still_since_ns),
            "final_altitude_m": self.altitude_m,
            "final_speed_mps": self.speed_mps,
        }
