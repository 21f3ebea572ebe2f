"""The shipped PPO policy: present, loadable by name, small, consistent, and it lands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hil.core.command import Action
from hil.land import run_landing
from hil.policy.branch_words import LEGACY_WORDS, Relabelled, meanings_of, relabel, value_table
from hil.policy.network import MlpPolicy
from hil.policy.onnx_policy import OnnxPolicy
from hil.policy.onnx_sidecar import read_sidecar
from hil.policy.quantized import QuantizedPolicy
from hil.policy.registry import SHIPPED_DIR, load_policy
from hil.sim.scenario import load_scenario


def relabel_legacy(action: Action) -> Action:
    return relabel(action, value_table(meanings_of(LEGACY_WORDS)))


def meta(name: str) -> dict[str, object]:
    return json.loads(str(np.load(SHIPPED_DIR / name)["meta"]))


def test_the_shipped_files_and_their_commands() -> None:
    assert (SHIPPED_DIR / "ppo-int8.npz").stat().st_size <= 7 * 1024
    readme = (SHIPPED_DIR / "README.md").read_text()
    for name in ("ppo.npz", "ppo-int8.npz"):
        command = meta(name)["command"]
        assert isinstance(command, str)
        assert command in readme, command
    assert meta("ppo.npz")["command"] == (
        "hil train --config fixtures/policy/train.toml -o fixtures/policy/ppo.npz"
    )
    assert Path(SHIPPED_DIR / "ppo.png").read_bytes()[:4] == b"\x89PNG"


def test_the_names_load_the_right_kinds() -> None:
    small, full = load_policy("ppo"), load_policy("ppo-float")
    # Trained when hil numbered yaw and side 1 left: version-1 files, read with
    # that numbering (their ONNX export says it in its sidecar).
    legacy = meanings_of(LEGACY_WORDS)
    assert isinstance(small, Relabelled)
    assert isinstance(full, Relabelled)
    assert small.meanings == full.meanings == legacy
    assert isinstance(small.policy, QuantizedPolicy)
    assert isinstance(full.policy, MlpPolicy)
    assert read_sidecar(SHIPPED_DIR / "ppo.onnx")[0].meanings == legacy
    full = full.policy
    assert [w.shape for w in full.params.weights] == [(3, 128), (128, 128), (128, 12)]
    onnx = load_policy(str(SHIPPED_DIR / "ppo.onnx"))
    assert isinstance(onnx, OnnxPolicy)
    rng = np.random.default_rng(0)
    obs = rng.uniform([-0.2, 0.05, 0.1], [0.2, 0.4, 1.2], (300, 3)).astype(np.float32)
    logits = full.logits(obs).reshape(-1, 4, 3)
    top = np.sort(logits, axis=2)
    clear = (top[:, :, 2] - top[:, :, 1] > 1e-3).all(axis=1)
    same_onnx = [onnx.act(o.tolist()) == relabel_legacy(full.act(o.tolist())) for o in obs[clear]]
    assert all(same_onnx)
    # The int8 policy agrees with its teacher on most of the observation box
    # (measured by hil compress: 99.3-99.9% per branch on uniform samples).
    agree = np.mean([small.policy.act(o.tolist()) == full.act(o.tolist()) for o in obs])
    assert agree > 0.9


def test_the_compressed_policy_lands_inside_the_target() -> None:
    result = run_landing(load_scenario("linear"), 1, load_policy("ppo"))
    assert result.landed
    assert result.inside_target, result
    assert result.policy == "ppo-int8"
