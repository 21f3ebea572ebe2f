"""The training config: defaults, overrides and one-line errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.learn.config import TrainConfigError, config_to_dict, load_train_config, parse_train_config


def test_defaults_are_the_papers_network() -> None:
    config = load_train_config(None)
    assert config.network.hidden == (128, 128)
    assert config.env.observation == "paper"
    assert config.env.reward == "paper"
    assert len(config.env.scenarios) == 7


def test_committed_configs_parse() -> None:
    for path in sorted(Path("fixtures").rglob("*.toml")):
        if path.parent.name in ("train", "policy") and "[train]" in path.read_text():
            config = load_train_config(path)
            assert config.total_steps > 0


def test_overrides_and_round_trip_to_dict() -> None:
    text = """
[train]
seed = 4
n_envs = 4
[env]
scenarios = ["static"]
observation = "extended"
[ppo]
n_steps = 64
batch_size = 128
[network]
hidden = [64, 32]
"""
    config = parse_train_config(text)
    assert config.seed == 4
    assert config.env.scenarios == ("static",)
    assert config.env.observation == "extended"
    assert config.network.hidden == (64, 32)
    plain = config_to_dict(config)
    assert plain["network"]["hidden"] == [64, 32]
    assert plain["train"]["seed"] == 4


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[trian]\nseed = 1", "unknown table [trian]"),
        ("[train]\nsede = 1", "unknown key 'sede'"),
        ("[train]\nseed = -1", "[train] seed"),
        ("[train]\nn_envs = 1.5", "[train] n_envs"),
        ("[ppo]\ngamma = 1.5", "[ppo] gamma"),
        ("[ppo]\nlearning_rate = 0", "[ppo] learning_rate"),
        ("[env]\nobservation = 'pixels'", "[env] observation"),
        ("[env]\nscenarios = []", "[env] scenarios"),
        ("[network]\nhidden = [0]", "[network] hidden"),
        ("[ppo]\nbatch_size = 100000", "batch_size"),
        ("[train\n", "valid TOML"),
        ("train = 3", "[train]"),
    ],
)
def test_bad_configs_are_one_line_errors(text: str, needle: str) -> None:
    with pytest.raises(TrainConfigError) as info:
        parse_train_config(text, "cfg.toml")
    message = str(info.value)
    assert "\n" not in message
    assert "cfg.toml" in message
    assert needle in message, message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TrainConfigError, match="no such file"):
        load_train_config(tmp_path / "nope.toml")
