from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.sim.platform import (
    PLATFORM_SIZE_M,
    TARGET_SIZE_M,
    WALK_GRID_NS,
    WALK_SPEED_RANGE,
    PlatformMotion,
    PlatformParams,
    PlatformState,
    initial_platform_state,
    step_platform,
)

DT_NS = 10_000_000


def drive(
    params: PlatformParams, seconds: float, seed: int = 0, dt_ns: int = DT_NS
) -> list[PlatformState]:
    rng = np.random.default_rng(seed)
    state = initial_platform_state(params)
    states = [state]
    for _ in range(round(seconds * 1e9 / dt_ns)):
        state = step_platform(state, params, dt_ns, rng)
        states.append(state)
    return states


def test_the_platform_and_target_sizes_are_exported() -> None:
    assert PLATFORM_SIZE_M == 1.0
    assert TARGET_SIZE_M == 0.6


def test_a_static_platform_stays_at_the_origin() -> None:
    final = drive(PlatformParams(motion="static", heading_deg=30.0), 5.0)[-1]
    assert (final.x, final.y, final.speed_mps) == (0.0, 0.0, 0.0)
    assert final.heading_deg == 30.0


@settings(max_examples=30, deadline=None)
@given(
    heading=st.floats(-180.0, 180.0),
    speed=st.floats(0.0, 3.0),
    t_ms=st.integers(0, 100_000),
)
def test_linear_displacement_is_speed_times_time_along_the_heading(
    heading: float, speed: float, t_ms: int
) -> None:
    params = PlatformParams(motion="linear", speed_mps=speed, heading_deg=heading)
    state = step_platform(
        initial_platform_state(params), params, t_ms * 1_000_000, np.random.default_rng(0)
    )
    d = speed * t_ms / 1000.0
    assert state.x == pytest.approx(d * math.cos(math.radians(heading)), abs=1e-9)
    assert state.y == pytest.approx(d * math.sin(math.radians(heading)), abs=1e-9)
    assert math.hypot(state.vx, state.vy) == pytest.approx(speed)


@settings(max_examples=20, deadline=None)
@given(heading=st.floats(-180.0, 180.0), radius=st.floats(0.5, 20.0), speed=st.floats(0.1, 2.0))
def test_a_circle_starts_at_the_origin_turns_left_and_stays_on_its_radius(
    heading: float, radius: float, speed: float
) -> None:
    params = PlatformParams(motion="circle", speed_mps=speed, heading_deg=heading, radius_m=radius)
    h = math.radians(heading)
    cx, cy = -radius * math.sin(h), radius * math.cos(h)  # centre on the left
    states = drive(params, 20.0)
    assert (states[0].x, states[0].y) == (0.0, 0.0)
    for state in states[::50]:
        assert math.hypot(state.x - cx, state.y - cy) == pytest.approx(radius, abs=1e-9)
        assert state.turn_rate_dps == pytest.approx(math.degrees(speed / radius))
    turned = math.degrees(speed / radius * 0.01)
    assert (states[1].heading_deg - states[0].heading_deg) % 360.0 == pytest.approx(turned)


def test_waypoints_are_visited_in_order_then_the_platform_loops_to_its_start() -> None:
    points = [(4.0, 0.0), (4.0, 3.0), (-2.0, 3.0)]
    params = PlatformParams(motion="waypoints", speed_mps=1.0, waypoints_m=tuple(points))
    states = drive(params, 40.0)
    loop = [(0.0, 0.0), *points, (0.0, 0.0)]
    first_visit: list[int] = []
    for px, py in loop[1:]:
        t = next(
            s.t_ns
            for s in states
            if s.t_ns > (first_visit[-1] if first_visit else 0)
            and math.hypot(s.x - px, s.y - py) < 0.006
        )
        first_visit.append(t)
    assert first_visit == sorted(first_visit)
    # Leg lengths 4, 3, 6 and sqrt(13) m at 1 m/s.
    assert [t / 1e9 for t in first_visit] == pytest.approx(
        [4.0, 7.0, 13.0, 13.0 + math.sqrt(13)], abs=0.01
    )
    legs = [s.leg for s in states if s.lap == 0]
    assert legs == sorted(legs)
    assert states[-1].lap == 2
    assert max(math.hypot(s.vx, s.vy) for s in states) == pytest.approx(1.0)


@given(
    dwell=st.floats(0.5, 5.0),
    speed=st.floats(0.2, 2.0),
    t=st.floats(0.0, 60.0),
)
def test_a_platform_with_stops_dwells_at_each_point_and_turns_on_the_spot(dwell, speed, t):
    points = ((3.0, 0.0), (3.0, 3.0), (6.0, 3.0))
    params = PlatformParams(motion="waypoints", speed_mps=speed, waypoints_m=points, dwell_s=dwell)
    loop = [(0.0, 0.0), *points, (0.0, 0.0)]
    lengths = [math.dist(a, b) for a, b in itertools.pairwise(loop)]
    lap = sum(lengths) / speed + dwell * len(lengths)
    t_ns = max(1, int(t * 1e9))
    s = (t_ns / 1e9) % lap
    rng = np.random.default_rng(0)
    state = step_platform(initial_platform_state(params), params, t_ns, rng)
    for i, length in enumerate(lengths):
        if s < length / speed:  # driving leg i at full speed
            assert state.speed_mps == speed
            assert state.leg == i
            break
        s -= length / speed
        if s < dwell:  # standing at the leg's end, turning towards the next leg
            assert state.speed_mps == 0.0
            assert (state.vx, state.vy) == (0.0, 0.0)
            assert math.hypot(state.x - loop[i + 1][0], state.y - loop[i + 1][1]) < 1e-9
            assert abs(state.turn_rate_dps) <= 180.0 / dwell + 1e-9
            break
        s -= dwell
    assert state.lap == int((t_ns / 1e9) // lap)


def test_a_dwell_of_zero_is_the_old_waypoint_motion_bit_for_bit() -> None:
    points = ((4.0, 0.0), (4.0, 3.0))
    plain = PlatformParams(motion="waypoints", speed_mps=0.7, waypoints_m=points)
    zero = PlatformParams(motion="waypoints", speed_mps=0.7, waypoints_m=points, dwell_s=0.0)
    assert drive(plain, 30.0) == drive(zero, 30.0)
    with pytest.raises(ValueError, match="dwell_s"):
        PlatformParams(motion="waypoints", waypoints_m=points, dwell_s=-1.0)


def walk_params(speed: float = 0.4, turn: float = 20.0) -> PlatformParams:
    return PlatformParams(
        motion="random_walk", speed_mps=speed, heading_deg=10.0, turn_rate_dps=turn
    )


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_random_walk_is_the_same_for_a_seed_and_different_across_seeds(seed: int) -> None:
    params = walk_params()
    a = drive(params, 5.0, seed)[-1]
    b = drive(params, 5.0, seed)[-1]
    c = drive(params, 5.0, seed + 1)[-1]
    assert a == b
    assert (a.x, a.y) != (c.x, c.y)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), speed=st.floats(0.1, 2.0), turn=st.floats(1.0, 60.0))
def test_a_random_walk_keeps_its_speed_and_turn_rate_within_bounds(
    seed: int, speed: float, turn: float
) -> None:
    params = walk_params(speed, turn)
    states = drive(params, 20.0, seed, dt_ns=WALK_GRID_NS // 4)
    lo, hi = WALK_SPEED_RANGE
    for prev, state in itertools.pairwise(states):
        assert lo * speed - 1e-12 <= state.speed_mps <= hi * speed + 1e-12
        assert abs(state.turn_rate_dps) <= turn + 1e-12
        turned = (state.heading_deg - prev.heading_deg + 180.0) % 360.0 - 180.0
        assert abs(turned) <= turn * 0.025 + 1e-9
        moved = math.hypot(state.x - prev.x, state.y - prev.y)
        assert moved <= hi * speed * 0.025 + 1e-12


def test_a_random_walk_path_does_not_depend_on_the_step_sizes() -> None:
    params = walk_params()
    regular = drive(params, 10.0, seed=7)[-1]
    rng = np.random.default_rng(7)
    sizes = np.random.default_rng(99)  # irregular steps, from 1 ns to 300 ms
    state = initial_platform_state(params)
    while state.t_ns < 10_000_000_000:
        dt = min(int(sizes.integers(1, 300_000_000)), 10_000_000_000 - state.t_ns)
        state = step_platform(state, params, dt, rng)
    one_step = step_platform(
        initial_platform_state(params), params, 10_000_000_000, np.random.default_rng(7)
    )
    assert state == regular
    assert one_step == regular


@pytest.mark.parametrize("motion", ["static", "linear", "circle", "waypoints"])
def test_deterministic_motions_do_not_depend_on_the_step_sizes(motion: PlatformMotion) -> None:
    params = PlatformParams(
        motion=motion, speed_mps=0.7, heading_deg=25.0, waypoints_m=((3.0, 1.0),)
    )
    stepped = drive(params, 12.0, dt_ns=7_000_000)
    final = stepped[-1]
    direct = step_platform(
        initial_platform_state(params), params, final.t_ns, np.random.default_rng(0)
    )
    assert direct == final


def test_bad_platform_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="motion"):
        PlatformParams(motion="zigzag")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="waypoints_m"):
        PlatformParams(motion="waypoints")
    with pytest.raises(ValueError, match="radius_m"):
        PlatformParams(radius_m=0.0)
