"""A peer that copies the runner's GID is an intrusion: the bridge hovers, the run fails.

``hil up`` runs its three node processes over Zenoh on loopback (live, and lockstep
for the copycat) in the default (non-secure) mode; a peer of our own listens to the
runner's flight commands, takes the GID off their attachments (what any peer on the
bus can do) and sends under it:

* the copycat re-sends each of the runner's commands with its sequence number + 1,
  as a full climb;
* the far-future peer sends one climb numbered 2⁶² + n.

Either way the bridge's gate sees two voices under one GID (`hil.bus.command_gate`):
it declares the intrusion, takes nothing more from the runner, hovers the aircraft
for `INTRUSION_HOLD_S` and ends the flight; ``hil up``'s verdict is FAIL naming it.
The recording's states show the hover: the altitude stays within 1 m of the one at
the intrusion. The single forged number never moved the runner's count: its later
commands are all still in sequence (``commands_after_intrusion``).
"""

from __future__ import annotations

import json
import queue
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hil_adapters.virtual_stick import INTRUSION_HOLD_S

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport
from hil.bus.attachment import Attachment
from hil.bus.command_gate import CONFLICTS
from hil.commands.up import _summary, json_fields, passed
from hil.jsonout import dumps
from hil.log.reader import open_log
from hil.msgs import decode, encode, new, stamp_ns
from hil.up import Launch, NodeLaunch, run_up

from ..json_contract import check_documented
from .test_rogue import distinct_ports

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"
FC_TYPE = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
#: The far-future peer sends its one command after this many of the runner's.
FAR_AFTER = 3


def _peer(endpoints: list[str], stop: threading.Event, mode: str, sent: list[int]) -> None:
    """Listen to the runner's flight commands and send climbs under its GID until stopped.

    Args:
        endpoints: The nodes' listeners.
        stop: Ends it.
        mode: ``copy`` (each command again, sequence + 1) or ``far`` (one command
            numbered 2**62 + n after `FAR_AFTER` of the runner's).
        sent: The sequence numbers it sent, appended.
    """
    try:
        bus = ZenohTransport(ZenohConfig.loopback(0, connect=endpoints), node="copycat")
    except SessionError:
        return
    heard: queue.Queue[tuple[Attachment, int]] = queue.Queue()

    def on_command(sample: Any) -> None:
        att = sample.attachment
        if att is not None and att.seq not in sent:  # not one of its own
            heard.put((att, int(decode(sample.data, FC_TYPE).frame_seq)))

    with bus:
        pub = bus.publisher(topics.FLIGHT_CONTROL, FC_TYPE)
        bus.subscribe(topics.FLIGHT_CONTROL, FC_TYPE, on_command)
        count = 0
        while not stop.is_set():
            try:
                att, frame_seq = heard.get(timeout=0.05)
            except queue.Empty:
                continue
            count += 1
            if mode == "far" and (count != FAR_AFTER or sent):
                continue
            seq = att.seq + 1 if mode == "copy" else 2**62 + att.seq
            climb = new(FC_TYPE, vertical_throttle=4.0, roll=10.0)
            climb.frame_seq = frame_seq
            sent.append(seq)
            pub.put(encode(climb, FC_TYPE), Attachment(seq, time.time_ns(), att.gid))


@dataclass
class IntrudedRun:
    """One live ``hil up`` with an intruding peer, and the states it recorded."""

    result: Any
    extras: dict[str, Any]
    sent: list[int]
    states: list[tuple[float, float]]  # (stamp s, altitude m) of every recorded state
    bus: dict[str, str]  # the log's hil_bus metadata


def _run(tmp_path: Path, mode: str, lockstep: bool = False) -> IntrudedRun:
    ports = distinct_ports()
    launch = Launch(
        scenario=str(FIXTURE),
        nodes={name: NodeLaunch(listen=(f"tcp/127.0.0.1:{port}",)) for name, port in ports.items()},
    )
    stop = threading.Event()
    sent: list[int] = []
    peer = threading.Thread(
        target=_peer,
        args=([f"tcp/127.0.0.1:{p}" for p in ports.values()], stop, mode, sent),
        daemon=True,
    )
    log = tmp_path / "run.mcap"
    peer.start()
    try:
        result, extras = run_up(launch, lockstep=lockstep, work_dir=tmp_path, record=log)
    finally:
        stop.set()
        peer.join(10)
    with open_log(log) as recorded:
        states = [
            (stamp_ns(m.decode().header) / 1e9, float(m.decode().altitude_m))
            for m in recorded.messages(topics=[topics.UAV_STATE])
        ]
        bus = dict(recorded.metadata["hil_bus"])
    return IntrudedRun(result, extras, sent, states, bus)


@pytest.fixture(scope="module", params=["copy", "far", "copy-lockstep"])
def intruded(request, tmp_path_factory) -> IntrudedRun:
    mode, _, lockstep = request.param.partition("-")
    return _run(tmp_path_factory.mktemp(request.param), mode, lockstep=bool(lockstep))


def test_a_second_voice_under_the_runners_gid_fails_the_run_naming_the_intrusion(intruded):
    result, extras = intruded.result, intruded.extras
    assert intruded.sent, "the peer never sent"
    intrusion = extras["intrusion"]
    assert intrusion is not None, extras["commands_rejected"]
    assert intrusion["kind"] in CONFLICTS
    assert intrusion["topic"] == topics.FLIGHT_CONTROL
    assert not passed(result, extras)
    text = _summary(result, extras)
    assert "verdict  FAIL: intrusion: a second source under the runner's GID" in text
    assert not result.landed
    # The bridge took nothing from the runner after it: every later one is refused.
    rejected = extras["commands_rejected"]
    assert rejected["sequence"] == 1  # the conflict; what follows is "intrusion"
    assert rejected["intrusion"] > 0
    assert extras["commands_accepted"] > 0  # the runner flew until then
    # hil up --json documents it, and the recording says it too.
    out = json.loads(dumps("hil-up", json_fields(result, extras)))
    assert check_documented(out).name == "hil-up"
    assert out["verdict"] == "FAIL"
    assert any(r.startswith("intrusion: ") for r in out["reasons"]), out["reasons"]
    assert json.loads(intruded.bus["intrusion"]) == intrusion
    assert json.loads(intruded.bus["commands_rejected"]) == rejected


def test_the_aircraft_hovers_within_a_metre_of_where_it_was_at_the_intrusion(intruded):
    intrusion = intruded.extras["intrusion"]
    at_s, altitude = intrusion["at_s"], intrusion["altitude_m"]
    after = [z for t, z in intruded.states if t >= at_s]
    # The hover lasted its time and the recording holds it: 30 states a second.
    assert intrusion["hover_s"] == INTRUSION_HOLD_S
    assert len(after) >= 0.8 * 30 * INTRUSION_HOLD_S, intruded.states[-5:]
    assert max(abs(z - altitude) for z in after) <= 1.0
    low, high = intrusion["hover_altitude_m"]
    assert altitude - 1.0 <= low <= high <= altitude + 1.0
    assert altitude > 0.5  # still in the air: the hover, not a landing


@pytest.mark.parametrize("intruded", ["far"], indirect=True)
def test_a_single_far_future_number_does_not_lock_the_runner_out(intruded):
    extras = intruded.extras
    rejected = extras["commands_rejected"]
    assert len(intruded.sent) == 1
    assert extras["intrusion"]["kind"] == "jump"
    assert extras["intrusion"]["seq"] == intruded.sent[0]
    # The forged number is the one sequence refusal; the runner's own count was never
    # moved: none of its commands out of sequence, each one after it still its next.
    assert rejected["sequence"] == 1
    after = extras["nodes"]["dji_bridge"]["commands_after_intrusion"]
    assert after["out_of_sequence"] == 0
    assert after["in_sequence"] == rejected["intrusion"] > 0


def test_after_the_stop_the_resend_loop_resends_nothing_and_takes_no_command():
    from hil_adapters.virtual_stick import ResendLoop

    from hil.core.command import FlightControl

    loop = ResendLoop(10.0, 500_000_000)
    loop.on_command(FlightControl(roll=1.0), 0)
    loop.advance(250_000_000)
    assert loop.resends == 2  # at 100 and 200 ms
    loop.stop(250_000_000)
    loop.on_command(FlightControl(roll=2.0), 300_000_000)
    loop.advance(2_000_000_000)
    assert loop.resends == 2
    assert loop.command == FlightControl(roll=1.0)
    assert loop.expired == 0  # a stop is no expiry: the bridge hovers on purpose


def test_the_hold_keeps_the_altitude_range_and_ends_after_its_time():
    from hil_adapters.virtual_stick import IntrusionHold

    from hil.bus.command_gate import Intrusion

    intrusion = Intrusion(topics.FLIGHT_CONTROL, "jump", bytes(16), 2**62, 3, 0)
    hold = IntrusionHold(intrusion, 1_000_000_000, 5.0, hold_s=2.0)
    for z in (5.1, 4.8, 5.0):
        hold.see(z)
    assert not hold.over(2_999_999_999)
    assert hold.over(3_000_000_000)
    report = hold.report()
    assert report["hover_altitude_m"] == [4.8, 5.1]
    assert (report["at_s"], report["hover_s"], report["hover_states"]) == (1.0, 2.0, 3)
