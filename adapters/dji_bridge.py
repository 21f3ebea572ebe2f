"""DJI bridge stub: the virtual-stick aircraft, its gimbal and the world, in real time.

Owns a `hil.sim.world.World` for the scenario and seed and advances it on the
monotonic clock (stream time 0 when the node starts its clock). Flight and gimbal
commands (``/dji/flight_control``, ``/dji/gimbal_rotation``) are applied at their
arrival, with the virtual-stick semantics of `hil.sim.uav` (axis swap, limits, modes).
A command older than ``--command-timeout`` (default 0.5 s,
`hil.sim.uav.UavParams.command_timeout_s`) is ignored and the aircraft hovers.

DJI's flight controller wants virtual-stick data at 5-25 Hz, so the Mobile-SDK side
of a ground station resends the last command on a timer. `ResendLoop` models that
loop: it resends the runner's last flight command at ``--resend-hz`` (default 10; 0
turns it off; anything else outside 5-25 is refused) on the stream-time grid
``k / hz``, and stops resending once that command is older than the command timeout,
so a runner that dies still leaves the aircraft hovering one timeout after its last
command. A resend is the same command with the runner's receive time: it never
restarts the hover timeout (`hil.sim.world.World.set_flight_command` would, since it
stamps the command with the time it is called). The sim's flight controller already
follows a command for the whole timeout, so a resend leaves the world exactly as it
was; it is counted (``resends`` in the report), never integrated, and
``--resend-hz`` cannot change a run, lockstep digests included. Gimbal commands are
not resent (DJI's gimbal rotation is a one-shot command, not virtual stick).

Every command passes the command gate first (`hil.bus.command_gate.CommandGate`):
only the runner's publisher (``--runner-key``: the runner's GID key, from which its
command GIDs follow; without it the first good publisher of each topic), rising
sequence numbers, finite values within DJI's limits. Rejected commands never reach
the world and are counted by reason in the report (``commands_rejected``); the
hover timeout still counts from the runner's last accepted command.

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
    LockstepLink,
    NodeConfig,
    add_common_arguments,
    common_from_args,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)

if TYPE_CHECKING:
    from hil.bus import Publisher, ZenohTransport
    from hil.core.command import FlightControl, GimbalCommand
    from hil.sim.scenario import Scenario
    from hil.sim.world import World

__all__ = [
    "NODE",
    "RESEND_HZ_RANGE",
    "BridgeConfig",
    "ResendLoop",
    "add_arguments",
    "cli",
    "config_from_args",
    "main",
]

#: The ROS 2 node name announced over liveliness.
NODE = "dji_bridge"

#: DJI virtual stick: commands must reach the flight controller at 5-25 Hz
#: (docs/architecture.md §6).
RESEND_HZ_RANGE = (5.0, 25.0)

_LOG = logging.getLogger("hil_adapters.dji_bridge")


@dataclass(frozen=True)
class BridgeConfig:
    """The bridge's settings.

    Attributes:
        node: Shared node settings.
        state_hz: UAV state rate (30: one per camera frame).
        command_timeout_s: Hover when the last command is older than this.
        resend_hz: Rate of the resend loop (`ResendLoop`); 0 turns it off.
        wait_for: Nodes to wait for (liveliness) before starting the clock.
        ready_timeout_s: How long to wait for them.
        lockstep: Follow the launcher's ``/clock`` (`hil.bus.clock`) instead of the
            monotonic clock.
    """

    node: NodeConfig
    state_hz: int = 30
    command_timeout_s: float = 0.5
    resend_hz: float = 10.0
    wait_for: tuple[str, ...] = ()
    ready_timeout_s: float = 30.0
    lockstep: bool = False


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the bridge's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument(
        "--state-hz", type=int, default=30, help="aircraft state messages a second (30)"
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=0.5,
        metavar="S",
        help="hover when no flight command came for S seconds (0.5)",
    )
    parser.add_argument(
        "--resend-hz",
        type=float,
        default=10.0,
        metavar="HZ",
        help="resend the last flight command at 5-25 Hz until the command timeout (0: off)",
    )
    parser.add_argument(
        "--wait-for",
        default="",
        metavar="NODE,NODE",
        help="start the world only when these nodes are alive (Zenoh liveliness)",
    )
    parser.add_argument(
        "--ready-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="how long to wait for --wait-for's nodes (30)",
    )
    parser.add_argument("--lockstep", action="store_true", help="follow the /clock ticks")


def config_from_args(args: argparse.Namespace) -> BridgeConfig:
    """Build the config from parsed options."""
    from hil.errors import UsageError

    if not 1 <= args.state_hz <= 1000:
        raise UsageError(f"--state-hz: expected 1-1000, found {args.state_hz}")
    if args.lockstep and args.state_hz != 30:
        raise UsageError(
            f"--lockstep: states go with the 30 FPS frames, found --state-hz {args.state_hz}"
        )
    if not args.command_timeout >= 0:
        raise UsageError(f"--command-timeout: expected >= 0, found {args.command_timeout}")
    lo, hi = RESEND_HZ_RANGE
    if not (args.resend_hz == 0 or lo <= args.resend_hz <= hi):
        raise UsageError(
            f"--resend-hz: expected {lo:g}-{hi:g} (DJI virtual stick's rate) or 0 (off), "
            f"found {args.resend_hz:g}"
        )
    return BridgeConfig(
        node=common_from_args(args, "bridge"),
        state_hz=args.state_hz,
        command_timeout_s=args.command_timeout,
        resend_hz=args.resend_hz,
        wait_for=tuple(n for n in args.wait_for.split(",") if n),
        ready_timeout_s=args.ready_timeout,
        lockstep=args.lockstep,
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


class ResendLoop:
    """The Mobile-SDK side of virtual stick: resend the runner's last flight command.

    Resend instants are ``k · period`` of stream time (``k >= 1``, ``period =
    round(1e9 / hz)``), a timer that runs whether or not the runner is sending. At an
    instant the loop resends the runner's last flight command when one arrived before
    it and is not older than the timeout (``0 < instant - received <= timeout``, the
    freshness rule of `hil.sim.uav.step_uav`); an instant equal to the arrival is the
    runner's own packet. A resend keeps the runner's receive time, so the timeout
    always counts from the runner's last command, never from the last resend. The
    count is exact in stream time whenever `advance` is called (the world does not
    change at a resend, so nothing needs to happen at the instant itself). `advance`
    settles the instants strictly before the time it is given: a command may still
    arrive at that very instant (the bridge advances to a tick's time, then takes the
    commands stamped with it), and then it is the runner's packet, not a resend.

    Args:
        hz: Resend rate; 0 turns resending off (expiries are still counted).
        timeout_ns: The command timeout (`hil.sim.uav.UavParams.command_timeout_ns`).

    Attributes:
        resends: Resends so far.
        expired: How often the runner's last command outlived the timeout (each one a
            hover, the resends stopped).
        received_ns: Stream time of the runner's last flight command (None: none yet).
        last_resend_ns: Stream time of the last resend (None: none yet).
    """

    def __init__(self, hz: float, timeout_ns: int) -> None:
        if not (hz == 0 or RESEND_HZ_RANGE[0] <= hz <= RESEND_HZ_RANGE[1]):
            raise ValueError(f"hz={hz!r}, expected 0 or {RESEND_HZ_RANGE[0]}-{RESEND_HZ_RANGE[1]}")
        if timeout_ns < 0:
            raise ValueError(f"timeout_ns={timeout_ns!r}, expected >= 0")
        self.hz = float(hz)
        self.period_ns = round(1e9 / hz) if hz else 0
        self.timeout_ns = timeout_ns
        self.resends = 0
        self.expired = 0
        self.received_ns: int | None = None
        self.last_resend_ns: int | None = None
        self.command: FlightControl | None = None
        self._next_k = 1  # the first instant not yet looked at
        self._fresh = False  # the held command has not outlived the timeout yet

    def on_command(self, command: FlightControl, received_ns: int) -> None:
        """Take the runner's new flight command, received at stream time ``received_ns``.

        The instants before it resend the previous command.
        """
        self.advance(received_ns)
        self.command = command
        self.received_ns = received_ns
        self._fresh = True

    def advance(self, t_ns: int) -> int:
        """Make the resends due before stream time ``t_ns`` (exclusive); return how many."""
        made = 0
        received = self.received_ns
        if self.period_ns and t_ns > 0:
            end_k = (t_ns - 1) // self.period_ns
            if received is not None:
                lo = max(self._next_k, received // self.period_ns + 1)
                hi = min(end_k, (received + self.timeout_ns) // self.period_ns)
                if hi >= lo:
                    made = hi - lo + 1
                    self.resends += made
                    self.last_resend_ns = hi * self.period_ns
            self._next_k = max(self._next_k, end_k + 1)
        if self._fresh and received is not None and t_ns - received > self.timeout_ns:
            self._fresh = False
            self.expired += 1
        return made

    def report(self) -> dict[str, Any]:
        """The loop's part of the bridge's report."""
        return {
            "resend_hz": self.hz,
            "resends": self.resends,
            "commands_expired": self.expired,
            "last_command_ns": self.received_ns,
            "last_resend_ns": self.last_resend_ns,
        }


class _Inbox:
    """Commands as they arrive on Zenoh threads, stamped with the monotonic clock."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._items: deque[tuple[int, FlightControl | GimbalCommand, int]] = deque()
        self.bad = 0

    def put(self, command: FlightControl | GimbalCommand, frame_seq: int = -1) -> None:
        with self._cond:
            self._items.append((time.monotonic_ns(), command, frame_seq))
            self._cond.notify()

    def drain(self) -> list[tuple[int, FlightControl | GimbalCommand, int]]:
        with self._cond:
            items = list(self._items)
            self._items.clear()
        return items

    def wait(self, timeout_s: float) -> None:
        with self._cond:
            if not self._items:
                self._cond.wait(max(0.0, timeout_s))


def _lockstep(
    bus: ZenohTransport,
    world: World,
    scenario: Scenario,
    inbox: _Inbox,
    stopped: threading.Event,
    state_pub: Publisher,
    touch_pub: Publisher,
    resend: ResendLoop,
    node: NodeConfig,
) -> dict[str, Any]:
    """The bridge's part of the lockstep protocol (`hil.bus.clock`), until stopped.

    Per ``/clock`` tick ``t_k``: stop the world at every camera frame stamp up to the
    newest frame at ``t_k`` and publish its state, advance to ``t_k``, ack
    ``advanced``; wait for the runner's flight and gimbal command of that frame,
    apply them (flight first) and ack ``applied``. A touchdown, or the scenario's
    timeout after the last tick, publishes the touchdown report and acks ``end``.
    The resends between ticks are counted on stream time (they leave the world as it
    is, so the run stays step for step that of ``hil land``).

    Returns:
        ``published`` (states), ``commands`` (applied), ``report`` (touchdown report).
    """
    import json

    from hil import topics
    from hil.bus.clock import tick_of, tick_time_ns
    from hil.core.command import FlightControl
    from hil.core.schedule import CAMERA_FPS, frame_stamp_ns, newest_frame_index
    from hil.msgs import encode, new
    from hil.record import uav_state_message

    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    link = LockstepLink(bus, NODE, (topics.UAV_STATE, TOUCHDOWN_TOPIC), node)
    flights: dict[int, FlightControl] = {}
    gimbals: dict[int, GimbalCommand] = {}
    last = -1
    published = commands = 0
    report: dict[str, Any] = {}

    def take_commands() -> None:
        for _, command, seq in inbox.drain():
            if isinstance(command, FlightControl):
                flights[seq] = command
            else:
                gimbals[seq] = command

    def end(k: int, timed_out: bool) -> None:
        resend.advance(world.t_ns)
        report.update(touchdown_report(world, timed_out))
        text = json.dumps(report, sort_keys=True)
        touch_pub.publish(encode(new(TOUCHDOWN_TYPE, data=text), TOUCHDOWN_TYPE), wall_ns())
        link.ack("end", k, report=report)
        _LOG.info("lockstep end at tick %d: %s", k, text)

    while not stopped.is_set():
        link.poll_ready()
        t_k = link.next_tick(0.1)
        if t_k is None or report:
            continue
        k = tick_of(t_k)
        index = newest_frame_index(t_k, CAMERA_FPS)
        for n in range(last + 1, index + 1):
            stamp = frame_stamp_ns(n, CAMERA_FPS)
            world.advance_to(stamp)
            if world.touchdown is not None:
                break
            state_pub.publish(
                encode(uav_state_message(world.state, n, stamp), state_type), wall_ns()
            )
            published += 1
        last = index
        if world.touchdown is None:
            world.advance_to(t_k)
        if world.touchdown is not None:
            end(k, False)
            continue
        link.ack("advanced", k, index)
        take_commands()
        while not (index in flights and index in gimbals) and not stopped.is_set():
            inbox.wait(0.1)
            take_commands()
        if stopped.is_set():
            break
        flight = flights.pop(index)
        resend.on_command(flight, world.t_ns)
        world.set_flight_command(flight)
        world.set_gimbal_command(gimbals.pop(index))
        commands += 2
        for seq in [s for s in (*flights, *gimbals) if s < index]:
            flights.pop(seq, None)
            gimbals.pop(seq, None)
        if tick_time_ns(k + 1) > scenario.timeout_ns:
            end(k, True)
        else:
            link.ack("applied", k, index)
    return {"published": published, "commands": commands, "report": report, **link.ignored()}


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
    from hil.bus.command_gate import CommandGate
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
    resend = ResendLoop(config.resend_hz, world.params.uav.command_timeout_ns)
    fc_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    gr_type = topics.TOPIC_TYPES[topics.GIMBAL_ROTATION]
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    command_topics = (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION)
    runner_gids = {t: config.node.peer_gid("jetson_runner", t) for t in command_topics}
    gate = CommandGate({t: gid for t, gid in runner_gids.items() if gid is not None})
    gate_lock = threading.Lock()

    def admit(sample: Sample, command: FlightControl | GimbalCommand, seq: int) -> None:
        """Queue a command the gate lets through; count the others."""
        with gate_lock:
            reason = gate.check(sample.topic, sample.attachment, command, time.monotonic_ns())
        if reason is None:
            inbox.put(command, seq)
        elif gate.rejected[reason] == 1:
            _LOG.warning("rejected a command on %s: %s", sample.topic, reason)

    def on_flight(sample: Sample) -> None:
        try:
            m = decode(sample.data, fc_type)
            command = FlightControl(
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
            seq = int(m.frame_seq)
        except Exception as exc:  # a bad command is counted, never fatal
            inbox.bad += 1
            _LOG.warning("bad flight command: %s", exc)
            return
        admit(sample, command, seq)

    def on_gimbal(sample: Sample) -> None:
        try:
            m = decode(sample.data, gr_type)
            command = GimbalCommand(mode=GimbalMode(m.mode), pitch=float(m.pitch))
            seq = int(m.frame_seq)
        except Exception as exc:
            inbox.bad += 1
            _LOG.warning("bad gimbal command: %s", exc)
            return
        admit(sample, command, seq)

    hz = config.state_hz
    published = skipped = commands = 0
    report: dict[str, Any] = {}
    extra: dict[str, Any] = {}  # the lockstep link's counts
    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
    ):
        state_pub = bus.publisher(topics.UAV_STATE, state_type)
        touch_pub = bus.publisher(TOUCHDOWN_TOPIC, TOUCHDOWN_TYPE)
        bus.subscribe(topics.FLIGHT_CONTROL, fc_type, on_flight)
        bus.subscribe(topics.GIMBAL_ROTATION, gr_type, on_gimbal)
        if config.lockstep:
            stats = _lockstep(
                bus, world, scenario, inbox, stopped, state_pub, touch_pub, resend, config.node
            )
            report = stats.pop("report")
            published, commands = stats.pop("published"), stats.pop("commands")
            extra.update(stats)
        else:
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
                for arrival, command, _ in inbox.drain():
                    at = max(0, arrival - t0)
                    publish_due(at)
                    world.advance_to(max(world.t_ns, at))
                    commands += 1
                    if isinstance(command, FlightControl):
                        # Received now, in the world's time: the timeout counts from here.
                        resend.on_command(command, world.t_ns)
                        world.set_flight_command(command)
                    else:
                        world.set_gimbal_command(command)
                publish_due(now)
                resend.advance(max(now, world.t_ns))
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
            resend.advance(max(time.monotonic_ns() - t0, world.t_ns))
    if not report:
        report = touchdown_report(world, False)
    report.update(
        {
            "node": NODE,
            "states_published": published,
            "states_skipped": skipped,
            "commands": commands,
            "bad_commands": inbox.bad,
            **gate.report(),
            **resend.report(),
            **extra,
            "published": bus.sent(),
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
