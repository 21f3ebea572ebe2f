"""PPO training: the CI smoke run must learn, be deterministic, and write its outputs."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.learn.config import load_train_config
from hil.learn.env import LandingEnv
from hil.learn.train import CURVE_FIELDS, train
from hil.policy.network import MlpParams, greedy_branches, mlp_logits
from hil.policy.policyfile import read_policy_file

from ..json_contract import check_documented

SMOKE = "fixtures/train/smoke.toml"


def mean_return(config_env: object, act: object, episodes: int = 12) -> float:
    env = LandingEnv(config_env)  # type: ignore[arg-type]
    totals = []
    for ep in range(episodes):
        obs, _ = env.reset(seed=ep, options={"seed": 500 + ep})
        total, done = 0.0, False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(act(obs))  # type: ignore[operator]
            total += reward
            done = terminated or truncated
        totals.append(total)
    return float(np.mean(totals))


@pytest.fixture(scope="module")
def smoke() -> tuple[object, MlpParams]:
    config = load_train_config(SMOKE)
    return config, train(config).params


def test_a_few_updates_beat_a_random_policy_by_a_clear_margin(
    smoke: tuple[object, MlpParams],
) -> None:
    config, params = smoke
    rng = np.random.default_rng(0)
    trained = mean_return(
        config.env, lambda o: greedy_branches(mlp_logits(params, o.reshape(1, -1)))[0]
    )  # type: ignore[attr-defined]
    random = mean_return(config.env, lambda _o: rng.integers(0, 3, 4))  # type: ignore[attr-defined]
    # Measured: about -4 against -48; a broken learner stays near the random score.
    assert trained > random + 25.0, (trained, random)


@pytest.fixture(scope="module")
def short(smoke: tuple[object, MlpParams]) -> tuple[object, MlpParams]:
    """The smoke config cut to 2048 steps (``hil train --steps 2048``), and its network."""
    from dataclasses import replace

    config = replace(smoke[0], total_steps=2048)  # type: ignore[type-var]
    return config, train(config).params  # type: ignore[arg-type]


def test_training_is_deterministic_for_a_seed(
    smoke: tuple[object, MlpParams], short: tuple[object, MlpParams]
) -> None:
    from dataclasses import replace

    _, params = smoke
    config, a = short
    b = train(config).params  # type: ignore[arg-type]
    for x, y in zip(a.weights, b.weights, strict=True):
        assert np.array_equal(x, y)
    other = train(replace(config, seed=config.seed + 1)).params  # type: ignore[attr-defined]
    assert not np.array_equal(other.weights[0], a.weights[0])
    # And the network is the paper's shape.
    assert [w.shape for w in params.weights] == [(3, 128), (128, 128), (128, 12)]


def test_hil_train_writes_policy_curve_and_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], short: tuple[object, MlpParams]
) -> None:
    out = tmp_path / "p.npz"
    code = main(
        ["train", "--config", SMOKE, "--steps", "2048", "-o", str(out), "--no-eval", "--json"]
    )
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    check_documented(summary)
    assert summary["timesteps"] == 2048
    # The file is the network `train` makes for the same config and seed: the same
    # choices on every observation.
    policy = read_policy_file(out)
    observations = np.random.default_rng(0).uniform(-1.0, 1.0, (200, 3))
    expected = greedy_branches(mlp_logits(short[1], observations))
    got = [policy.act(obs.tolist()).as_tuple() for obs in observations]
    assert got == [tuple(int(b) for b in row) for row in expected]
    rows = list(csv.DictReader(out.with_suffix(".csv").open()))
    assert rows
    assert list(rows[0]) == list(CURVE_FIELDS)
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta_cmd = json.loads(str(np.load(out)["meta"]))["command"]
    assert "train" in meta_cmd
    assert "--steps 2048" in meta_cmd


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["-o", "x.pt"], ".npz"),
        (["--config", "nope.toml", "-o", "{tmp}/a.npz"], "no such file"),
        (["--steps", "0", "-o", "{tmp}/a.npz"], "--steps"),
        (["-o", "{tmp}/nodir/a.npz"], "no such directory"),
    ],
)
def test_hil_train_bad_input_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], needle: str
) -> None:
    argv = ["train", *[a.replace("{tmp}", str(tmp_path)) for a in args]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert needle in err
    assert "Traceback" not in err


def test_observation_normalisation_is_folded_into_the_first_layer() -> None:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from hil.learn.env import EnvConfig
    from hil.learn.train import extract_params

    venv = VecNormalize(
        DummyVecEnv([lambda: LandingEnv(EnvConfig(scenarios=("fixtures/train/simple.toml",)))]),
        clip_obs=1e9,
    )
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64,
        batch_size=64,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs={"net_arch": [32, 32], "activation_fn": torch.nn.SiLU},
    )
    model.learn(128)
    rms = venv.obs_rms
    params = extract_params(model, "paper", rms.mean, rms.var, venv.epsilon)
    raw = np.random.default_rng(0).uniform([-0.2, 0.05, 0.1], [0.2, 0.4, 1.0], (200, 3))
    normalised = venv.normalize_obs(raw.astype(np.float32))
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(normalised, dtype=torch.float32))
        expected = torch.cat([d.logits for d in dist.distribution], dim=1).numpy()
    got = mlp_logits(params, raw.astype(np.float32))
    # Logits match up to an additive constant per branch (SB3 normalises its logits).
    diff = (got - expected).reshape(-1, 4, 3)
    np.testing.assert_allclose(diff - diff.mean(axis=2, keepdims=True), 0.0, atol=1e-4)
    assert (greedy_branches(got) == greedy_branches(expected)).all()
