"""The render-free training environment: Gymnasium's checker, determinism, semantics."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from hil.core.controller import Phase
from hil.learn.env import EnvConfig, LandingEnv, reward_inputs
from hil.policy.baseline import BaselinePolicy

SIMPLE = "fixtures/train/simple.toml"


def run_episode(
    env: LandingEnv, seed: int, act: object, options: dict[str, int] | None = None
) -> tuple[float, dict[str, object], int]:
    obs, info = env.reset(seed=seed, options=options)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(act(obs))  # type: ignore[operator]
        total += reward
        steps += 1
        done = terminated or truncated
    return total, info, steps


def baseline_act(obs: np.ndarray) -> tuple[int, int, int, int]:
    return BaselinePolicy().act(obs.tolist()).as_tuple()


def test_passes_gymnasium_env_checker() -> None:
    check_env(LandingEnv(EnvConfig(scenarios=(SIMPLE,))), skip_render_check=True)


def test_extended_observation_space_and_checker() -> None:
    env = LandingEnv(EnvConfig(scenarios=(SIMPLE,), observation="extended"))
    assert env.observation_space.shape == (17,)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    # The previous-action one-hot: all zero before the first action, one 1 per branch after.
    assert obs[5:].sum() == 0.0
    obs, *_ = env.step(np.array([0, 2, 1, 0]))
    onehot = obs[5:].reshape(4, 3)
    assert onehot.sum() == 4.0
    assert list(onehot.argmax(axis=1)) == [0, 2, 1, 0]


def test_same_seed_same_episode_and_other_seed_differs() -> None:
    env = LandingEnv(EnvConfig(scenarios=(SIMPLE, "linear")))
    rng_actions = np.random.default_rng(5).integers(0, 3, (400, 4))

    def fixed(i: list[int]) -> object:
        def act(_obs: np.ndarray) -> np.ndarray:
            i[0] += 1
            return rng_actions[i[0] % 400]

        return act

    a = run_episode(env, 11, fixed([0]))
    b = run_episode(env, 11, fixed([0]))
    c = run_episode(env, 12, fixed([0]))
    assert a == b
    assert c != a


def test_baseline_lands_in_the_env_as_in_hil_land() -> None:
    env = LandingEnv(EnvConfig(scenarios=("static", "linear"), episode_end="touchdown"))
    for index in (0, 1):
        total, info, steps = run_episode(env, 0, baseline_act, {"scenario": index, "seed": 1})
        assert info["landed"], info
        assert info["inside_target"], info
        assert info["entered_target"], info
        assert total > 0.0  # the +15 of entering the target outweighs the rest
        assert 20 < steps < 400
        assert env.controller_phase() == Phase.LANDING


def test_training_episodes_end_at_the_handover() -> None:
    env = LandingEnv(EnvConfig(scenarios=("static",)))
    total, info, _ = run_episode(env, 0, baseline_act, {"seed": 1})
    assert not info["landed"]
    assert info["entered_target"], info
    assert info["handover_offset_m"] < 0.3
    assert env.controller_phase() == Phase.FINAL_PAUSE
    assert total > 0.0


def test_random_policy_scores_far_below_baseline() -> None:
    env = LandingEnv(EnvConfig(scenarios=(SIMPLE,)))
    rng = np.random.default_rng(0)
    rand = [run_episode(env, s, lambda _o: rng.integers(0, 3, 4), {"seed": s})[0] for s in range(4)]
    base = [run_episode(env, s, baseline_act, {"seed": s})[0] for s in range(4)]
    assert np.mean(base) > np.mean(rand) + 20.0


def test_timeout_truncates() -> None:
    env = LandingEnv(EnvConfig(scenarios=(SIMPLE,)))
    # Always climbing never lands: the scenario's 25 s timeout ends the episode.
    total, info, _ = run_episode(env, 0, lambda _o: (0, 1, 0, 0))
    assert not info["landed"]
    assert info["t_s"] == pytest.approx(25.0, abs=0.2)
    assert total < 0.0


def test_latency_delays_the_box() -> None:
    # With a latency the observation lags: on a moving platform the two differ.
    fresh = LandingEnv(EnvConfig(scenarios=("linear",)))
    late = LandingEnv(EnvConfig(scenarios=("linear",), latency_s=0.3))
    a, _ = fresh.reset(seed=0, options={"seed": 3})
    b, _ = late.reset(seed=0, options={"seed": 3})
    for _ in range(20):
        a, *_ = fresh.step(np.array([0, 0, 0, 0]))
        b, *_ = late.step(np.array([0, 0, 0, 0]))
    assert not np.allclose(a, b)


def test_reward_inputs_follow_the_true_state() -> None:
    env = LandingEnv(EnvConfig(scenarios=("static",)))
    env.reset(seed=0, options={"seed": 0})
    assert env._world is not None
    inputs = reward_inputs(env._world.state)
    assert 3.5 < inputs.horizontal_m < 6.5  # starts 5 m behind, 1 m jitter
    assert inputs.height_m == pytest.approx(6.0, abs=0.3)
    assert not inputs.over_target
    assert not inputs.touched_down


def test_bad_config_values() -> None:
    with pytest.raises(ValueError, match="observation"):
        EnvConfig(observation="pixels")
    with pytest.raises(ValueError, match="latency"):
        EnvConfig(latency_s=-1.0)


def test_the_env_flies_the_controllers_feed_forward_when_asked() -> None:
    # The same controller as hil land: the flag reaches it and changes the flight
    # on a 1.5 m/s platform (without it the baseline still lands there: the final
    # stage's limit is relative to the platform).
    runs = []
    for ff in (False, True):
        config = EnvConfig(scenarios=("chase-line",), episode_end="touchdown", feed_forward=ff)
        runs.append(run_episode(LandingEnv(config), 0, baseline_act, {"seed": 1}))
    assert runs[0][1]["inside_target"], runs[0][1]
    assert runs[0][2] != runs[1][2]


def _decision_times(config: EnvConfig, seed: int) -> tuple[list[int], dict[str, object]]:
    """Stream times (ns) at which the agent is asked in one touchdown episode."""
    env = LandingEnv(config)
    obs, info = env.reset(seed=1, options={"scenario": 0, "seed": seed})
    times = [round(float(info["t_s"]) * 1e9)]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(baseline_act(obs))
        done = terminated or truncated
        if not done:
            times.append(round(float(info["t_s"]) * 1e9))
    return times, info


def test_the_env_flies_the_pipeline_knobs_as_hil_land_schedules_them() -> None:
    # Issue 32: the agent is asked at the decided instants of the run's LoopSchedule,
    # the one hil land and lockstep hil up take their decisions from.
    from hil.sim.pipeline_params import LatencyDist, PipelineParams
    from hil.sim.pipeline_timing import LoopSchedule
    from hil.sim.scenario import load_scenario

    knobs = PipelineParams(process_latency_ms=LatencyDist(mean_ms=300.0))
    config = EnvConfig(scenarios=("linear",), pipeline=knobs, episode_end="touchdown")
    times, end = _decision_times(config, 5)
    schedule = LoopSchedule(knobs, 5, load_scenario("linear").timeout_ns)
    decided = {d.decided_ns for k in range(1000) if (d := schedule.decision(k)) is not None}
    assert len(times) > 10
    assert all(any(abs(t - d) <= 1 for d in decided) for t in times)
    # A 300 ms pipeline decides at most every 300 ms (about 3 FPS, not 8).
    assert min(b - a for a, b in itertools.pairwise(times)) >= 300_000_000 - 1
    assert end["landed"]
    # Two runs are one run; without the knobs the agent is asked every 125 ms.
    assert _decision_times(config, 5)[0] == times
    plain, _ = _decision_times(EnvConfig(scenarios=("linear",), episode_end="touchdown"), 5)
    assert all(t % 125_000_000 <= 1 or t % 125_000_000 >= 124_999_999 for t in plain)
    assert plain != times
