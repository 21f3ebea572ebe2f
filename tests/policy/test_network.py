"""The numpy policy network and the float policy file."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hil.core.command import Action
from hil.policy.archive import write_archive
from hil.policy.errors import PolicyFileError
from hil.policy.network import (
    MlpParams,
    MlpPolicy,
    branch_log_probs,
    greedy_branches,
    mlp_logits,
)
from hil.policy.policyfile import read_policy_file, write_float_policy
from hil.policy.registry import load_policy


def random_params(seed: int = 0, k: int = 3, hidden: tuple[int, ...] = (128, 128)) -> MlpParams:
    rng = np.random.default_rng(seed)
    sizes = (k, *hidden, 12)
    ws = tuple(
        rng.normal(0, 1 / np.sqrt(a), (a, b)).astype(np.float32)
        for a, b in itertools.pairwise(sizes)
    )
    bs = tuple(rng.normal(0, 0.1, b).astype(np.float32) for b in sizes[1:])
    return MlpParams(ws, bs, "paper" if k == 3 else "extended")


obs3 = arrays(np.float32, (5, 3), elements=st.floats(-3, 3, width=32))


@given(obs3)
@settings(max_examples=40, deadline=None)
def test_numpy_forward_matches_torch(obs: np.ndarray) -> None:
    params = random_params(1)
    net = torch.nn.Sequential(
        torch.nn.Linear(3, 128),
        torch.nn.SiLU(),
        torch.nn.Linear(128, 128),
        torch.nn.SiLU(),
        torch.nn.Linear(128, 12),
    )
    with torch.no_grad():
        for layer, w, b in zip(
            [net[0], net[2], net[4]], params.weights, params.biases, strict=False
        ):
            layer.weight.copy_(torch.from_numpy(w.T.copy()))
            layer.bias.copy_(torch.from_numpy(b))
        expected = net(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(mlp_logits(params, obs), expected, rtol=1e-4, atol=1e-5)


@given(arrays(np.float32, (4, 12), elements=st.floats(-20, 20, width=32)))
def test_branch_log_probs_normalise_per_branch(logits: np.ndarray) -> None:
    lp = branch_log_probs(logits)
    np.testing.assert_allclose(np.exp(lp).reshape(4, 4, 3).sum(axis=2), 1.0, rtol=1e-5)
    top2 = np.sort(logits.reshape(4, 4, 3), axis=2)[:, :, 1:]
    if (top2[:, :, 1] - top2[:, :, 0] > 1e-3).all():  # no near-tie: the same arg-max
        assert (greedy_branches(lp) == greedy_branches(logits)).all()


def test_masks_forbid_choices() -> None:
    logits = np.zeros((1, 12), np.float32)
    logits[0, 0] = 5.0  # yaw prefers "none"
    masks = np.ones((1, 12), np.float32)
    masks[0, 0] = 0.0
    lp = branch_log_probs(logits, masks)
    assert lp[0, 0] < -1e6
    assert greedy_branches(lp)[0, 0] != 0


def test_policy_acts_greedily_and_round_trips_a_file(tmp_path: Path) -> None:
    params = random_params(2)
    path = tmp_path / "p.npz"
    write_float_policy(path, params, {"name": "mine", "command": "test"})
    policy = read_policy_file(path)
    assert policy.name == "mine"
    assert policy.observation_kind == "paper"
    rng = np.random.default_rng(0)
    original = MlpPolicy(params)
    for _ in range(50):
        obs = rng.uniform(-1, 1, 3).tolist()
        assert policy.act(obs) == original.act(obs)
        assert isinstance(policy.act(obs), Action)
    assert load_policy(str(path)).act([0.1, 0.2, 0.3]) == original.act([0.1, 0.2, 0.3])
    # A modifier after a path disables a branch.
    assert load_policy(f"{path}:no-yaw").act([0.1, 0.2, 0.3]).yaw == 0


def test_params_reject_wrong_shapes() -> None:
    p = random_params()
    with pytest.raises(ValueError, match="layer 1"):
        MlpParams((p.weights[0], p.weights[0], p.weights[2]), p.biases)
    with pytest.raises(ValueError, match="observation"):
        MlpParams(p.weights, p.biases, "pixels")


def _bad_files(tmp_path: Path) -> list[tuple[Path, str]]:
    p = random_params()
    out: list[tuple[Path, str]] = []
    text = tmp_path / "text.npz"
    text.write_text("not a policy")
    out.append((text, "unreadable"))
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(3))
    out.append((plain, "format"))
    shapes = tmp_path / "shapes.npz"
    write_archive(
        shapes,
        "float",
        {"observation": "paper"},
        {"w0": p.weights[1], "b0": p.biases[1], "w1": p.weights[2], "b1": p.biases[2]},
    )
    out.append((shapes, "w0"))
    dtype = tmp_path / "dtype.npz"
    write_archive(
        dtype,
        "float",
        {"observation": "paper"},
        {"w0": p.weights[0].astype(np.float64), "b0": p.biases[0]},
    )
    out.append((dtype, "float32"))
    kind = tmp_path / "kind.npz"
    write_archive(kind, "int4", {"observation": "paper"}, {})
    out.append((kind, "kind"))
    obs = tmp_path / "obs.npz"
    write_archive(obs, "float", {"observation": "pixels"}, {})
    out.append((obs, "observation"))
    nan = tmp_path / "nan.npz"
    w = p.weights[2].copy()
    w[0, 0] = np.nan
    write_float_policy(nan, MlpParams((p.weights[0], p.weights[1], w), p.biases))
    out.append((nan, "finite"))
    out.append((tmp_path / "missing.npz", "no such file"))
    for name, version in (
        ("vtext", np.array("x")),
        ("vnan", np.array(np.nan)),
        ("v9", np.array(9)),
    ):
        path = tmp_path / f"{name}.npz"
        header = {"format": np.array("hil-policy"), "kind": np.array("float")}
        np.savez(path, version=version, meta=np.array('{"observation": "paper"}'), **header)
        out.append((path, "version: expected 1 or 2"))
    listed = tmp_path / "listed.npz"
    write_archive(listed, "float", {"observation": ["paper"]}, {})
    out.append((listed, "meta.observation"))
    for name, branches in (
        ("b-word", {"yaw": ["none", "up", "left"]}),
        ("b-branch", {"roll": ["none", "right", "left"]}),
        ("b-type", {"side": "right"}),
        ("b-table", ["yaw"]),
    ):
        path = tmp_path / f"{name}.npz"
        write_float_policy(path, p, {"branches": branches})
        out.append((path, "meta.branches: expected per branch"))
    return out


def _write_version(path: Path, params: MlpParams, version: int, meta: dict[str, object]) -> None:
    """A float policy file with the given header version (hil 0.1 wrote version 1)."""
    write_float_policy(path, params, meta)
    with np.load(path) as npz:
        arrays = {name: npz[name] for name in npz.files}
    arrays["version"] = np.array(version)
    np.savez_compressed(path, **arrays)


def test_version_1_files_number_yaw_and_side_1_left(tmp_path: Path) -> None:
    params = random_params(5)
    raw = MlpPolicy(params)
    old, new, said = tmp_path / "v1.npz", tmp_path / "v2.npz", tmp_path / "said.npz"
    _write_version(old, params, 1, {})
    write_float_policy(new, params)
    legacy = {"yaw": ["none", "left", "right"], "side": ["none", "left", "right"]}
    write_float_policy(said, params, {"branches": legacy})
    swap = {0: 0, 1: 2, 2: 1}
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(200):
        obs = rng.uniform(-1, 1, 3).tolist()
        a = raw.act(obs)
        mirrored = Action(swap[a.yaw], a.altitude, a.forward, swap[a.side])
        assert read_policy_file(new).act(obs) == a
        assert read_policy_file(old).act(obs) == mirrored
        assert read_policy_file(said).act(obs) == mirrored
        seen.add((a.yaw, a.side))
    assert len(seen) > 3  # the swap was exercised on both branches
    # A version-1 file that states its numbering is read as it says.
    stated = tmp_path / "v1-stated.npz"
    _write_version(stated, params, 1, {"branches": {}})
    assert read_policy_file(stated).act([0.1, 0.2, 0.3]) == raw.act([0.1, 0.2, 0.3])


def test_bad_policy_files_are_one_line_errors(tmp_path: Path) -> None:
    for path, needle in _bad_files(tmp_path):
        with pytest.raises(PolicyFileError) as info:
            read_policy_file(path)
        message = str(info.value)
        assert "\n" not in message
        assert str(path) in message
        assert needle in message, message
