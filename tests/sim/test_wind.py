from __future__ import annotations

import math
import statistics

import numpy as np
import pytest

from hil.sim.wind import GUST_GRID_NS, WindParams, WindState, initial_wind_state, step_wind


def blow(
    params: WindParams, seconds: float, seed: int = 0, dt_ns: int = GUST_GRID_NS
) -> list[WindState]:
    rng = np.random.default_rng(seed)
    state = initial_wind_state(params, rng)
    states = [state]
    for _ in range(round(seconds * 1e9 / dt_ns)):
        state = step_wind(state, params, dt_ns, rng)
        states.append(state)
    return states


def test_without_gusts_the_wind_is_its_mean() -> None:
    states = blow(WindParams(mean_mps=(2.0, -1.0)), 10.0)
    assert all(s.velocity == (2.0, -1.0) for s in states)


def test_the_wind_mean_and_gust_std_are_right_over_a_long_run() -> None:
    params = WindParams(mean_mps=(3.0, -1.0), gust_mps=1.0, gust_tau_s=3.0)
    states = blow(params, 3000.0, seed=3)
    xs = [s.x for s in states]
    ys = [s.y for s in states]
    assert statistics.fmean(xs) == pytest.approx(3.0, abs=0.15)
    assert statistics.fmean(ys) == pytest.approx(-1.0, abs=0.15)
    assert statistics.pstdev(xs) == pytest.approx(1.0, rel=0.12)
    assert statistics.pstdev(ys) == pytest.approx(1.0, rel=0.12)


def test_gusts_are_correlated_over_their_time_constant() -> None:
    params = WindParams(gust_mps=1.0, gust_tau_s=2.0)
    xs = np.array([s.x for s in blow(params, 3000.0, seed=5)])
    lag = 20  # 2 s at 100 ms
    rho = float(np.corrcoef(xs[:-lag], xs[lag:])[0, 1])
    assert rho == pytest.approx(math.exp(-1.0), abs=0.08)


def test_the_wind_is_the_same_for_a_seed_and_different_across_seeds() -> None:
    params = WindParams(gust_mps=1.0)
    assert blow(params, 5.0, seed=1)[-1] == blow(params, 5.0, seed=1)[-1]
    assert blow(params, 5.0, seed=1)[-1].velocity != blow(params, 5.0, seed=2)[-1].velocity


def test_the_wind_does_not_depend_on_the_step_sizes() -> None:
    params = WindParams(mean_mps=(1.0, 1.0), gust_mps=0.8)
    regular = blow(params, 7.0, seed=4, dt_ns=10_000_000)[-1]
    coarse = blow(params, 7.0, seed=4, dt_ns=350_000_000)[-1]
    rng = np.random.default_rng(4)
    one = step_wind(initial_wind_state(params, rng), params, 7_000_000_000, rng)
    assert regular == coarse == one


def test_bad_wind_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="gust_mps"):
        WindParams(gust_mps=-1.0)
    with pytest.raises(ValueError, match="gust_tau_s"):
        WindParams(gust_tau_s=0.0)
