from __future__ import annotations

import math

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from hil.core.command import (
    CoordinateSystem,
    FlightControl,
    RollPitchMode,
    VerticalMode,
    YawMode,
)
from hil.sim.uav import (
    GAINS_CACHE_MAX,
    GRAVITY_MPS2,
    UavParams,
    UavState,
    initial_uav_state,
    step_gains,
    step_uav,
    wrap_deg,
)

DT_NS = 10_000_000
PARAMS = UavParams()

yaws = st.floats(-180.0, 180.0, allow_nan=False)
speeds = st.floats(-3.0, 3.0, allow_nan=False)


def fly(
    state: UavState,
    command: FlightControl | None,
    seconds: float,
    wind: tuple[float, float] = (0.0, 0.0),
    params: UavParams = PARAMS,
) -> UavState:
    """Fly with a command refreshed every step (age 0)."""
    for _ in range(round(seconds * 100)):
        state = step_uav(state, command, 0, wind, params, DT_NS)
    return state


def start(yaw_deg: float = 0.0, z: float = 10.0) -> UavState:
    return initial_uav_state((0.0, 0.0, z), yaw_deg)


@settings(max_examples=30, deadline=None)
@given(yaw=yaws, speed=speeds)
def test_roll_is_the_forward_velocity_in_body_frame_at_any_yaw(yaw: float, speed: float) -> None:
    state = fly(start(yaw), FlightControl(roll=speed), 5.0)
    psi = math.radians(yaw)
    assert state.vx == pytest.approx(speed * math.cos(psi), abs=1e-3)
    assert state.vy == pytest.approx(speed * math.sin(psi), abs=1e-3)
    assert state.yaw_deg == pytest.approx(wrap_deg(yaw), abs=1e-9)


@settings(max_examples=30, deadline=None)
@given(yaw=yaws, speed=speeds)
def test_pitch_is_the_rightward_velocity_in_body_frame_at_any_yaw(yaw: float, speed: float) -> None:
    state = fly(start(yaw), FlightControl(pitch=speed), 5.0)
    psi = math.radians(yaw)
    # Right of the heading is (sin ψ, -cos ψ) in ENU.
    assert state.vx == pytest.approx(speed * math.sin(psi), abs=1e-3)
    assert state.vy == pytest.approx(-speed * math.cos(psi), abs=1e-3)


@settings(max_examples=20, deadline=None)
@given(yaw=yaws, north=speeds, east=speeds)
def test_ground_frame_roll_is_north_and_pitch_is_east_whatever_the_yaw(
    yaw: float, north: float, east: float
) -> None:
    cmd = FlightControl(roll=north, pitch=east, coordinate_system=CoordinateSystem.GROUND)
    state = fly(start(yaw), cmd, 5.0)
    assert state.vx == pytest.approx(east, abs=1e-3)
    assert state.vy == pytest.approx(north, abs=1e-3)


def test_velocity_commands_clamp_to_the_dji_limits() -> None:
    cmd = FlightControl(roll=40.0, pitch=-40.0, vertical_throttle=-9.0)
    state = fly(start(0.0, z=1000.0), cmd, 20.0)
    # 15 m/s over the ground, not 15 per axis (21 m/s): the gate's vector rule.
    assert math.hypot(state.vx, state.vy) == pytest.approx(15.0, abs=1e-3)
    assert state.vx == pytest.approx(15.0 / math.sqrt(2), abs=1e-3)
    assert state.vy == pytest.approx(15.0 / math.sqrt(2), abs=1e-3)  # pitch < 0 = left = +y
    assert state.vz == pytest.approx(-4.0, abs=1e-3)
    spinning = fly(start(0.0), FlightControl(yaw=-500.0), 2.0)
    assert spinning.yaw_rate_dps == pytest.approx(100.0, abs=1e-3)


def test_horizontal_acceleration_never_exceeds_its_limit_in_still_air() -> None:
    state = start(30.0)
    dt = DT_NS * 1e-9
    for cmd in (FlightControl(roll=15.0, pitch=15.0), FlightControl(roll=-15.0)):
        for _ in range(1500):
            new = step_uav(state, cmd, 0, (0.0, 0.0), PARAMS, DT_NS)
            accel = math.hypot(new.vx - state.vx, new.vy - state.vy) / dt
            assert accel <= PARAMS.horizontal_accel_mps2 + 1e-9
            state = new
        assert math.hypot(state.vx, state.vy) > 5.0
    assert math.hypot(state.vx, state.vy) == pytest.approx(15.0, abs=1e-2)


def test_vertical_acceleration_never_exceeds_its_limit() -> None:
    state = start(z=500.0)
    for throttle in (4.0, -4.0):
        for _ in range(300):
            new = step_uav(
                state, FlightControl(vertical_throttle=throttle), 0, (0, 0), PARAMS, DT_NS
            )
            assert abs(new.vz - state.vz) <= PARAMS.vertical_accel_mps2 * 0.01 + 1e-12
            state = new


def test_a_small_step_is_tracked_like_a_first_order_lag() -> None:
    # 1 m/s needs 1/0.35 = 2.9 m/s² at first, below the limit: plain lag.
    state = fly(start(), FlightControl(roll=1.0), PARAMS.horizontal_tau_s)
    assert state.vx == pytest.approx(1.0 - math.exp(-1.0), abs=0.02)


def test_the_command_is_followed_up_to_its_timeout_and_not_after() -> None:
    cmd = FlightControl(roll=2.0)
    moving = fly(start(), cmd, 3.0)
    timeout = PARAMS.command_timeout_ns
    at_limit = step_uav(moving, cmd, timeout, (0.0, 0.0), PARAMS, DT_NS)
    assert at_limit.command_fresh
    assert at_limit.vx == pytest.approx(2.0, abs=1e-3)
    stale = step_uav(moving, cmd, timeout + 1, (0.0, 0.0), PARAMS, DT_NS)
    assert not stale.command_fresh
    assert stale.vx < moving.vx


def test_the_aircraft_hovers_after_commands_stop() -> None:
    cmd = FlightControl(roll=2.0, yaw=30.0, vertical_throttle=1.0)
    state = fly(start(), cmd, 3.0)
    age = 0
    for _ in range(500):
        state = step_uav(state, cmd, age, (0.0, 0.0), PARAMS, DT_NS)
        age += DT_NS
    assert abs(state.vx) < 1e-3
    assert abs(state.vy) < 1e-3
    assert abs(state.vz) < 1e-3
    assert abs(state.yaw_rate_dps) < 1e-3


def test_no_command_at_all_means_hover() -> None:
    state = fly(start(45.0), None, 2.0)
    assert (state.x, state.y, state.z, state.yaw_deg) == (0.0, 0.0, 10.0, 45.0)
    assert not state.command_fresh


def test_a_positive_dji_yaw_rate_turns_right_which_decreases_our_ccw_yaw() -> None:
    state = fly(start(10.0), FlightControl(yaw=20.0), 2.0)
    assert state.yaw_rate_dps == pytest.approx(-20.0, abs=1e-3)
    assert state.yaw_deg < 10.0 - 30.0


def test_yaw_angle_mode_turns_to_a_dji_heading_clockwise_from_north() -> None:
    for heading, ccw_yaw in ((0.0, 90.0), (90.0, 0.0), (180.0, -90.0), (-135.0, -135.0)):
        cmd = FlightControl(yaw=heading, yaw_mode=YawMode.ANGLE)
        state = fly(start(20.0), cmd, 8.0)
        assert wrap_deg(state.yaw_deg - ccw_yaw) == pytest.approx(0.0, abs=0.05)


def test_vertical_position_mode_climbs_to_the_target_altitude() -> None:
    cmd = FlightControl(vertical_throttle=14.0, vertical_mode=VerticalMode.POSITION)
    state = fly(start(z=10.0), cmd, 15.0)
    assert state.z == pytest.approx(14.0, abs=0.02)


def test_the_land_flag_descends_to_touchdown_and_latches() -> None:
    land = FlightControl(roll=0.0, land=True)
    state = step_uav(start(z=0.6), land, 0, (0.0, 0.0), PARAMS, DT_NS)
    assert state.landing
    age = DT_NS
    for _ in range(1000):  # commands stop: the landing goes on
        state = step_uav(state, land, age, (0.0, 0.0), PARAMS, DT_NS)
        age += DT_NS
        if state.touched_down:
            break
    assert state.touched_down
    assert state.z == 0.0
    assert (state.vx, state.vy, state.vz, state.yaw_rate_dps) == (0.0, 0.0, 0.0, 0.0)
    again = step_uav(state, FlightControl(vertical_throttle=3.0), 0, (5.0, 5.0), PARAMS, DT_NS)
    assert again is state


def test_the_land_flag_keeps_the_horizontal_command() -> None:
    state = fly(start(z=5.0), FlightControl(roll=1.0, vertical_throttle=2.0, land=True), 4.0)
    assert state.vx == pytest.approx(1.0, abs=1e-3)
    assert state.vz == pytest.approx(-PARAMS.landing_speed_mps, abs=1e-3)


@settings(max_examples=30, deadline=None)
@given(
    throttle=st.floats(-10.0, 0.0, allow_nan=False),
    z0=st.floats(0.01, 3.0),
    dt_ms=st.integers(1, 50),
)
def test_z_never_goes_below_zero(throttle: float, z0: float, dt_ms: int) -> None:
    state = start(z=z0)
    for _ in range(400):
        state = step_uav(
            state, FlightControl(vertical_throttle=throttle), 0, (0, 0), PARAMS, dt_ms * 1_000_000
        )
        assert state.z >= 0.0


def test_a_steady_4_mps_wind_leaves_a_few_tenths_of_drift() -> None:
    state = fly(start(), FlightControl(), 10.0, wind=(4.0, 0.0))
    assert 0.2 < state.vx < 0.5
    assert state.vx == pytest.approx(
        PARAMS.wind_coupling_per_s * PARAMS.horizontal_tau_s * 4, rel=0.02
    )
    assert abs(state.vy) < 1e-9


def test_angle_mode_tilts_accelerate_as_dji_documents() -> None:
    tilt = 10.0
    body = RollPitchMode.ANGLE
    cases = [
        # (command, coordinate system, expected direction (east, north)) at yaw 90 (north)
        (FlightControl(pitch=tilt, roll_pitch_mode=body), (0.0, -1.0)),  # nose up: back
        (FlightControl(roll=tilt, roll_pitch_mode=body), (1.0, 0.0)),  # right of north: east
        (
            FlightControl(
                pitch=tilt, roll_pitch_mode=body, coordinate_system=CoordinateSystem.GROUND
            ),
            (0.0, -1.0),  # south
        ),
        (
            FlightControl(
                roll=tilt, roll_pitch_mode=body, coordinate_system=CoordinateSystem.GROUND
            ),
            (1.0, 0.0),  # east
        ),
    ]
    for cmd, (ex, ey) in cases:
        state = fly(start(90.0), cmd, 1.0)
        speed = math.hypot(state.vx, state.vy)
        assert speed > 1.0
        assert state.vx / speed == pytest.approx(ex, abs=1e-6)
        assert state.vy / speed == pytest.approx(ey, abs=1e-6)


def test_angle_mode_reaches_the_drag_limited_speed_and_clamps_the_tilt() -> None:
    cmd = FlightControl(roll=80.0, roll_pitch_mode=RollPitchMode.ANGLE)
    state = fly(start(0.0), cmd, 30.0)
    terminal = GRAVITY_MPS2 * math.tan(math.radians(30.0)) / PARAMS.angle_drag_per_s
    assert -state.vy == pytest.approx(terminal, rel=1e-3)


def test_a_nan_in_a_command_counts_as_zero() -> None:
    state = fly(start(), FlightControl(roll=math.nan, pitch=1.0, yaw=math.nan), 3.0)
    assert all(math.isfinite(v) for v in (state.x, state.y, state.vx, state.vy, state.yaw_deg))
    assert state.vy == pytest.approx(-1.0, abs=1e-2)


def test_the_timeout_is_kept_in_integer_nanoseconds() -> None:
    assert UavParams(command_timeout_s=0.2).command_timeout_ns == 200_000_000
    with pytest.raises(ValueError, match="horizontal_tau_s"):
        UavParams(horizontal_tau_s=0.0)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.integers(1, 50_000_000), min_size=1, max_size=2 * GAINS_CACHE_MAX))
def test_the_gains_cache_stays_bounded_and_never_changes_a_gain(lengths):
    # A live bridge steps to each command's arrival: a new length almost every time.
    params, fresh = UavParams(), UavParams()
    for dt_ns in lengths:
        got = step_gains(params, dt_ns)
        assert len(params._gains) <= GAINS_CACHE_MAX
        fresh._gains.clear()
        assert got == step_gains(fresh, dt_ns)


axis_speeds = st.floats(allow_nan=True, allow_infinity=True) | st.floats(-30.0, 30.0)


@given(roll=axis_speeds, pitch=axis_speeds)
@example(roll=1.2711610061536462e308, pitch=1.2711610061536464e308)  # the norm overflows
def test_the_simulator_keeps_a_command_the_gate_takes_and_limits_the_vector_it_refuses(
    roll: float, pitch: float
) -> None:
    """One rule for both (`hil.core.command.horizontal_within`): a pair the bridge's
    gate takes flies as given, bit for bit (so no digest moves); any other is scaled
    down to 15 m/s over the ground, its direction kept (after a non-finite axis is
    read as the simulator reads it: NaN 0, an infinite axis clamped to the limit)."""
    from hil.bus.command_gate import _horizontal_ok
    from hil.sim.uav import reduce_command

    reduced = reduce_command(FlightControl(roll=roll, pitch=pitch), PARAMS)
    limit = PARAMS.horizontal_limit_mps
    assert math.hypot(reduced.a, reduced.b) <= limit * (1 + 1e-9)
    if (
        math.isfinite(roll)
        and math.isfinite(pitch)
        and _horizontal_ok(FlightControl(roll=roll, pitch=pitch))
    ):
        assert (reduced.a, reduced.b) == (roll, pitch)
    elif math.isfinite(roll) and math.isfinite(pitch):
        assert math.hypot(reduced.a, reduced.b) == pytest.approx(limit)
        assert math.atan2(reduced.b, reduced.a) == pytest.approx(math.atan2(pitch, roll))
