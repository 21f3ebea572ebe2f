"""Latency randomisation in training: the per-episode [pipeline] table (issue 32, item 5)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.cli import main
from hil.learn.config import (
    TrainConfigError,
    config_to_dict,
    parse_train_config,
)
from hil.learn.env import EnvConfig, LandingEnv
from hil.learn.env import episode_pipeline as env_pipeline
from hil.learn.latency_random import LatencyRandomization, episode_pipeline
from hil.policy.baseline import BaselinePolicy
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.pipeline_timing import LoopSchedule
from hil.sim.scenario import load_scenario

TABLE = """
[latency_randomization]
total_ms = [50, 450]
split = [0.6, 0.3, 0.1]
jitter = 0.1
processed_fps = [4, 8, 15]
frame_drop_max = 0.05
"""


def test_off_by_default_leaves_the_config_and_its_metadata_as_they_were() -> None:
    config = parse_train_config("[train]\nseed = 3\n")
    assert config.latency_randomization is None
    assert "latency_randomization" not in config_to_dict(config)
    assert set(config_to_dict(config)) == {"train", "env", "ppo", "network"}
    assert "latency_randomization" not in config_to_dict(config)["env"]
    assert config.env.latency_randomization is None


def test_the_table_is_read_with_its_values_and_recorded() -> None:
    config = parse_train_config(TABLE)
    rand = config.latency_randomization
    assert rand == LatencyRandomization((50.0, 450.0), (0.6, 0.3, 0.1), 0.1, (4, 8, 15), 0.05)
    assert config_to_dict(config)["latency_randomization"]["processed_fps"] == [4, 8, 15]
    assert config.env.latency_randomization is rand  # the environment flies it


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("total_ms = [400, 100]", "low <= high"),
        ("total_ms = [0, 5000]", "total_ms"),
        ("split = [0.5, 0.5, 0.5]", "summing to 1"),
        ("processed_fps = [0]", "processed_fps"),
        ("frame_drop_max = 0.9", "frame_drop_max"),
        ("nope = 1", "nope"),
    ],
)
def test_bad_values_name_the_key(body: str, needle: str) -> None:
    with pytest.raises(TrainConfigError) as info:
        parse_train_config(f"[latency_randomization]\n{body}\n", "t.toml")
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    episode=st.integers(0, 10**6),
    lo=st.floats(0, 1000),
    width=st.floats(0, 1000),
)
def test_each_episode_draws_within_the_ranges_from_the_seed_alone(
    seed: int, episode: int, lo: float, width: float
) -> None:
    rand = LatencyRandomization((lo, lo + width), (0.5, 0.3, 0.2), 0.2, (4, 15), 0.1)
    params = episode_pipeline(rand, seed, episode)
    assert params == episode_pipeline(rand, seed, episode)  # deterministic
    means = [d.mean_ms for d in params.latencies]
    total = sum(means)
    assert lo - 1e-6 <= total <= lo + width + 1e-6
    for share, mean in zip(rand.split, means, strict=True):
        assert mean == pytest.approx(share * total, abs=1e-9)
    assert params.processed_fps in (4, 15)
    assert 0.0 <= params.frame_drop_rate <= 0.1


def test_episodes_differ_and_the_env_draws_from_the_episode_seed() -> None:
    rand = LatencyRandomization((0.0, 400.0), processed_fps=(4, 8, 15))
    tables = {episode_pipeline(rand, 7, k) for k in range(20)}
    assert len(tables) == 20
    assert len({t.processed_fps for t in tables}) == 3
    linear = load_scenario("linear")
    config = EnvConfig(latency_randomization=rand)
    assert env_pipeline(config, linear, 7) == episode_pipeline(rand, 7, 0)
    assert env_pipeline(config, linear, 8) != env_pipeline(config, linear, 7)
    # Off: the fixed knobs, else the scenario's own.
    fixed = PipelineParams(process_latency_ms=LatencyDist(mean_ms=50.0))
    assert env_pipeline(EnvConfig(pipeline=fixed), linear, 7) is fixed
    assert env_pipeline(EnvConfig(), linear, 7) is linear.pipeline
    with pytest.raises(ValueError, match="fixed knobs or drawn ones"):
        EnvConfig(pipeline=fixed, latency_randomization=rand)


def test_a_zero_jitter_gives_constants() -> None:
    params = episode_pipeline(LatencyRandomization((300.0, 300.0), jitter=0.0), 1, 0)
    assert [d.kind for d in params.latencies] == ["constant"] * 3
    assert sum(d.mean_ms for d in params.latencies) == pytest.approx(300.0)


def _agent_times(env: LandingEnv, episode_seed: int) -> tuple[list[int], dict[str, object]]:
    """Stream times (ns) at which the agent is asked in one episode, baseline flown."""
    obs, info = env.reset(seed=1, options={"scenario": 0, "seed": episode_seed})
    times = [round(float(info["t_s"]) * 1e9)]
    done = False
    while not done:
        obs, _, terminated, truncated, info = env.step(
            BaselinePolicy().act(obs.tolist()).as_tuple()
        )
        done = terminated or truncated
        if not done:
            times.append(round(float(info["t_s"]) * 1e9))
    return times, info


def test_two_episodes_of_one_env_fly_their_own_drawn_latency() -> None:
    # All of the drawn total in processing, constant: each episode's decisions come
    # at least its drawn latency apart, at the instants of its own LoopSchedule (the
    # one hil land flies), and its commands act that late after the frame's capture.
    rand = LatencyRandomization((100.0, 600.0), (0.0, 1.0, 0.0), jitter=0.0)
    config = EnvConfig(scenarios=("linear",), latency_randomization=rand, episode_end="touchdown")
    env = LandingEnv(config)
    timeout = load_scenario("linear").timeout_ns
    drawn = []
    for episode_seed in (5, 6):
        times, _ = _agent_times(env, episode_seed)
        params = episode_pipeline(rand, episode_seed, 0)
        latency_ms = params.process_latency_ms.mean_ms
        drawn.append(latency_ms)
        schedule = LoopSchedule(params, episode_seed, timeout)
        decisions = [d for k in range(1000) if (d := schedule.decision(k)) is not None]
        decided = {d.decided_ns for d in decisions}
        assert len(times) > 5
        assert all(any(abs(t - d) <= 1 for d in decided) for t in times)
        gap = min(b - a for a, b in itertools.pairwise(times))
        assert gap >= latency_ms * 1e6 - 1
        assert all(d.act_ns - d.capture_ns >= latency_ms * 1e6 - 1 for d in decisions)
    assert abs(drawn[0] - drawn[1]) > 20.0  # two episodes, two latencies
    # One seed, one episode: the same flight again.
    assert _agent_times(LandingEnv(config), 5)[0] == _agent_times(env, 5)[0]


def test_hil_train_flies_the_randomisation_and_records_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from hil.policy.archive import read_archive

    config = tmp_path / "lr.toml"
    config.write_text(
        "[train]\ntotal_steps = 256\nn_envs = 2\n[ppo]\nn_steps = 64\nbatch_size = 64\n"
        'n_epochs = 1\n[env]\nscenarios = ["static"]\n' + TABLE
    )
    out = tmp_path / "p.npz"
    assert main(["train", "--config", str(config), "-o", str(out)]) == 0, capsys.readouterr().err
    _, (_, meta) = read_archive(out)
    assert meta["config"]["latency_randomization"]["total_ms"] == [50.0, 450.0]
    assert meta["config"]["latency_randomization"]["processed_fps"] == [4, 8, 15]
    assert "render_free_check" in meta


def test_env_pipeline_sets_fixed_knobs_and_bad_ones_name_the_key() -> None:
    config = parse_train_config("[env.pipeline]\nprocess_latency_ms = 50\nprocessed_fps = 6\n")
    assert config.env.pipeline == PipelineParams(
        process_latency_ms=LatencyDist(mean_ms=50.0), processed_fps=6
    )
    assert config_to_dict(config)["env"]["pipeline"]["process_latency_ms"] == 50.0
    for body, needle in [
        ("[env.pipeline]\nprocess_latency_ms = -1\n", "[env.pipeline] process_latency_ms"),
        ("[env.pipeline]\nprocessed_fps = 60\n", "[env.pipeline] processed_fps"),
        ("[env.pipeline]\nnope = 1\n", "[env.pipeline] nope"),
        ("[env]\npipeline = 3\n", "[env.pipeline]"),
        ("[env.pipeline]\nprocessed_fps = 6\n" + TABLE, "[latency_randomization]"),
    ]:
        with pytest.raises(TrainConfigError) as info:
            parse_train_config(body, "t.toml")
        assert needle in str(info.value), (body, str(info.value))
        assert "\n" not in str(info.value)
