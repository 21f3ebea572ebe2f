"""The bridge's command gate: one publisher, one voice under its GID, values DJI accepts."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.bus.attachment import Attachment
from hil.bus.command_gate import (
    CONFLICTS,
    REASONS,
    RELEARN_AFTER_NS,
    SEQUENCE_WINDOW,
    CommandGate,
    command_problem,
    sequence_conflict,
)
from hil.core.command import (
    HORIZONTAL_LIMIT_MPS,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    RollPitchMode,
    VerticalMode,
    YawMode,
)
from hil.core.final_stage import clip_speed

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


def test_a_restart_numbering_from_1_passes_only_after_a_silence():
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(500), FlightControl(), now_ns=0) is None
    # The runner restarted with the same key: after 1 s of silence it numbers from 1.
    assert gate.check(FC, att(1), FlightControl(), now_ns=RELEARN_AFTER_NS + 1) is None
    assert gate.check(FC, att(2), FlightControl(), now_ns=RELEARN_AFTER_NS + 2) is None
    assert gate.intrusion is None
    # Without the silence the same 1 is a second voice.
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(500), FlightControl(), now_ns=0) is None
    assert gate.check(FC, att(1), FlightControl(), now_ns=RELEARN_AFTER_NS) == "sequence"
    assert gate.intrusion is not None
    assert gate.intrusion.kind == "out_of_order"


def test_a_bad_first_command_does_not_lock_the_gate():
    gate = CommandGate()
    assert gate.check(FC, att(1, ROGUE), FlightControl(roll=math.nan)) == "non_finite"
    assert gate.runner_gids == {}
    assert gate.check(FC, None, FlightControl()) == "no_attachment"
    assert gate.check(FC, att(1), FlightControl()) is None
    assert gate.runner_gids == {FC: RUNNER}


@given(st.integers(-(2**62), 2**62), st.integers(-(2**62), 2**62))
def test_a_number_fits_only_the_window_above_the_last(last, seq):
    conflict = sequence_conflict(last, seq)
    assert (conflict is None) == (last < seq <= last + SEQUENCE_WINDOW)
    if conflict is not None:
        assert conflict == (
            "duplicate" if seq == last else "out_of_order" if seq < last else "jump"
        )


@given(st.lists(st.integers(1, SEQUENCE_WINDOW), min_size=1, max_size=40))
def test_a_runner_alone_losing_a_few_commands_is_never_an_intrusion(steps):
    gate = CommandGate(runner_gids={FC: RUNNER})
    seq = 0
    for step in steps:
        seq += step
        assert gate.check(FC, att(seq), FlightControl()) is None
    assert gate.intrusion is None
    assert gate.accepted == len(steps)
    # Another topic counts its own numbers.
    assert gate.check("/dji/gimbal_rotation", att(1), GimbalCommand()) is None


@pytest.mark.parametrize(
    ("forged", "kind"), [(0, "duplicate"), (-3, "out_of_order"), (SEQUENCE_WINDOW + 1, "jump")]
)
def test_a_conflict_is_an_intrusion_and_nothing_is_taken_from_the_runner_after_it(forged, kind):
    gimbal = "/dji/gimbal_rotation"
    gate = CommandGate(runner_gids={FC: RUNNER, gimbal: ROGUE})
    for seq in range(1, 11):
        assert gate.check(FC, att(seq), FlightControl()) is None
    assert gate.check(FC, att(10 + forged), FlightControl(), now_ns=7) == "sequence"
    intrusion = gate.intrusion
    assert intrusion is not None
    assert (intrusion.kind, intrusion.seq, intrusion.last_seq) == (kind, 10 + forged, 10)
    assert intrusion.at_ns == 7
    assert kind.replace("_", "-") in intrusion.describe()
    # The runner's next commands, on every topic, are refused; another GID stays publisher.
    assert gate.check(FC, att(11), FlightControl()) == "intrusion"
    assert gate.check(gimbal, att(1, ROGUE), GimbalCommand()) == "intrusion"
    assert gate.check(FC, att(12, ROGUE), FlightControl()) == "publisher"
    report = gate.report()
    assert report["commands_accepted"] == 10
    expected = dict.fromkeys(REASONS, 0) | {"sequence": 1, "intrusion": 2, "publisher": 1}
    assert report["commands_rejected"] == expected
    assert report["intrusion"]["kind"] == kind
    assert report["intrusion"]["gid"] == RUNNER.hex()


def test_a_far_future_number_is_refused_and_does_not_move_the_runners_count():
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(1), FlightControl()) is None
    assert gate.check(FC, att(2**62 + 1), FlightControl(vertical_throttle=4.0)) == "sequence"
    assert gate.intrusion is not None
    assert gate.intrusion.kind == "jump"
    for seq in range(2, 50):
        assert gate.check(FC, att(seq), FlightControl()) == "intrusion"
    # The runner's own numbers still followed its count: it was not locked out by it.
    assert gate.report()["commands_after_intrusion"] == {"in_sequence": 48, "out_of_sequence": 0}


def test_a_copy_refused_for_its_values_still_takes_the_number():
    # A copy with seq + 1 and an out-of-limits value: refused, but its number is the
    # GID's, so the runner's own next one is the duplicate that shows two voices.
    gate = CommandGate(runner_gids={FC: RUNNER})
    assert gate.check(FC, att(1), FlightControl()) is None
    assert gate.check(FC, att(2), FlightControl(roll=40.0)) == "limits"
    assert gate.check(FC, att(2), FlightControl()) == "sequence"
    assert gate.intrusion is not None
    assert gate.intrusion.kind in CONFLICTS
    assert gate.intrusion.kind == "duplicate"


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
    if rp == RollPitchMode.ANGLE:  # the total tilt of the two axes
        each = max(abs(roll), abs(pitch)) <= 30.0
        ok = each and math.cos(math.radians(roll)) * math.cos(math.radians(pitch)) >= math.cos(
            math.radians(30.0)
        )
    else:  # the speed over the ground, both axes together
        ok = math.hypot(roll, pitch) <= 15.0 * (1 + 1e-9)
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


@given(speed=st.floats(0.0, 40.0), heading=st.floats(0.0, 2 * math.pi))
def test_the_horizontal_limit_is_on_the_speed_over_the_ground_not_per_axis(speed, heading):
    roll, pitch = speed * math.cos(heading), speed * math.sin(heading)
    verdict = command_problem(FlightControl(roll=roll, pitch=pitch))
    assert (verdict is None) == (math.hypot(roll, pitch) <= 15.0 * (1 + 1e-9))


@given(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4))
def test_the_controllers_clipped_speed_always_passes(vx, vy):
    roll, pitch = clip_speed((vx, vy), HORIZONTAL_LIMIT_MPS)
    assert command_problem(FlightControl(roll=roll, pitch=pitch)) is None


def test_fifteen_on_each_axis_is_21_m_s_and_refused():
    assert command_problem(FlightControl(roll=15.0, pitch=15.0)) == "limits"
    assert command_problem(FlightControl(roll=15.0, pitch=0.0)) is None
    assert command_problem(FlightControl(roll=9.0, pitch=12.0)) is None  # exactly 15
    angle = RollPitchMode.ANGLE
    assert command_problem(FlightControl(roll=30.0, roll_pitch_mode=angle)) is None
    assert command_problem(FlightControl(roll=25.0, pitch=25.0, roll_pitch_mode=angle)) == "limits"
