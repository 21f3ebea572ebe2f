"""The wind estimate on the simulator's own world, flown without rendering (fast)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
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
from hil.resim.wind import (
    GUST_FLOOR_MPS,
    CommandSample,
    StateSample,
    estimate_wind,
    stamp_jitter_s,
)
from hil.sim.scenario import Scenario, UavStart
from hil.sim.wind import WindParams
from hil.sim.world import World

PERIOD_NS = 125_000_000


def fly(
    wind: WindParams, seconds: float, seed: int = 3, limit: float = 0.4, swing: float = 0.0
) -> tuple[World, list, list, list]:
    """Random BODY velocity commands at 8 Hz; states sampled 33 ms before each tick.

    Commands are uniform in [-limit, limit] m/s per axis (so that the loop stays
    unsaturated, every interval counts and the realised wind over the flight is the
    fair truth), plus ``swing`` m/s forward, alternating in sign.
    """
    scenario = Scenario(
        name="wind",
        uav=UavStart(start_m=(0.0, 0.0, 10.0), start_jitter_m=0.0, yaw_jitter_deg=0.0),
        wind=wind,
        seed=seed,
    )
    world = World(scenario, camera_fps=30)
    rng = np.random.default_rng(seed)
    states, commands, winds = [], [], []
    for k in range(1, round(seconds * 1e9 / PERIOD_NS)):
        capture = k * PERIOD_NS - 33_333_333
        world.advance_to(capture)
        u = world.state.uav
        states.append(StateSample(capture, u.vx, u.vy, u.yaw_deg))
        winds.append(world.state.wind.velocity)
        world.advance_to(k * PERIOD_NS)
        fwd, right = rng.uniform(-limit, limit, 2)
        fwd += swing * (-1) ** k
        world.set_flight_command(
            FlightControl(
                roll=float(fwd),
                pitch=float(right),
                yaw=0.0,
                vertical_throttle=0.0,
                roll_pitch_mode=RollPitchMode.VELOCITY,
                yaw_mode=YawMode.ANGULAR_VELOCITY,
                vertical_mode=VerticalMode.VELOCITY,
                coordinate_system=CoordinateSystem.BODY,
            )
        )
        commands.append(CommandSample(k * PERIOD_NS, float(fwd), float(right)))
    return world, states, commands, winds


def test_a_steady_wind_is_recovered_and_has_no_gusts() -> None:
    # Measured: (-1.9964, 1.4973) m/s, scatter 3.6e-4 m/s (the model's misfit).
    _, states, commands, _ = fly(WindParams(mean_mps=(-2.0, 1.5)), 20.0)
    est = estimate_wind(states, commands)
    assert est is not None
    assert est.mean_mps == pytest.approx((-2.0, 1.5), abs=0.01)
    assert est.gust_mps == 0.0
    assert est.intervals > 100


def test_gusts_give_the_realised_mean_and_scatter() -> None:
    # Measured over seeds 1-4: the mean within 0.6 cm/s of the realised one, the
    # scatter within 1 % of the realised gusts' std (0.72-0.93 m/s of a 1 m/s process).
    _, states, commands, winds = fly(WindParams(mean_mps=(1.0, 0.0), gust_mps=1.0), 30.0)
    est = estimate_wind(states, commands)
    assert est is not None
    realised = np.asarray(winds)
    mean = realised.mean(axis=0)
    assert est.mean_mps == pytest.approx(tuple(mean), abs=0.02)
    assert est.skipped == {}
    scatter = math.sqrt(float(np.mean((realised - mean) ** 2)))
    assert est.gust_mps == pytest.approx(scatter, rel=0.1)
    assert 0.5 < est.gust_tau_s < 20.0


def test_saturated_intervals_are_left_out() -> None:
    # Forward commands swinging by 4 m/s each tick: the acceleration limit clips the
    # loop in every interval, and the linear model would read the clipping as wind.
    _, states, commands, _ = fly(WindParams(mean_mps=(1.0, 1.0)), 10.0, swing=2.0)
    assert estimate_wind(states, commands) is None
    _, states, commands, _ = fly(WindParams(mean_mps=(1.0, 1.0)), 10.0)
    est = estimate_wind(states, commands)
    assert est is not None
    assert est.skipped.get("saturated", 0) == 0


def test_a_nan_command_is_read_as_the_simulator_reads_it_hover() -> None:
    # The simulator counts a NaN roll or pitch as 0 (hil.sim.uav); so must the model,
    # or a broken setpoint reads as 15 m/s and every interval as saturated.
    _, states, commands, _ = fly(WindParams(mean_mps=(1.0, -0.5)), 6.0, limit=0.0)
    assert all(c.roll == 0.0 and c.pitch == 0.0 for c in commands)
    broken = [dataclasses.replace(c, roll=math.nan, pitch=math.nan) for c in commands]
    est = estimate_wind(states, broken)
    assert est is not None
    assert est == estimate_wind(states, commands)
    assert est.mean_mps == pytest.approx((1.0, -0.5), abs=0.01)


# --- the noise floor: the log's own stamp jitter -----------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    period_ms=st.floats(5.0, 200.0),
    jitter_ms=st.floats(0.0, 5.0),
    rate=st.floats(0.97, 1.03),
    seed=st.integers(0, 2**16),
)
# CI's case: a double step (a dropped sample) under 1.8 mean periods was taken for one.
@example(period_ms=5.0, jitter_ms=1.0, rate=1.0, seed=3448)
def test_the_stamp_jitter_is_read_from_the_stamps_alone(period_ms, jitter_ms, rate, seed):
    # A regular stream (at any rate, a few samples dropped) stamped a latency after
    # each instant, uniform in [0, jitter]: its std is jitter / sqrt(12).
    jitter_ms = min(jitter_ms, period_ms / 5)
    rng = np.random.default_rng(seed)
    k = np.arange(400)
    k = k[rng.random(400) > 0.03]
    stamps = (k * period_ms * rate + rng.uniform(0.0, jitter_ms, len(k))) * 1e6
    got = stamp_jitter_s(stamps.astype(np.int64).tolist()) * 1e3
    assert got == pytest.approx(jitter_ms / math.sqrt(12), rel=0.2, abs=0.002)


def _jittered(samples, rng, jitter_ns):
    """The same samples, each stamped a uniform latency later (its value unchanged)."""
    out = []
    for s in samples:
        out.append(dataclasses.replace(s, t_ns=s.t_ns + int(rng.uniform(0, jitter_ns))))
    return out


def test_stamp_jitter_is_a_noise_floor_not_gusts() -> None:
    # Still air, the states and the commands stamped 0-8 ms late (std 2.3 ms): read as
    # gusts without the floor (the test could fail), none with it. Measured: scatter
    # 0.138 m/s over 158 intervals, floor 0.134 m/s (stamp jitter read: 2.42 ms).
    _, states, commands, _ = fly(WindParams(), 20.0, swing=0.3)
    rng = np.random.default_rng(5)
    states, commands = _jittered(states, rng, 8e6), _jittered(commands, rng, 8e6)
    blind = estimate_wind(states, commands)
    assert blind is not None
    assert blind.gust_mps > GUST_FLOOR_MPS
    sigma_s = stamp_jitter_s([s.t_ns for s in states])
    sigma_c = stamp_jitter_s([c.t_ns for c in commands])
    assert sigma_s == pytest.approx(8e-3 / math.sqrt(12), rel=0.2)
    est = estimate_wind(states, commands, state_jitter_s=sigma_s, command_jitter_s=sigma_c)
    assert est is not None
    assert est.scatter_mps == blind.scatter_mps
    assert est.noise_mps > 0.0
    assert est.gust_mps == 0.0
    assert math.hypot(*est.mean_mps) < 0.05


def test_real_gusts_stand_above_the_floor() -> None:
    # 1 m/s gusts with the same jitter: the floor takes its share, the gusts remain.
    # Measured: scatter 0.925, floor 0.096, gusts 0.920 m/s (realised: 0.927).
    _, states, commands, winds = fly(WindParams(mean_mps=(1.0, 0.0), gust_mps=1.0), 30.0)
    rng = np.random.default_rng(5)
    states, commands = _jittered(states, rng, 8e6), _jittered(commands, rng, 8e6)
    est = estimate_wind(
        states,
        commands,
        state_jitter_s=stamp_jitter_s([s.t_ns for s in states]),
        command_jitter_s=stamp_jitter_s([c.t_ns for c in commands]),
    )
    assert est is not None
    realised = np.asarray(winds)
    scatter = math.sqrt(float(np.mean((realised - realised.mean(axis=0)) ** 2)))
    assert est.gust_mps == pytest.approx(scatter, rel=0.15)


def test_exact_stamps_have_no_floor() -> None:
    # hil's own logs (stream time): the estimate is the one without jitter, unchanged.
    _, states, commands, _ = fly(WindParams(mean_mps=(-2.0, 1.5)), 10.0)
    est = estimate_wind(states, commands)
    assert est is not None
    assert est.noise_mps == 0.0
    assert est == estimate_wind(states, commands, state_jitter_s=0.0, command_jitter_s=0.0)
