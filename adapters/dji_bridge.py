"""DJI bridge stub: the virtual-stick aircraft, its gimbal and the world, in real time.

Owns a `hil.sim.world.World` for the scenario and seed and advances it on the
monotonic clock (stream time 0 when the node starts its clock). Flight and gimbal
commands (``/dji/flight_control``, ``/dji/gimbal_rotation``) are applied at their
arrival, with the virtual-stick semantics of `hil.sim.uav` (axis swap, limits, modes).
A command older than ``--command-timeout`` (default 0.5 s,
`hil.sim.uav.UavParams.command_timeout_s`) is ignored and the aircraft hovers.

It publishes ``/uav/state`` (``hil_msgs/UavState``) at ``--state-hz`` (default 30, one
per camera frame: state ``n`` is stamped at camera frame ``n``'s capture stamp and
carries ``frame_seq = n``), and once the aircraft touches down (or the scenario's
timeout passes) one ``std_msgs/String`` on ``/hil/touchdown`` holding a JSON report
(`touchdown_report`). It keeps publishing the (frozen) state until stopped.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hil_adapters.common import (
    TOUCHDOWN_TOPIC,
    TOUCHDOWN_TYPE,
    NodeConfig,
    add_common_arguments,
    common_from_args,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)

if TYPE_CHECKING:
    from hil.core.command import FlightControl, GimbalCommand
    from hil.sim.world import World

__all__ = ["NODE", "BridgeConfig", "add_arguments", "cli", "config_from_args", "main"]

#: The ROS 2 node name announced over liveliness.
NODE = "dji_bridge"

_LOG = logging.getLogger("hil_adapters.dji_bridge")


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's settings.

    Attributes:
        node: Shared node settings.
        state_hz: UAV state rate (30: one per camera frame).
        command_timeout_s: Hover when the last command is older than this.
        wait_for: Nodes to wait for (liveliness) before starting the clock.
        ready_timeout_s: How long to wait for them.
    """

    node: NodeConfig
    state_hz: int = 30
    command_timeout_s: float = 0.5
    wait_for: tuple[str, ...] = ()
    ready_timeout_s: float = 30.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bridge's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument("--state-hz", type=int, default=30)
    parser.add_argument("--command-timeout", type=float, default=0.5, metavar="S")
    parser.add_argument("--wait-for", default="", metavar="NODE,NODE")
    parser.add_argument("--ready-timeout", type=float, default=30.0, metavar="S")


def config_from_args(args: argparse.Namespace) -> BridgeConfig:
    """Build the config from parsed options."""
    from hil.errors import UsageError

    if not 1 <= args.state_hz <= 1000:
        raise UsageError(f"--state-hz: expected 1-1000, found {args.state_hz}")
    if not args.command_timeout >= 0:
        raise UsageError(f"--command-timeout: expected >= 0, found {args.command_timeout}")
    return BridgeConfig(
        node=common_from_args(args),
        state_hz=args.state_hz,
        command_timeout_s=args.command_timeout,
        wait_for=tuple(n for n in args.wait_for.split(",") if n),
        ready_timeout_s=args.ready_timeout,
    )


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


class _Inbox:
    """Commands as they arrive on Zenoh threads, stamped with the monotonic clock."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._items: deque[tuple[int, FlightControl | GimbalCommand]] = deque()
        self.bad = 0

    def put(self, command: FlightControl | GimbalCommand) -> None:
        with self._cond:
            self._items.append((time.monotonic_ns(), command))
            self._cond.notify()

    def drain(self) -> list[tuple[int, FlightControl | GimbalCommand]]:
        with self._cond:
            items = list(self._items)
            self._items.clear()
        return items

    def wait(self, timeout_s: float) -> None:
        with self._cond:
            if not self._items:
                self._cond.wait(max(0.0, timeout_s))


def main(config: BridgeConfig, stop: threading.Event | None = None) -> int:
    """Run the bridge until stopped (SIGINT/SIGTERM or ``stop``).

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop.
    """
    import json

    from hil import topics
    from hil.bus import Sample, ZenohTransport
    from hil.core.command import (
        CoordinateSystem,
        FlightControl,
        GimbalCommand,
        GimbalMode,
        RollPitchMode,
        VerticalMode,
        YawMode,
    )
    from hil.core.schedule import frame_stamp_ns, newest_frame_index
    from hil.msgs import decode, encode, new
    from hil.record import uav_state_message
    from hil.sim.scenario import load_scenario
    from hil.sim.uav import UavParams
    from hil.sim.world import World

    scenario = load_scenario(config.node.scenario)
    world = World(
        scenario,
        config.node.seed,
        uav_params=UavParams(command_timeout_s=config.command_timeout_s),
    )
    inbox = _Inbox()
    fc_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    gr_type = topics.TOPIC_TYPES[topics.GIMBAL_ROTATION]
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]

    def on_flight(sample: Sample) -> None:
        try:
            m = decode(sample.data, fc_type)
            inbox.put(
                FlightControl(
                    pitch=float(m.pitch),
                    roll=float(m.roll),
                    yaw=float(m.yaw),
                    vertical_throttle=float(m.vertical_throttle),
                    roll_pitch_mode=RollPitchMode(m.roll_pitch_mode),
                    yaw_mode=YawMode(m.yaw_mode),
                    vertical_mode=VerticalMode(m.vertical_mode),
                    coordinate_system=CoordinateSystem(m.coordinate_system),
                    land=bool(m.land),
                )
            )
        except Exception as exc:  # a bad command is counted, never fatal
            inbox.bad += 1
            _LOG.warning("bad flight command: %s", exc)

    def on_gimbal(sample: Sample) -> None:
        try:
            m = decode(sample.data, gr_type)
            inbox.put(GimbalCommand(mode=GimbalMode(m.mode), pitch=float(m.pitch)))
        except Exception as exc:
            inbox.bad += 1
            _LOG.warning("bad gimbal command: %s", exc)

    hz = config.state_hz
    published = skipped = commands = 0
    report: dict[str, Any] = {}
    with stop_on_signals(stop) as stopped, ZenohTransport(config.node.zenoh, node=NODE) as bus:
        state_pub = bus.publisher(topics.UAV_STATE, state_type)
        touch_pub = bus.publisher(TOUCHDOWN_TOPIC, TOUCHDOWN_TYPE)
        bus.subscribe(topics.FLIGHT_CONTROL, fc_type, on_flight)
        bus.subscribe(topics.GIMBAL_ROTATION, gr_type, on_gimbal)
        if config.wait_for:
            if not bus.wait_for_nodes(config.wait_for, config.ready_timeout_s):
                _LOG.warning("not every node of %s appeared; starting anyway", config.wait_for)
            state_pub.wait_matched(config.ready_timeout_s)
        inbox.drain()  # nothing counts from before the clock starts
        t0 = time.monotonic_ns()
        next_n = 0

        def publish_due(t_ns: int) -> None:
            """Publish the newest state whose stamp is <= t_ns, if not yet published."""
            nonlocal next_n, published, skipped
            newest = newest_frame_index(t_ns, hz)
            if newest < next_n:
                return
            skipped += newest - next_n
            stamp = frame_stamp_ns(newest, hz)
            world.advance_to(max(world.t_ns, stamp))
            msg = uav_state_message(world.state, newest, stamp)
            state_pub.publish(encode(msg, state_type), wall_ns())
            published += 1
            next_n = newest + 1

        done = False
        while not stopped.is_set():
            now = time.monotonic_ns() - t0
            for arrival, command in inbox.drain():
                at = max(0, arrival - t0)
                publish_due(at)
                world.advance_to(max(world.t_ns, at))
                commands += 1
                if isinstance(command, FlightControl):
                    world.set_flight_command(command)
                else:
                    world.set_gimbal_command(command)
            publish_due(now)
            if not done:
                timed_out = world.t_ns >= scenario.timeout_ns
                if world.touchdown is not None or timed_out:
                    done = True
                    report = touchdown_report(world, timed_out and world.touchdown is None)
                    text = json.dumps(report, sort_keys=True)
                    touch_pub.publish(
                        encode(new(TOUCHDOWN_TYPE, data=text), TOUCHDOWN_TYPE), wall_ns()
                    )
                    _LOG.info("touchdown report: %s", text)
            due = frame_stamp_ns(next_n, hz) - (time.monotonic_ns() - t0)
            inbox.wait(min(0.1, due / 1e9))
    if not report:
        report = touchdown_report(world, False)
    report.update(
        {
            "node": NODE,
            "states_published": published,
            "states_skipped": skipped,
            "commands": commands,
            "bad_commands": inbox.bad,
            "seed": world.seed,
            "scenario": scenario.name,
        }
    )
    report = {
        k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in report.items()
    }
    write_report(config.node.report, report)
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node dji-bridge") -> int:
    """The command line: ``hil node dji-bridge [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
