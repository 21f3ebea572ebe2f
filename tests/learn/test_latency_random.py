"""Latency randomisation in training: the per-episode [pipeline] table (issue 32, item 5)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.cli import main
from hil.learn.config import (
    TrainConfig,
    TrainConfigError,
    config_to_dict,
    parse_train_config,
    refuse_unmodelled,
)
from hil.learn.latency_random import (
    LatencyRandomization,
    episode_pipeline,
    episode_scenario,
)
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
    refuse_unmodelled(config)  # nothing to refuse


def test_the_table_is_read_with_its_values_and_recorded() -> None:
    config = parse_train_config(TABLE)
    rand = config.latency_randomization
    assert rand == LatencyRandomization((50.0, 450.0), (0.6, 0.3, 0.1), 0.1, (4, 8, 15), 0.05)
    assert config_to_dict(config)["latency_randomization"]["processed_fps"] == [4, 8, 15]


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


def test_episodes_differ_and_the_scenario_carries_the_table() -> None:
    rand = LatencyRandomization((0.0, 400.0), processed_fps=(4, 8, 15))
    tables = {episode_pipeline(rand, 7, k) for k in range(20)}
    assert len(tables) == 20
    assert len({t.processed_fps for t in tables}) == 3
    linear = load_scenario("linear")
    assert episode_scenario(linear, None, 7, 0) is linear  # off: the very scenario
    flown = episode_scenario(linear, rand, 7, 3)
    assert flown.pipeline == episode_pipeline(rand, 7, 3)
    assert flown.uav == linear.uav
    assert flown.platform == linear.platform


def test_a_zero_jitter_gives_constants() -> None:
    params = episode_pipeline(LatencyRandomization((300.0, 300.0), jitter=0.0), 1, 0)
    assert [d.kind for d in params.latencies] == ["constant"] * 3
    assert sum(d.mean_ms for d in params.latencies) == pytest.approx(300.0)


def test_hil_train_refuses_the_table_until_the_env_models_pipeline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "lr.toml"
    config.write_text("[train]\ntotal_steps = 1000\n" + TABLE)
    out = tmp_path / "p.npz"
    assert main(["train", "--config", str(config), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "[latency_randomization]" in err
    assert "Traceback" not in err
    assert not out.exists()
    with pytest.raises(TrainConfigError):
        refuse_unmodelled(TrainConfig(latency_randomization=LatencyRandomization()))
