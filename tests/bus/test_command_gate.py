"""The bridge's command gate: one publisher, rising sequence numbers, values DJI accepts."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.bus.attachment import Attachment
from hil.bus.command_gate import REASONS, RELEARN_AFTER_NS, CommandGate, command_problem
from hil.core.command import (
    FlightControl,
    GimbalCommand,
    GimbalMode,
    RollPitchMode,
    VerticalMode,
    YawMode,
)

RUNNER = bytes(range(16))
ROGUE = bytes(range(1, 17))
FC = "/dji/flight_control"


def att(seq: int, gid: bytes = RUNNER, ts: int = 0) -> Attachment:
    return Attachment(seq, ts, gid)


def test_the_gate_locks_onto_the_first_good_publisher_and_refuses_others():
    gate = CommandGate()
    assert gate.check(FC, att(1), FlightControl(roll=1.0)) is None
    assert gate.runner_gids == {FC: RUNNER}
    assert gate.check(FC, att(5, ROGUE), FlightControl(vertical_throttle=4.0)) == "publisher"
    assert gate.check(FC, att(2), FlightControl()) is None
    assert gate.accepted == 2
    assert gate.report()["commands_rejected"] == dict.fromkeys(REASONS, 0) | {"publisher": 1}


def test_a_given_gid_is_the_only_one_accepted_from_the_start():
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(1, ROGUE), FlightControl()) == "publisher"
    assert gate.check(FC, att(1), FlightControl()) is None
    with pytest.raises(ValueError, match="16"):
        CommandGate(runner_gids={FC: b"short"})
    # A given GID is never learned again, however long the runner is silent.
    assert gate.check(FC, att(9, ROGUE), FlightControl(), now_ns=10**12) == "publisher"


def test_a_learned_lock_gives_way_only_after_its_publisher_fell_silent():
    gate = CommandGate()
    assert gate.check(FC, att(1), FlightControl(), now_ns=0) is None
    assert gate.check(FC, att(1, ROGUE), FlightControl(), now_ns=RELEARN_AFTER_NS) == "publisher"
    # The runner was restarted by hand: a new GID, numbering from 1 again.
    later = RELEARN_AFTER_NS + 1
    assert gate.check(FC, att(1, ROGUE), FlightControl(), now_ns=later) is None
    assert gate.runner_gids == {FC: ROGUE}
    assert gate.check(FC, att(2), FlightControl(), now_ns=later + 1) == "publisher"


def test_a_restart_numbering_from_1_passes_on_its_later_timestamps():
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(500, ts=1_000), FlightControl()) is None
    assert gate.check(FC, att(500, ts=1_000), FlightControl()) == "sequence"  # duplicate
    assert gate.check(FC, att(3, ts=900), FlightControl()) == "sequence"  # replayed
    assert gate.check(FC, att(1, ts=2_000), FlightControl()) is None  # restarted


def test_a_bad_first_command_does_not_lock_the_gate():
    gate = CommandGate()
    assert gate.check(FC, att(1, ROGUE), FlightControl(roll=math.nan)) == "non_finite"
    assert gate.runner_gids == {}
    assert gate.check(FC, None, FlightControl()) == "no_attachment"
    assert gate.check(FC, att(1), FlightControl()) is None
    assert gate.runner_gids == {FC: RUNNER}


@given(st.lists(st.integers(1, 50), min_size=1, max_size=40))
def test_only_rising_sequence_numbers_pass_per_topic(seqs):
    gate = CommandGate(runner_gids={FC: RUNNER})
    best = 0
    for seq in seqs:
        verdict = gate.check(FC, att(seq), FlightControl())
        assert (verdict is None) == (seq > best)
        if verdict is not None:
            assert verdict == "sequence"
        best = max(best, seq)
    # Another topic counts its own numbers.
    assert gate.check("/dji/gimbal_rotation", att(1), GimbalCommand()) is None


finite = st.floats(-1e3, 1e3)


@given(
    roll=finite,
    pitch=finite,
    yaw=finite,
    vertical=finite,
    rp=st.sampled_from(list(RollPitchMode)),
    ym=st.sampled_from(list(YawMode)),
    vm=st.sampled_from(list(VerticalMode)),
)
def test_values_pass_exactly_when_dji_accepts_them_in_their_mode(
    roll, pitch, yaw, vertical, rp, ym, vm
):
    command = FlightControl(
        pitch=pitch,
        roll=roll,
        yaw=yaw,
        vertical_throttle=vertical,
        roll_pitch_mode=rp,
        yaw_mode=ym,
        vertical_mode=vm,
    )
    horizontal = 30.0 if rp == RollPitchMode.ANGLE else 15.0
    ok = max(abs(roll), abs(pitch)) <= horizontal
    ok = ok and (-180.0 <= yaw <= 180.0 if ym == YawMode.ANGLE else abs(yaw) <= 100.0)
    ok = ok and (0.0 <= vertical <= 500.0 if vm == VerticalMode.POSITION else abs(vertical) <= 4.0)
    assert command_problem(command) == (None if ok else "limits")


@pytest.mark.parametrize("field", ["pitch", "roll", "yaw", "vertical_throttle"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_values_are_refused_not_clamped(field, value):
    assert command_problem(FlightControl(**{field: value})) == "non_finite"


def test_gimbal_pitch_bounds_by_mode():
    assert command_problem(GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -90.0)) is None
    assert command_problem(GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, 5.0)) == "limits"
    assert command_problem(GimbalCommand(GimbalMode.RELATIVE_ANGLE, 60.0)) is None
    assert command_problem(GimbalCommand(GimbalMode.SPEED, 150.0)) == "limits"
    assert command_problem(GimbalCommand(GimbalMode.SPEED, math.nan)) == "non_finite"
