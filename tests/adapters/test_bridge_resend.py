"""The DJI bridge's resend loop (``--resend-hz``): the Mobile-SDK side of virtual stick.

The loop resends the runner's last flight command at 5-25 Hz on the stream-time grid
and stops once that command is older than the command timeout, so the aircraft hovers
one timeout after the runner's last command, never one timeout after the last resend.
Checked on the pure loop (hypothesis, against a brute-force count), on the bridge as a
real process fed by this test's own Zenoh peer acting as the runner, and in lockstep
(the digest stays ``hil land``'s).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hil import topics
from hil.cli import main as hil_main
from hil.core.command import FlightControl
from hil.msgs import decode, encode, header, new, stamp_ns
from hil.nodes import load_adapter
from hil.up import Launch, NodeLaunch, run_up

from .node_helpers import WAIT_S, kill_group, listening_peer, start_node, wait_matched
from .test_nodes import zenoh_ok  # noqa: F401 (a fixture)

bridge = load_adapter("dji_bridge")
ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
TIMEOUT_NS = 500_000_000  # --command-timeout's default
FC_TYPE = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
STATE_TYPE = topics.TOPIC_TYPES[topics.UAV_STATE]
PHYSICS_STEP_NS = 10_000_000  # hil.sim.world.MAX_STEP_NS: freshness is per sub-step


def brute_force(hz: float, timeout_ns: int, arrivals: list[int], end_ns: int) -> tuple[int, int]:
    """Resends and expiries by definition: every instant k/hz before the end, the command
    before it (an instant at the end is not settled yet: a command may still arrive at it).
    """
    if not arrivals:
        return 0, 0
    resends = 0
    if hz:
        period = round(1e9 / hz)
        for k in range(1, (end_ns - 1) // period + 1):
            # The newest command at the instant; one arriving at it is the runner's packet.
            before = [a for a in arrivals if a <= k * period]
            if before and 0 < k * period - before[-1] <= timeout_ns:
                resends += 1
    ends = [b - 1 for b in arrivals[1:]] + [end_ns]
    expired = sum(e - a > timeout_ns for a, e in zip(arrivals, ends, strict=True))
    return resends, expired


@settings(max_examples=300, deadline=None)
@given(
    hz=st.sampled_from([0.0, 5.0, 7.0, 10.0, 12.5, 25.0]),
    timeout_ms=st.integers(0, 900),
    gaps_ms=st.lists(st.integers(0, 1500), max_size=12),
    polls_ms=st.lists(st.integers(0, 400), max_size=12),
    tail_ms=st.integers(0, 2000),
)
# CI found it: the bridge advances to a tick's time, then a command stamped with that
# very instant arrives; it is the runner's packet, so the instant is no resend.
@example(hz=5.0, timeout_ms=20, gaps_ms=[480, 1500, 20], polls_ms=[0, 0, 0], tail_ms=0)
def test_the_loop_resends_each_instant_whose_last_command_is_fresh_and_no_other(
    hz, timeout_ms, gaps_ms, polls_ms, tail_ms
):
    timeout_ns = timeout_ms * 1_000_000
    loop = bridge.ResendLoop(hz, timeout_ns)
    t = 0
    arrivals = []
    command = FlightControl(roll=1.0)
    for i, gap in enumerate(gaps_ms):
        t += gap * 1_000_000
        if i < len(polls_ms):  # the bridge's loop also advances between commands
            loop.advance(t - polls_ms[i] * 1_000_000)
        loop.on_command(command, t)
        arrivals.append(t)
    end = t + tail_ms * 1_000_000
    made = loop.advance(end)
    expected, expired = brute_force(hz, timeout_ns, arrivals, end)
    assert loop.resends == expected
    assert loop.expired == expired
    assert loop.advance(end) == 0  # nothing is resent twice
    assert made <= loop.resends
    if loop.last_resend_ns is not None:
        assert 0 < loop.last_resend_ns - arrivals[-1] <= timeout_ns or made == 0
        assert loop.last_resend_ns < end


def test_the_loop_refuses_a_rate_outside_dji_virtual_sticks_5_to_25_hz():
    for hz in (1.0, 4.99, 25.01, -10.0, math.nan):
        with pytest.raises(ValueError, match="hz"):
            bridge.ResendLoop(hz, TIMEOUT_NS)


@pytest.mark.parametrize("value", ["3", "26", "-5", "nan", "inf", "fast"])
def test_a_bad_resend_rate_is_one_error_line_and_exit_2(value, capsys):
    # In process: the option is refused before the node joins Zenoh.
    assert bridge.cli(["--resend-hz", value]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ")
    assert err.count("\n") == 1, err
    assert "--resend-hz" in err


def test_the_bridge_process_refuses_a_bad_resend_rate_with_exit_2():
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "node", "dji-bridge", "--resend-hz", "26"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: --resend-hz: expected 5-25")
    assert proc.stderr.count("\n") == 1, proc.stderr


def flight_command() -> bytes:
    # Forward at 1 m/s (VELOCITY + BODY: roll is forward).
    msg = new(
        FC_TYPE,
        header=header(0, "base_link"),
        roll=1.0,
        roll_pitch_mode=1,  # VELOCITY
        yaw_mode=1,  # ANGULAR_VELOCITY
        coordinate_system=1,  # BODY
    )
    return encode(msg, FC_TYPE)


@dataclass
class Flight:
    """What `fly_then_stop` saw: the bridge's report, its states, the send gaps."""

    report: dict[str, Any]
    states: list[Any]  # in stamp order
    gaps_s: list[float]  # wall-clock time between consecutive commands sent

    def first_command_window(self) -> tuple[int, int]:
        """Stream time of the first command's arrival lies in ``[lo, hi)``: after the
        last state that still hovers on no command, up to the first commanded one."""
        i = next(i for i, m in enumerate(self.states) if not m.hovering_timeout)
        return stamp_ns(self.states[i - 1].header), stamp_ns(self.states[i].header)


def fly_then_stop(tmp_path: Path, hz: int, timeout_s: float) -> Flight:
    """The bridge alone; this test is its runner: 4 Hz for 2 s, then silence until the
    bridge's stream time is 1.7 s past one timeout after the last command."""
    report = tmp_path / "bridge.json"
    states: list[Any] = []
    lock = threading.Lock()

    def on_state(sample: Any) -> None:
        with lock:
            states.append(decode(sample.data, STATE_TYPE))

    def newest_ns() -> int:
        with lock:
            return max(stamp_ns(m.header) for m in states)

    proc = None
    try:
        with listening_peer("resend_tester") as (bus, port):
            bus.subscribe(topics.UAV_STATE, STATE_TYPE, on_state)
            pub = bus.publisher(topics.FLIGHT_CONTROL, FC_TYPE)
            proc = start_node(
                "dji-bridge", port, "--scenario", "linear", "--seed", "0",
                "--report", str(report), "--resend-hz", str(hz),
                "--command-timeout", str(timeout_s),
            )  # fmt: skip
            wait_matched(pub, proc, "the bridge did not subscribe")
            deadline = time.monotonic() + WAIT_S
            while not states and time.monotonic() < deadline:
                time.sleep(0.01)
            assert states, "no state from the bridge"
            sent = []
            for _ in range(9):
                pub.publish(flight_command(), 0)
                sent.append(time.monotonic())
                time.sleep(0.25)
            # The last command arrived after the newest state heard then.
            until = newest_ns() + round((timeout_s + 1.7) * 1e9)
            deadline = time.monotonic() + WAIT_S
            while newest_ns() < until and time.monotonic() < deadline:
                time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGTERM)
        _, err = proc.communicate(timeout=WAIT_S)
        assert proc.returncode == 0, err.decode()
    finally:
        if proc is not None:
            kill_group(proc)
    with lock:
        got = sorted(states, key=lambda m: stamp_ns(m.header))
    gaps = [b - a for a, b in itertools.pairwise(sent)]
    return Flight(json.loads(report.read_text()), got, gaps)


@pytest.mark.usefixtures("zenoh_ok")
@pytest.mark.parametrize(("hz", "timeout_s"), [(5, 0.5), (25, 0.5), (0, 0.8)])
def test_the_bridge_resends_at_its_rate_and_stops_at_the_timeout_then_hovers(
    tmp_path, hz, timeout_s
):
    """Judged on the bridge's own stream time (its states' stamps and its report),
    never on when this test sent or heard a message."""
    flight = fly_then_stop(tmp_path, hz, timeout_s)
    report, states = flight.report, flight.states
    last_ns = report["last_command_ns"]
    timeout_ns = round(timeout_s * 1e9)

    def since(m: Any) -> int:
        return stamp_ns(m.header) - last_ns

    hover_ms = next(since(m) for m in states if since(m) > 0 and m.hovering_timeout) / 1e6
    print(
        f"\n--resend-hz {hz}, --command-timeout {timeout_s}: {report['resends']} resends; "
        f"last resend {report['last_resend_ns'] and report['last_resend_ns'] - last_ns} ns "
        f"after the last command; first hovering state {hover_ms:.1f} ms after it; "
        f"longest send gap {max(flight.gaps_s):.3f} s"
    )
    assert report["resend_hz"] == hz
    assert report["commands"] == 9
    # The last command's timeout runs out once, plus once per gap between two commands
    # that outlived it: the sender's gaps, within 0.1 s of delivery jitter, bound those.
    slack = 0.1
    assert (
        1 + sum(g > timeout_s + slack for g in flight.gaps_s)
        <= report["commands_expired"]
        <= 1 + sum(g > timeout_s - slack for g in flight.gaps_s)
    )
    if hz:
        # One resend at each instant k/hz after the first command's arrival up to one
        # timeout after the last one's (the 250 ms gaps never outlive the timeout);
        # the first arrival lies between two state stamps.
        period = round(1e9 / hz)
        lo, hi = flight.first_command_window()
        top = (last_ns + timeout_ns) // period
        assert top - hi // period <= report["resends"] <= top - lo // period
        # The last resend is within one timeout of the runner's last command, and not
        # earlier than one period before that timeout ran out: then it stopped,
        # although the bridge ran on for 1.7 s more.
        assert timeout_ns - period < report["last_resend_ns"] - last_ns <= timeout_ns
    else:
        assert report["resends"] == 0
        assert report["last_resend_ns"] is None
    # The aircraft flies while the commands come and until one timeout after the
    # runner's last command, and hovers from then on (freshness is decided at the start
    # of each 10 ms physics sub-step). Had a resend restarted the timeout, it would
    # have flown on for up to another timeout.
    commanded = [m for m in states if -1_500_000_000 <= since(m) <= timeout_ns]
    hovering = [m for m in states if since(m) > timeout_ns + PHYSICS_STEP_NS]
    assert len(commanded) >= 0.8 * 30 * 2.0
    assert len(hovering) >= 0.8 * 30 * 1.5
    assert max(math.hypot(m.velocity.x, m.velocity.y) for m in commanded) > 0.5
    assert not any(m.hovering_timeout for m in commanded)
    assert all(m.hovering_timeout for m in hovering)
    assert math.hypot(hovering[-1].velocity.x, hovering[-1].velocity.y) < 0.05


@pytest.mark.usefixtures("zenoh_ok")
def test_resending_leaves_a_lockstep_run_step_for_step_that_of_hil_land(tmp_path, capsys):
    # hil land in process (the same command; its process is not what is compared).
    assert hil_main(["land", "--scenario", str(FIXTURE), "--json"]) == 0
    expected = json.loads(capsys.readouterr().out)
    launch = Launch(
        scenario=str(FIXTURE), nodes={"dji_bridge": NodeLaunch(values={"resend_hz": 25.0})}
    )
    result, _ = run_up(launch, lockstep=True, work_dir=tmp_path)
    report = json.loads((tmp_path / "dji_bridge.json").read_text())
    print(f"\nlockstep, --resend-hz 25: {report['resends']} resends, digest {result.digest}")
    assert result.digest == expected["digest"]
    assert result.landed == expected["landed"]
    assert report["resend_hz"] == 25
    # Commands every 125 ms from t = 0 never go stale: a resend at every 40 ms instant
    # of the flight except those on a command (multiples of 1 s), counted on stream time.
    end_ns = report["t_ns"]

    def instants(until: int) -> int:  # those before ``until``: one at it is not settled yet
        last = (until - 1) // 40_000_000
        return sum(j * 40_000_000 % 125_000_000 != 0 for j in range(1, last + 1))

    assert instants(end_ns) <= report["resends"] <= instants(end_ns + 125_000_000)
    assert report["commands_expired"] == 0
