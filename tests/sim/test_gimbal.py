from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.command import GimbalCommand, GimbalMode
from hil.sim.gimbal import (
    GimbalParams,
    GimbalState,
    apply_gimbal_command,
    initial_gimbal_state,
    step_gimbal,
)

DT_NS = 10_000_000
PARAMS = GimbalParams()


def run(state: GimbalState, seconds: float) -> GimbalState:
    for _ in range(round(seconds * 100)):
        state = step_gimbal(state, PARAMS, DT_NS)
    return state


@settings(max_examples=50, deadline=None)
@given(target=st.floats(-400.0, 400.0, allow_nan=False))
def test_an_absolute_target_is_clamped_to_straight_down_and_level(target: float) -> None:
    state = apply_gimbal_command(
        initial_gimbal_state(-45.0), GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, target), PARAMS
    )
    assert -90.0 <= state.target_pitch_deg <= 0.0
    final = run(state, 2.0)
    assert final.pitch_deg == pytest.approx(min(0.0, max(-90.0, target)))


def test_the_initial_pitch_is_clamped() -> None:
    assert initial_gimbal_state(10.0).pitch_deg == 0.0
    assert initial_gimbal_state(-100.0).pitch_deg == -90.0


def test_the_pitch_moves_at_no_more_than_the_rate_limit() -> None:
    state = apply_gimbal_command(
        initial_gimbal_state(0.0), GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -90.0), PARAMS
    )
    for _ in range(100):
        new = step_gimbal(state, PARAMS, DT_NS)
        assert abs(new.pitch_deg - state.pitch_deg) <= PARAMS.rate_limit_dps * 0.01 + 1e-12
        state = new
    assert state.pitch_deg == -90.0
    # 90 degrees at 120 deg/s takes 0.75 s.
    half = run(
        apply_gimbal_command(
            initial_gimbal_state(0.0), GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -90.0), PARAMS
        ),
        0.5,
    )
    assert half.pitch_deg == pytest.approx(-60.0)


def test_a_relative_command_adds_to_the_current_target() -> None:
    state = initial_gimbal_state(-30.0)
    state = apply_gimbal_command(state, GimbalCommand(GimbalMode.RELATIVE_ANGLE, -10.0), PARAMS)
    state = apply_gimbal_command(state, GimbalCommand(GimbalMode.RELATIVE_ANGLE, -10.0), PARAMS)
    assert state.target_pitch_deg == -50.0
    assert state.pitch_deg == -30.0
    assert run(state, 1.0).pitch_deg == -50.0
    state = apply_gimbal_command(state, GimbalCommand(GimbalMode.RELATIVE_ANGLE, -100.0), PARAMS)
    assert state.target_pitch_deg == -90.0


def test_a_speed_command_turns_for_its_duration_then_holds() -> None:
    state = apply_gimbal_command(
        initial_gimbal_state(-10.0), GimbalCommand(GimbalMode.SPEED, -20.0), PARAMS
    )
    state = run(state, 0.25)
    assert state.pitch_deg == pytest.approx(-15.0)
    state = run(state, 1.0)
    assert state.pitch_deg == pytest.approx(-10.0 - 20.0 * PARAMS.speed_duration_s)
    assert state.speed_left_ns == 0
    assert state.target_pitch_deg == state.pitch_deg


def test_a_speed_command_is_limited_by_the_rate_and_the_range() -> None:
    state = apply_gimbal_command(
        initial_gimbal_state(-45.0), GimbalCommand(GimbalMode.SPEED, 1000.0), PARAMS
    )
    assert state.speed_dps == PARAMS.rate_limit_dps
    assert run(state, 0.1).pitch_deg == pytest.approx(-33.0)
    assert run(state, 1.0).pitch_deg == 0.0


def test_a_new_command_replaces_a_running_speed_command() -> None:
    state = apply_gimbal_command(
        initial_gimbal_state(-45.0), GimbalCommand(GimbalMode.SPEED, 30.0), PARAMS
    )
    state = run(state, 0.1)
    state = apply_gimbal_command(state, GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -80.0), PARAMS)
    assert state.speed_left_ns == 0
    assert run(state, 1.0).pitch_deg == -80.0


def test_a_non_finite_command_is_ignored() -> None:
    state = initial_gimbal_state(-45.0)
    cmd = GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, float("nan"))
    assert apply_gimbal_command(state, cmd, PARAMS) is state
