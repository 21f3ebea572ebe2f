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
hover timeout still counts from the runner's last accepted command. A sequence
conflict under the runner's GID (a second source using it) is an intrusion: the
gate takes nothing more from the runner, and the bridge hovers the aircraft at once
(it drops the flight command, as when the runner falls silent, and stops resending),
holds the hover for `hil_adapters.virtual_stick.INTRUSION_HOLD_S` of stream time and
then ends the flight (a touchdown report with ``landed`` false); the report's
``intrusion`` names it, with the altitude at the intrusion and the range it stayed in.

It publishes ``/uav/state`` (``hil_msgs/UavState``) at ``--state-hz`` (default 30, one
per camera frame: state ``n`` is stamped at camera frame ``n``'s capture stamp and
carries ``frame_seq = n``), and once the aircraft touches down (or the scenario's
timeout passes) one ``std_msgs/String`` on ``/hil/touchdown`` holding a JSON report
(`touchdown_report`). It keeps publishing the (frozen) state until stopped.

The command intake and the resend loop are `hil_adapters.virtual_stick`; this module
holds the node: its options, the world's real-time and lockstep loops, the reports.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hil_adapters.common import (
    READY_TIMEOUT,
    TOUCHDOWN_TOPIC,
    TOUCHDOWN_TYPE,
    LockstepLink,
    NodeConfig,
    add_common_arguments,
    check_bound,
    common_from_args,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)
from hil_adapters.flight_account import TOUCHDOWN_GATE_KEYS, HoverWatch, touchdown_report
from hil_adapters.virtual_stick import RESEND_HZ_RANGE, CommandInbox, IntrusionHold, ResendLoop

from hil.node_specs import node_spec

if TYPE_CHECKING:
    from hil.bus import Publisher, ZenohTransport
    from hil.core.command import FlightControl, GimbalCommand
    from hil.core.latency import Decision
    from hil.sim.loop_events import LoopEvents

__all__ = [
    "NODE",
    "RESEND_HZ_RANGE",
    "BridgeConfig",
    "HoverWatch",
    "ResendLoop",
    "add_arguments",
    "cli",
    "config_from_args",
    "main",
]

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
    # The launch file's bound (hil.node_specs), so a node started by hand is held to it too.
    timeout = node_spec("dji_bridge").option("command_timeout_s").bound
    assert timeout is not None
    check_bound("--command-timeout", args.command_timeout, timeout)
    check_bound("--ready-timeout", args.ready_timeout, READY_TIMEOUT)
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


class _Bridge:
    """The bridge node: built from its config, `open` on a session, one loop, `report`.

    Building loads the scenario and its world, the command inbox and the resend loop;
    `open` makes the publishers and subscribes the commands; `run_lockstep` or
    `run_timed` moves the world until stopped.

    Args:
        config: The bridge's settings.
    """

    def __init__(self, config: BridgeConfig) -> None:
        from hil.sim.scenario import load_scenario
        from hil.sim.uav import UavParams
        from hil.sim.world import World

        self.config = config
        self.scenario = load_scenario(config.node.scenario)
        self.world = World(
            self.scenario,
            config.node.seed,
            uav_params=UavParams(command_timeout_s=config.command_timeout_s),
        )
        self.inbox = CommandInbox(config.node)
        self.resend = ResendLoop(config.resend_hz, self.world.params.uav.command_timeout_ns)
        self.published = self.skipped = self.commands = 0
        self.touchdown: dict[str, Any] = {}  # the touchdown report, once sent
        # Lockstep: the runner's commands by frame, until that frame's tick applies them.
        self._flights: dict[int, FlightControl] = {}
        self._gimbals: dict[int, GimbalCommand] = {}
        self.extra: dict[str, Any] = {}  # the lockstep link's counts
        self.hover = HoverWatch()
        self.hold: IntrusionHold | None = None  # the hover after an intrusion

    def open(self, bus: ZenohTransport) -> tuple[Publisher, Publisher]:
        """Publish the state and the touchdown, subscribe the commands; return both publishers."""
        from hil import topics

        state_pub = bus.publisher(topics.UAV_STATE, topics.TOPIC_TYPES[topics.UAV_STATE])
        touch_pub = bus.publisher(TOUCHDOWN_TOPIC, TOUCHDOWN_TYPE)
        self.inbox.subscribe(bus)
        return state_pub, touch_pub

    def _publish_state(self, state_pub: Publisher, n: int, stamp: int) -> None:
        """Publish the world now as state ``n``, stamped ``stamp``."""
        from hil import topics
        from hil.msgs import encode
        from hil.record import uav_state_message

        msg = uav_state_message(self.world.state, n, stamp)
        state_pub.publish(encode(msg, topics.TOPIC_TYPES[topics.UAV_STATE]), wall_ns())
        self.published += 1
        self.hover.observe(msg, stamp)
        if self.hold is not None:
            self.hold.see(self.world.state.uav.z)

    def _hover_on_intrusion(self) -> bool:
        """Hover now if the gate declared an intrusion (once); whether it holds one.

        The world is already at the intrusion's arrival; the hover is DJI's failsafe
        on a lost virtual-stick link, the one a silent runner gets: no command.
        """
        if self.hold is None:
            intrusion = self.inbox.intrusion()
            if intrusion is None:
                return False
            self.world.drop_flight_command()
            self.resend.stop(self.world.t_ns)
            self.hold = IntrusionHold(intrusion, self.world.t_ns, self.world.state.uav.z)
            _LOG.warning(
                "hovering at %.2f m from %.3f s: %s",
                self.hold.altitude_m,
                self.world.t_ns / 1e9,
                intrusion.describe(),
            )
        return True

    def _end(self, touch_pub: Publisher, timed_out: bool) -> str:
        """Publish the touchdown report; return its JSON text."""
        from hil.msgs import encode, new

        self.touchdown = touchdown_report(self.world, timed_out)
        # The gate's counts ride along: a launcher that did not start this bridge
        # (``hil up --external dji-bridge``) has no report file, only this message.
        gate = self.inbox.gate.report()
        self.touchdown.update({key: gate[key] for key in TOUCHDOWN_GATE_KEYS})
        self.inbox.watch.finish()  # the flight is over: the runner may fall quiet now
        text = json.dumps(self.touchdown, sort_keys=True)
        touch_pub.publish(encode(new(TOUCHDOWN_TYPE, data=text), TOUCHDOWN_TYPE), wall_ns())
        return text

    def run_lockstep(
        self, bus: ZenohTransport, pubs: tuple[Publisher, Publisher], stopped: threading.Event
    ) -> None:
        """The bridge's part of the lockstep protocol (`hil.bus.clock`), until stopped.

        Tick ``k`` is the run's decision ``k`` (`hil.sim.pipeline_timing.LoopSchedule`,
        the scenario's ``[pipeline]`` knobs and the seed): the world steps as in ``hil
        land`` (`hil.sim.loop_events.LoopEvents`) through every camera capture,
        publishing its state, and every queued command acting, to the decision instant;
        ack ``advanced`` with the decision's frame; wait for the runner's flight and
        gimbal command of that frame, queue them to act at the decision's act time (at
        once without latencies; flight first) and ack ``applied``. A touchdown, or the
        timeout after the last decision (the commands still on their way acted), publishes
        the touchdown report and acks ``end``. The resends between ticks are counted on
        stream time (they leave the world as it is, so the run stays that of ``hil land``).
        """
        from hil import topics
        from hil.sim.loop_events import LoopEvents
        from hil.sim.pipeline_timing import LoopSchedule

        state_pub, touch_pub = pubs
        world = self.world
        link = LockstepLink(bus, NODE, (topics.UAV_STATE, TOUCHDOWN_TOPIC), self.config.node)
        schedule = LoopSchedule(self.scenario.pipeline, world.seed, self.scenario.timeout_ns)
        loop = LoopEvents(world, lambda n, stamp, _: self._publish_state(state_pub, n, stamp))
        k = 0

        def end(k: int, timed_out: bool, act_ns: int = -1) -> None:
            self.resend.advance(world.t_ns)
            text = self._end(touch_pub, timed_out)
            link.ack("end", k, report=self.touchdown, act_ns=act_ns)
            _LOG.info("lockstep end at tick %d: %s", k, text)

        while not stopped.is_set():
            link.poll_ready()
            t_k = link.next_tick(0.1)
            if t_k is None or self.touchdown:
                continue
            decision = schedule.decision(k)
            if decision is None or decision.decided_ns != t_k:
                _LOG.error("tick %d at t = %d ns is not decision %s", k, t_k, decision)
                break
            k += 1
            if not loop.run_to(decision.decided_ns):
                end(k - 1, False)
                continue
            loop.take(decision.seq)  # the frame's state went out at its capture
            link.ack("advanced", k - 1, decision.seq)
            if self.hold is None and not self._apply_frame_commands(decision, loop, stopped):
                break
            if not loop.run_to(decision.decided_ns, acts=True):
                end(k - 1, False)
                continue
            held = self._hover_on_intrusion() and self.hold is not None and self.hold.over(t_k)
            if self.hold is not None:
                loop.acts.clear()  # the hover: no queued command acts any more
            if held:
                end(k - 1, False)
            elif schedule.decision(k) is None:
                loop.run_to(
                    max(self.scenario.timeout_ns, world.t_ns), acts=True, until_acts_done=True
                )
                end(k - 1, world.touchdown is None, decision.act_ns)
            else:
                link.ack("applied", k - 1, decision.seq, act_ns=decision.act_ns)
        self.extra.update(link.ignored())

    def _apply_frame_commands(
        self, decision: Decision, loop: LoopEvents, stopped: threading.Event
    ) -> bool:
        """Lockstep: wait for the decision frame's flight and gimbal command, queue them.

        Returns:
            False when stopped first.
        """
        from hil.core.command import FlightControl

        flights, gimbals, index = self._flights, self._gimbals, decision.seq

        def take_commands() -> None:
            for _, command, seq in self.inbox.drain():
                if isinstance(command, FlightControl):
                    flights[seq] = command
                else:
                    gimbals[seq] = command

        take_commands()
        while not (index in flights and index in gimbals) and not stopped.is_set():
            if self.inbox.intrusion() is not None:
                return True  # nothing more is applied: the caller hovers
            self.inbox.wait(0.1)
            take_commands()
        if stopped.is_set():
            return False
        if self.inbox.intrusion() is not None:
            return True
        flight = flights.pop(index)
        self.resend.on_command(flight, decision.act_ns)
        loop.queue(decision.act_ns, flight, gimbals.pop(index))
        self.commands += 2
        for seq in [s for s in (*flights, *gimbals) if s < index]:
            flights.pop(seq, None)
            gimbals.pop(seq, None)
        return True

    def run_timed(
        self, bus: ZenohTransport, pubs: tuple[Publisher, Publisher], stopped: threading.Event
    ) -> None:
        """Real time: move the world on the monotonic clock, apply commands at arrival."""
        from hil.core.command import FlightControl
        from hil.core.schedule import frame_stamp_ns, newest_frame_index

        state_pub, touch_pub = pubs
        config, world, resend, hz = self.config, self.world, self.resend, self.config.state_hz
        if config.wait_for:
            if not bus.wait_for_nodes(config.wait_for, config.ready_timeout_s):
                _LOG.warning("not every node of %s appeared; starting anyway", config.wait_for)
            state_pub.wait_matched(config.ready_timeout_s)
        self.inbox.drain()  # nothing counts from before the clock starts
        t0 = time.monotonic_ns()
        next_n = 0

        def publish_due(t_ns: int) -> None:
            """Publish the newest state whose stamp is <= t_ns, if not yet published."""
            nonlocal next_n
            newest = newest_frame_index(t_ns, hz)
            if newest < next_n:
                return
            self.skipped += newest - next_n
            stamp = frame_stamp_ns(newest, hz)
            world.advance_to(max(world.t_ns, stamp))
            self._publish_state(state_pub, newest, stamp)
            next_n = newest + 1

        while not stopped.is_set():
            now = time.monotonic_ns() - t0
            for arrival, command, _ in self.inbox.drain():
                if self.hold is not None:
                    continue  # taken before the intrusion, queued after: too late
                at = max(0, arrival - t0)
                publish_due(at)
                world.advance_to(max(world.t_ns, at))
                self.commands += 1
                if isinstance(command, FlightControl):
                    # Received now, in the world's time: the timeout counts from here.
                    resend.on_command(command, world.t_ns)
                    world.set_flight_command(command)
                else:
                    world.set_gimbal_command(command)
            intrusion = self.inbox.intrusion() if self.hold is None else None
            if intrusion is not None:  # hover from its arrival on
                at = max(0, intrusion.at_ns - t0)
                publish_due(at)
                world.advance_to(max(world.t_ns, at))
                self._hover_on_intrusion()
            publish_due(now)
            resend.advance(max(now, world.t_ns))
            timed_out = world.t_ns >= self.scenario.timeout_ns
            held = self.hold is not None and self.hold.over(world.t_ns)
            if not self.touchdown and (world.touchdown is not None or timed_out or held):
                text = self._end(touch_pub, timed_out and world.touchdown is None)
                _LOG.info("touchdown report: %s", text)
            due = frame_stamp_ns(next_n, hz) - (time.monotonic_ns() - t0)
            self.inbox.wait(min(0.1, due / 1e9))
        resend.advance(max(time.monotonic_ns() - t0, world.t_ns))

    def report(self, bus: ZenohTransport) -> dict[str, Any]:
        """The bridge's report, after its loop: the touchdown report and its counts.

        A ``hil-bridge-report`` (docs/json.md; `hil.results.bridge_report`), which
        ``hil verdict`` judges for nodes started by hand.
        """
        from hil.results.bridge_report import BRIDGE_FORMAT, BRIDGE_FORMAT_VERSION

        report: dict[str, Any] = {"format": BRIDGE_FORMAT, "format_version": BRIDGE_FORMAT_VERSION}
        report.update(self.touchdown or touchdown_report(self.world, False))
        gate = self.inbox.gate.report()
        if self.hold is not None:
            gate["intrusion"] = {**self.hold.intrusion.to_json(), **self.hold.report()}
        report.update(
            {
                "node": NODE,
                "states_published": self.published,
                "states_skipped": self.skipped,
                "commands": self.commands,
                "bad_commands": self.inbox.bad,
                **gate,
                **self.resend.report(),
                **self.hover.report(),
                **self.extra,
                # Lockstep waits for every node: a slow runner is no stall (as hil up's).
                "stalls": []
                if self.config.lockstep
                else [stall.to_json() for stall in self.inbox.watch.finish()],
                "published": bus.sent(),
                "seed": self.world.seed,
                "scenario": self.scenario.name,
            }
        )
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in report.items()
        }


def main(config: BridgeConfig, stop: threading.Event | None = None) -> int:
    """Run the bridge until stopped (SIGINT/SIGTERM or ``stop``).

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop.
    """
    from hil.bus import ZenohTransport

    bridge = _Bridge(config)
    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
    ):
        pubs = bridge.open(bus)
        if config.lockstep:
            bridge.run_lockstep(bus, pubs, stopped)
        else:
            bridge.run_timed(bus, pubs, stopped)
    write_report(config.node.report, bridge.report(bus))
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node dji-bridge") -> int:
    """The command line: ``hil node dji-bridge [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
