"""The bridge's virtual-stick side: commands off the wire, and the Mobile SDK's resends.

`CommandInbox` takes the runner's flight and gimbal commands on Zenoh threads:
decoded, passed through the command gate (`hil.bus.command_gate.CommandGate`: the
runner's publisher, each its next sequence number, finite values within DJI's limits) and
queued with their monotonic arrival time for the bridge's loop; a command that
cannot be decoded or that the gate rejects is counted, never fatal. `ResendLoop` is
the ground station's virtual-stick timer that resends the last flight command
(`hil_adapters.dji_bridge` describes both). `IntrusionHold` is the bridge's answer to
an intrusion the gate declared: hover at once, for `INTRUSION_HOLD_S`, then end.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from typing import TYPE_CHECKING, Any

from hil_adapters.common import NodeConfig

if TYPE_CHECKING:
    from hil.bus import Sample, ZenohTransport
    from hil.bus.command_gate import Intrusion
    from hil.core.command import FlightControl, GimbalCommand

__all__ = ["INTRUSION_HOLD_S", "RESEND_HZ_RANGE", "CommandInbox", "IntrusionHold", "ResendLoop"]

#: DJI virtual stick: commands must reach the flight controller at 5-25 Hz
#: (docs/architecture.md §6).
RESEND_HZ_RANGE = (5.0, 25.0)
#: After an intrusion the bridge hovers the aircraft this long (stream time: four
#: hover timeouts, so the hover is seen settled in the states), then ends the flight.
INTRUSION_HOLD_S = 2.0

_LOG = logging.getLogger("hil_adapters.dji_bridge")
#: Refusals that say the command was not the runner's (not a heartbeat of it).
_NOT_THE_RUNNER = frozenset({"type_hash", "no_attachment", "publisher"})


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
        self._stopped = False  # `stop`: nothing is resent any more

    def stop(self, t_ns: int) -> None:
        """Stop resending from stream time ``t_ns`` on (the bridge hovers: an intrusion)."""
        self.advance(t_ns)
        self._stopped = True
        self._fresh = False

    def on_command(self, command: FlightControl, received_ns: int) -> None:
        """Take the runner's new flight command, received at stream time ``received_ns``.

        The instants before it resend the previous command. After `stop`, none is
        taken.
        """
        if self._stopped:
            return
        self.advance(received_ns)
        self.command = command
        self.received_ns = received_ns
        self._fresh = True

    def advance(self, t_ns: int) -> int:
        """Make the resends due before stream time ``t_ns`` (exclusive); return how many."""
        made = 0
        received = None if self._stopped else self.received_ns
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


class IntrusionHold:
    """The bridge's hover after an intrusion, and what the aircraft did meanwhile.

    Args:
        intrusion: What the gate declared.
        t_ns: Stream time the hover began (the intrusion's arrival).
        altitude_m: The aircraft's altitude then.
        hold_s: How long to hover before the flight ends (`INTRUSION_HOLD_S`).
    """

    def __init__(
        self, intrusion: Intrusion, t_ns: int, altitude_m: float, hold_s: float = INTRUSION_HOLD_S
    ) -> None:
        self.intrusion = intrusion
        self.start_ns = t_ns
        self.end_ns = t_ns + round(hold_s * 1e9)
        self.altitude_m = altitude_m
        self.low_m = self.high_m = altitude_m
        self.states = 0

    def see(self, altitude_m: float) -> None:
        """Note the altitude of a state published during the hover."""
        self.low_m = min(self.low_m, altitude_m)
        self.high_m = max(self.high_m, altitude_m)
        self.states += 1

    def over(self, t_ns: int) -> bool:
        """Whether the hover has lasted its time at stream time ``t_ns``."""
        return t_ns >= self.end_ns

    def report(self) -> dict[str, Any]:
        """The hover's part of the report's ``intrusion``."""
        return {
            "at_s": self.start_ns / 1e9,
            "altitude_m": self.altitude_m,
            "hover_s": (self.end_ns - self.start_ns) / 1e9,
            "hover_altitude_m": [self.low_m, self.high_m],
            "hover_states": self.states,
        }


class CommandInbox:
    """Commands as they arrive on Zenoh threads, gated, stamped with the monotonic clock.

    Args:
        node: The bridge's shared settings: the runner's key, from which its command
            GIDs follow (without it, the gate takes the first good publisher of each
            topic).

    Attributes:
        gate: The command gate (its counts go in the bridge's report).
        bad: Commands that could not be decoded.
        watch: The runner's stall watch (`hil.up.supervisor.StallWatch`, the runner's
            stall limit): each flight command under the runner's GID is a heartbeat,
            whether or not the gate applies it (a refused voice is not a silent one).
    """

    def __init__(self, node: NodeConfig) -> None:
        from hil import topics
        from hil.bus.command_gate import CommandGate

        self._cond = threading.Condition()
        self._items: deque[tuple[int, FlightControl | GimbalCommand, int]] = deque()
        self.bad = 0
        command_topics = (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION)
        runner_gids = {t: node.peer_gid("jetson_runner", t) for t in command_topics}
        self.gate = CommandGate({t: gid for t, gid in runner_gids.items() if gid is not None})
        self._gate_lock = threading.Lock()
        from hil.node_specs import node_spec
        from hil.up.supervisor import StallWatch

        runner = node_spec("jetson_runner")
        self.watch = StallWatch({runner.name: runner.stall_s})
        self._heartbeat = runner.heartbeat  # its flight commands

    def subscribe(self, bus: ZenohTransport) -> None:
        """Take the flight and gimbal commands published on ``bus``."""
        from hil import topics

        # Any type hash: one that is not hil's is counted by the gate, never unheard.
        for topic, callback in (
            (topics.FLIGHT_CONTROL, self._on_flight),
            (topics.GIMBAL_ROTATION, self._on_gimbal),
        ):
            bus.subscribe(topic, topics.TOPIC_TYPES[topic], callback, any_hash=True)

    def _foreign_hash(self, sample: Sample) -> bool:
        """Whether the sample's type hash is another definition's (then counted, refused)."""
        from hil.bus.command_gate import type_hash_problem

        type_hash = sample.key.rsplit("/", 1)[-1]
        reason = type_hash_problem(type_hash, sample.typename)
        if reason is None:
            return False
        with self._gate_lock:
            self.gate.refuse(sample.topic, sample.attachment, reason)
            first = self.gate.rejected[reason] == 1
        if first:
            _LOG.warning("rejected a command on %s: type hash %s", sample.topic, type_hash)
        return True

    def _admit(self, sample: Sample, command: FlightControl | GimbalCommand, seq: int) -> None:
        """Queue a command the gate lets through; count the others."""
        with self._gate_lock:
            reason = self.gate.check(sample.topic, sample.attachment, command, time.monotonic_ns())
            # The one "sequence" refusal that declared it; later ones are "intrusion".
            intrusion = self.gate.intrusion if reason == "sequence" else None
        if sample.topic == self._heartbeat and reason not in _NOT_THE_RUNNER:
            self.watch.beat("jetson_runner")
        if reason is None:
            self.put(command, seq)
        elif intrusion is not None:
            _LOG.warning("intrusion: %s; no more commands taken", intrusion.describe())
            with self._cond:
                self._cond.notify()  # the bridge's loop hovers the aircraft at once
        elif self.gate.rejected[reason] == 1:
            _LOG.warning("rejected a command on %s: %s", sample.topic, reason)

    def intrusion(self) -> Intrusion | None:
        """The intrusion the gate declared (None: none)."""
        with self._gate_lock:
            return self.gate.intrusion

    def _on_flight(self, sample: Sample) -> None:
        from hil import topics
        from hil.core.command import (
            CoordinateSystem,
            FlightControl,
            RollPitchMode,
            VerticalMode,
            YawMode,
        )
        from hil.msgs import decode

        if self._foreign_hash(sample):
            return
        try:
            m = decode(sample.data, topics.TOPIC_TYPES[topics.FLIGHT_CONTROL])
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
            self.bad += 1
            _LOG.warning("bad flight command: %s", exc)
            return
        self._admit(sample, command, seq)

    def _on_gimbal(self, sample: Sample) -> None:
        from hil import topics
        from hil.core.command import GimbalCommand, GimbalMode
        from hil.msgs import decode

        if self._foreign_hash(sample):
            return
        try:
            m = decode(sample.data, topics.TOPIC_TYPES[topics.GIMBAL_ROTATION])
            command = GimbalCommand(mode=GimbalMode(m.mode), pitch=float(m.pitch))
            seq = int(m.frame_seq)
        except Exception as exc:
            self.bad += 1
            _LOG.warning("bad gimbal command: %s", exc)
            return
        self._admit(sample, command, seq)

    def put(self, command: FlightControl | GimbalCommand, frame_seq: int = -1) -> None:
        """Queue a command, stamped now."""
        with self._cond:
            self._items.append((time.monotonic_ns(), command, frame_seq))
            self._cond.notify()

    def drain(self) -> list[tuple[int, FlightControl | GimbalCommand, int]]:
        """Take every queued ``(arrival_ns, command, frame_seq)``, oldest first."""
        with self._cond:
            items = list(self._items)
            self._items.clear()
        return items

    def wait(self, timeout_s: float) -> None:
        """Wait until a command is queued, at most ``timeout_s``."""
        with self._cond:
            if not self._items:
                self._cond.wait(max(0.0, timeout_s))
