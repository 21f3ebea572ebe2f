"""The ``path`` motion: a given (t, x, y) track, a cubic Hermite curve in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.sim.platform import (
    PlatformParams,
    PlatformState,
    initial_platform_state,
    step_platform,
)

coords = st.floats(-50.0, 50.0, allow_nan=False)


@st.composite
def paths(draw: st.DrawFn) -> tuple[tuple[float, float, float], ...]:
    n = draw(st.integers(2, 8))
    gaps = draw(st.lists(st.floats(0.05, 5.0), min_size=n, max_size=n))
    t0 = draw(st.floats(0.0, 3.0))
    times = np.cumsum([t0, *gaps[1:]])
    return tuple((float(t), draw(coords), draw(coords)) for t in times)


def params_of(path: tuple[tuple[float, float, float], ...]) -> PlatformParams:
    return PlatformParams(motion="path", path_m=path, heading_deg=12.0)


def at(params: PlatformParams, t_s: float) -> PlatformState:
    rng = np.random.default_rng(0)
    return step_platform(initial_platform_state(params), params, round(t_s * 1e9), rng)


@given(paths(), st.lists(st.integers(1, 400_000_000), min_size=1, max_size=30))
def test_the_pose_at_a_time_does_not_depend_on_the_steps(path, steps) -> None:
    params = params_of(path)
    rng = np.random.default_rng(0)
    state = initial_platform_state(params)
    for dt in steps:
        state = step_platform(state, params, dt, rng)
    direct = step_platform(initial_platform_state(params), params, sum(steps), rng)
    assert state == direct


@given(paths())
def test_the_path_passes_through_its_points(path) -> None:
    params = params_of(path)
    for t, x, y in path:
        state = step_platform(
            initial_platform_state(params), params, round(t * 1e9), np.random.default_rng(0)
        )
        # The point's own time, to the nanosecond the clock rounds it to.
        slack = 1e-9 * (1.0 + math.hypot(state.vx, state.vy)) + 1e-9 * max(abs(x), abs(y))
        assert state.x == pytest.approx(x, abs=slack + 1e-9)
        assert state.y == pytest.approx(y, abs=slack + 1e-9)


@given(paths(), st.floats(0.01, 0.99), st.data())
def test_speed_and_heading_are_the_derivative_of_the_position(path, frac, data) -> None:
    params = params_of(path)
    i = data.draw(st.integers(0, len(path) - 2))
    t = path[i][0] + frac * (path[i + 1][0] - path[i][0])
    h = 1e-4 * (path[i + 1][0] - path[i][0])
    a, b, s = at(params, t - h), at(params, t + h), at(params, t)
    vx, vy = (b.x - a.x) / (2 * h), (b.y - a.y) / (2 * h)
    scale = 1.0 + max(abs(v) for p in path for v in p[1:]) / (path[i + 1][0] - path[i][0])
    assert s.vx == pytest.approx(vx, abs=1e-3 * scale)
    assert s.vy == pytest.approx(vy, abs=1e-3 * scale)
    assert s.speed_mps == pytest.approx(math.hypot(s.vx, s.vy))
    if s.speed_mps > 1e-2:
        heading = math.degrees(math.atan2(s.vy, s.vx))
        assert math.isclose(math.cos(math.radians(s.heading_deg - heading)), 1.0, abs_tol=1e-9)


def test_outside_the_track_it_goes_straight_on_at_the_end_velocity() -> None:
    params = params_of(((1.0, 0.0, 0.0), (2.0, 1.0, 0.0), (3.0, 1.0, 2.0)))
    end = at(params, 3.0)
    later = at(params, 13.0)
    assert (later.vx, later.vy) == pytest.approx((end.vx, end.vy))
    assert (later.x, later.y) == pytest.approx((end.x + 10 * end.vx, end.y + 10 * end.vy))
    start = at(params, 1.0)
    before = at(params, 0.0)  # the platform's pose at time 0, before the first point
    assert (before.x, before.y) == pytest.approx((start.x - start.vx, start.y - start.vy))
    assert initial_platform_state(params) == before


def test_a_still_path_keeps_a_heading() -> None:
    params = params_of(((0.0, 1.0, 1.0), (5.0, 1.0, 1.0)))
    state = at(params, 2.0)
    assert (state.x, state.y, state.speed_mps) == (1.0, 1.0, 0.0)
    assert state.heading_deg == 12.0


@pytest.mark.parametrize(
    ("path", "words"),
    [
        (((0.0, 0.0, 0.0),), "at least 2"),
        (((0.0, 0.0, 0.0), (0.0, 1.0, 1.0)), "strictly increasing"),
        (((1.0, 0.0, 0.0), (0.5, 1.0, 1.0)), "strictly increasing"),
        (((0.0, 0.0, 0.0), (1.0, math.nan, 1.0)), "not finite"),
    ],
)
def test_a_bad_path_is_refused(path, words) -> None:
    with pytest.raises(ValueError, match=words):
        params_of(path)
