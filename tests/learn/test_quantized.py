"""The int8 policy (hil.policy.quantized): integer inference, file format, bad files."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.core.command import Action
from hil.policy.archive import write_archive
from hil.policy.errors import PolicyFileError
from hil.policy.int_kernels import swish_codes, swish_exponent
from hil.policy.network import OBSERVATION_KINDS, MlpParams, greedy_branches, mlp_logits
from hil.policy.policyfile import read_policy_file, write_float_policy
from hil.policy.protocol import Policy
from hil.policy.q15_table import SIGMOID_Q15
from hil.policy.quantized import (
    QuantizedLayer,
    QuantizedParams,
    QuantizedPolicy,
    drop_dead_units,
    quantize_mlp,
)
from hil.policy.quantized_file import archive_arrays, write_quantized_policy
from hil.policy.registry import load_policy

from .teacher import baseline_teacher, teacher_observations

# --- a pure-Python reference of the integer definition --------------------------------


def _ref_input(x: float, s: float) -> int:
    if math.isnan(x):
        return 0
    v = x / s
    if v >= 32767:
        return 32767
    if v <= -32767:
        return -32767
    return round(v)  # half to even, as np.rint


def _ref_swish(p: int, m: int) -> int:
    k = m - 3
    seg = (p >> k) + 128
    if seg < 0:
        sigma = SIGMOID_Q15[0]
    elif seg > 255:
        sigma = SIGMOID_Q15[256]
    else:
        lo, hi = SIGMOID_Q15[seg], SIGMOID_Q15[seg + 1]
        frac = p - ((p >> k) << k)
        half = (1 << (k - 1)) if k > 0 else 0
        sigma = lo + (((hi - lo) * frac + half) >> k)
    return (p * sigma + (1 << 14)) >> 15


def reference_logits(params: QuantizedParams, observation) -> list[int]:
    """Python ints only: no numpy arithmetic, no float after the input codes."""
    a = [
        _ref_input(float(x), float(s)) for x, s in zip(observation, params.input_scale, strict=True)
    ]
    y: list[int] = []
    for layer in params.layers:
        w = layer.weight.tolist()
        y = []
        for c in range(layer.out_size):
            acc = sum(a[j] * w[j][c] for j in range(len(a))) + int(layer.bias[c])
            n = int(layer.shift[c])
            y.append((acc * int(layer.multiplier[c]) + (1 << (n - 1))) >> n)
        if layer.swish is not None:
            a = [_ref_swish(min(max(v, -32768), 32767), layer.swish) for v in y]
    return y


def _random_params(rng: np.random.Generator, kind: str, hidden: list[int]) -> QuantizedParams:
    """Random integers within the bounds QuantizedParams accepts."""
    widths = [OBSERVATION_KINDS[kind], *hidden, 12]
    layers = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(widths)):
        last = i == len(widths) - 2
        keep = rng.random((n_in, n_out)) < rng.uniform(0.1, 1.0)
        weight = (rng.integers(-127, 128, (n_in, n_out)) * keep).astype(np.int8)
        layers.append(
            QuantizedLayer(
                weight,
                rng.integers(-(2**20), 2**20, n_out).astype(np.int32),
                rng.integers(2**14, 2**15, n_out).astype(np.int32),
                rng.integers(14 if last else 16, 30, n_out).astype(np.int32),
                None if last else int(rng.integers(3, 16)),
            )
        )
    scale = rng.uniform(1e-5, 1e-3, widths[0])
    return QuantizedParams(tuple(layers), scale, float(rng.uniform(1e-4, 1.0)), kind)


def _observations(rng: np.random.Generator, n: int, k: int) -> np.ndarray:
    obs = rng.normal(0.0, 1.0, (n, k)) * rng.choice([0.01, 0.3, 3.0, 100.0], (n, k))
    obs[0] = 0.0
    obs[1] = 1e9  # saturates every input code
    obs[2] = -1e9
    return obs


@pytest.fixture(scope="module")
def teacher() -> MlpParams:
    return baseline_teacher()


@pytest.fixture(scope="module")
def int8_teacher(teacher) -> QuantizedParams:
    """The teacher quantized without pruning (exponents from its activations)."""
    obs = teacher_observations(4000, 1).astype(np.float64)
    scale = 4 * np.abs(obs).max(axis=0) / 32767
    x, exps = obs, []
    for w, b in zip(teacher.weights[:-1], teacher.biases[:-1], strict=True):
        pre = x @ w + b
        exps.append(swish_exponent(4 * float(np.abs(pre).max())))
        x = pre / (1 + np.exp(-pre))
    return quantize_mlp(teacher, scale, exps)


# --- arithmetic -----------------------------------------------------------------------


def test_the_sigmoid_table_is_the_logistic_function_rounded_far_from_halves():
    assert len(SIGMOID_Q15) == 257
    for i, v in enumerate(SIGMOID_Q15):
        exact = 32768 / (1 + math.exp(-(i - 128) / 8))
        assert v == round(exact)
        assert abs(exact % 1 - 0.5) > 1e-4


@pytest.mark.parametrize("m", [3, 4, 8, 12, 20])
def test_integer_swish_follows_swish_and_the_python_reference(m):
    p = np.arange(-32768, 32768, 7, dtype=np.int64)
    codes = swish_codes(p, m)
    assert codes.tolist() == [_ref_swish(int(v), m) for v in p]
    x = p * 2.0**-m
    exact = x * 0.5 * (1 + np.tanh(x / 2))  # Swish, without overflow
    # Interpolated Q15 sigmoid: within 2e-3 of Swish relative to |x|, plus one code.
    assert np.all(np.abs(codes * 2.0**-m - exact) <= 2e-3 * np.abs(x) + 2.0**-m)


def test_swish_exponent_reaches_the_peak_with_int16_codes():
    for peak in (0.01, 1.0, 17.3, 300.0):
        m = swish_exponent(peak)
        assert 32767 * 2.0**-m >= peak
        assert 32767 * 2.0 ** -(m + 1) < peak or m == 40


def test_integer_logits_equal_the_pure_python_reference():
    rng = np.random.default_rng(3)
    for kind, hidden in [("paper", [16, 9]), ("extended", [7]), ("paper", []), ("paper", [5] * 3)]:
        params = _random_params(rng, kind, hidden)
        policy = QuantizedPolicy(params)
        obs = _observations(rng, 40, params.input_size)
        logits = policy.logits_int(obs)
        assert logits.dtype == np.int32
        for row, got in zip(obs, logits, strict=True):
            want = reference_logits(params, row)
            assert got.tolist() == want
            assert policy.logits_one(row).tolist() == want


def test_the_fast_path_equals_the_integer_definition_on_the_teacher(int8_teacher):
    policy = QuantizedPolicy(int8_teacher)
    obs = np.vstack([teacher_observations(3000, 5), _observations(np.random.default_rng(0), 50, 3)])
    batch = policy.logits_int(obs)
    fast = np.array([policy.logits_one(o) for o in obs])
    assert np.array_equal(batch, fast)
    for row in obs[:20]:
        assert policy.logits_one(row).tolist() == reference_logits(int8_teacher, row)
    choices = greedy_branches(batch.astype(np.float64))
    assert all(policy.act(o).as_tuple() == tuple(c) for o, c in zip(obs, choices, strict=True))


def test_a_nan_component_reads_as_zero_and_infinities_saturate(int8_teacher):
    policy = QuantizedPolicy(int8_teacher)
    base = [0.01, 0.2, 0.5]
    for i in range(3):
        nan, zero = list(base), list(base)
        nan[i], zero[i] = math.nan, 0.0
        assert policy.logits_one(nan).tolist() == policy.logits_one(zero).tolist()
        assert policy.act(nan) == policy.act(zero)
        big, inf = list(base), list(base)
        big[i], inf[i] = 1e30, math.inf
        assert policy.logits_one(inf).tolist() == policy.logits_one(big).tolist()
    assert np.array_equal(
        policy.logits_int(np.array([[math.nan, 0.2, 0.5]])),
        policy.logits_int(np.array([[0.0, 0.2, 0.5]])),
    )


def test_an_observation_of_the_wrong_length_is_refused(int8_teacher):
    policy = QuantizedPolicy(int8_teacher)
    with pytest.raises(ValueError, match="observation of 2 numbers, expected 3"):
        policy.act((0.1, 0.2))
    with pytest.raises(ValueError, match=r"expected \(N, 3\)"):
        policy.logits_int(np.zeros((4, 17)))
    as_array = policy.act(np.array([0.003, 0.12, 0.4], dtype=np.float32))
    assert as_array == policy.act([float(np.float32(v)) for v in (0.003, 0.12, 0.4)])


def test_ties_go_to_the_lowest_index():
    zero = np.zeros((3, 12), dtype=np.int8)
    bias = np.array([5, 5, 5, 1, 7, 7, 0, 3, 3, 9, 2, 9], dtype=np.int32)
    layer = QuantizedLayer(
        zero, bias, np.full(12, 2**14, np.int32), np.full(12, 14, np.int32), None
    )
    params = QuantizedParams((layer,), np.full(3, 1e-3), 1.0)
    policy = QuantizedPolicy(params)
    assert policy.logits_one([0.1, 0.2, 0.3]).tolist() == bias.tolist()
    assert policy.act([0.1, 0.2, 0.3]) == Action(yaw=0, altitude=1, forward=1, side=0)
    assert policy.greedy(np.zeros((2, 3))).tolist() == [[0, 1, 1, 0]] * 2


@pytest.mark.parametrize(
    "module",
    [
        "hil.policy.policyfile",
        "hil.policy.quantized",
        "hil.policy.quantized_file",
        "hil.policy.archive",
    ],
)
def test_each_policy_file_module_imports_first_without_a_loop(module):
    subprocess.run([sys.executable, "-c", f"import {module}"], check=True, timeout=60)


def test_logits_are_the_same_in_other_processes_and_blas_thread_counts(int8_teacher, tmp_path):
    path = tmp_path / "int8.npz"
    write_quantized_policy(path, int8_teacher, {"name": "t"})
    script = (
        "import hashlib, sys, numpy as np\n"
        "from hil.policy.policyfile import read_policy_file\n"
        "p = read_policy_file(sys.argv[1])\n"
        "obs = np.random.default_rng(11).normal(0, 0.3, (500, 3))\n"
        "batch = p.logits_int(obs)\n"
        "fast = np.array([p.logits_one(o) for o in obs], dtype=np.int32)\n"
        "assert (batch == fast).all()\n"
        "print(hashlib.sha256(batch.tobytes()).hexdigest())\n"
    )
    obs = np.random.default_rng(11).normal(0, 0.3, (500, 3))
    here = hashlib.sha256(read_policy_file(path).logits_int(obs).tobytes()).hexdigest()
    digests = set()
    for threads in ("1", "2"):
        env = {**os.environ, "OPENBLAS_NUM_THREADS": threads, "OMP_NUM_THREADS": threads}
        out = subprocess.run(
            [sys.executable, "-c", script, str(path)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
        digests.add(out.stdout.strip())
    assert digests == {here}


def test_dropping_dead_units_changes_no_logit():
    rng = np.random.default_rng(8)
    params = _random_params(rng, "paper", [20, 20])
    l0, l1, l2 = params.layers
    w0, w1, w2 = l0.weight.copy(), l1.weight.copy(), l2.weight.copy()
    w0[:, [1, 4]] = 0  # units without inputs: constant activations, folded
    w1[[2, 3], :] = 0  # units without outputs
    w1[:, [0, 7]] = 0
    w2[[5], :] = 0

    def rebuilt(layer, w):
        return QuantizedLayer(w, layer.bias, layer.multiplier, layer.shift, layer.swish)

    full = QuantizedParams(
        (rebuilt(l0, w0), rebuilt(l1, w1), rebuilt(l2, w2)),
        params.input_scale,
        params.logit_scale,
    )
    small = QuantizedParams(drop_dead_units(full.layers), params.input_scale, params.logit_scale)
    assert small.hidden_sizes[0] < 20
    assert small.hidden_sizes[1] < 20
    obs = _observations(rng, 2000, 3)
    assert np.array_equal(
        QuantizedPolicy(full).logits_int(obs), QuantizedPolicy(small).logits_int(obs)
    )


def test_quantizing_the_teacher_keeps_its_choices(teacher, int8_teacher):
    obs = teacher_observations(5000, 7)
    want = greedy_branches(mlp_logits(teacher, obs))
    got = QuantizedPolicy(int8_teacher).greedy(obs)
    assert (got == want).mean(axis=0).min() > 0.98
    # The dequantized float network stands for the same integers.
    deq = int8_teacher.dequantized()
    real = QuantizedPolicy(int8_teacher).logits_int(obs) * int8_teacher.logit_scale
    assert np.abs(mlp_logits(deq, obs) - real).mean() < 0.05 * np.abs(real).mean()
    assert (greedy_branches(mlp_logits(deq, obs)) == want).mean(axis=0).min() > 0.98


# --- the file -------------------------------------------------------------------------


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["paper", "extended"]),
    hidden=st.lists(st.integers(1, 24), max_size=3),
    seed=st.integers(0, 2**32 - 1),
)
def test_int8_files_read_back_what_was_written(tmp_path_factory, kind, hidden, seed):
    rng = np.random.default_rng(seed)
    params = _random_params(rng, kind, hidden)
    path = tmp_path_factory.mktemp("rt") / "p.npz"
    write_quantized_policy(path, params, {"name": "rt", "note": "x"})
    policy = read_policy_file(path)
    assert isinstance(policy, QuantizedPolicy)
    assert policy.params.equals(params)
    assert policy.name == "rt"
    assert policy.observation_kind == kind
    obs = _observations(rng, 8, params.input_size)
    assert np.array_equal(policy.logits_int(obs), QuantizedPolicy(params).logits_int(obs))


def test_an_int8_file_loads_by_path_as_a_policy(int8_teacher, tmp_path):
    path = tmp_path / "small.npz"
    write_quantized_policy(path, int8_teacher)
    policy = load_policy(str(path))
    assert isinstance(policy, Policy)
    assert policy.name == "small"
    assert isinstance(policy.act((0.0, 0.1, 0.5)), Action)


def test_a_dense_paper_network_is_far_over_7_kb(int8_teacher, tmp_path):
    # Why pruning is needed: the int8 encoding alone does not reach the limit.
    path = tmp_path / "dense.npz"
    write_quantized_policy(path, int8_teacher)
    assert path.stat().st_size > 14_000


def _valid_arrays() -> dict[str, np.ndarray]:
    return archive_arrays(_random_params(np.random.default_rng(2), "paper", [6, 5]))


def _bad(arrays, key, value=None):
    out = dict(arrays)
    if value is None:
        del out[key]
    else:
        out[key] = value
    return out


_A = _valid_arrays()
_BAD_FILES = {
    "missing values": ("values", _bad(_A, "values")),
    "values int16": ("values", _bad(_A, "values", _A["values"].astype(np.int16))),
    "one value short": ("values", _bad(_A, "values", _A["values"][:-1])),
    "a zero value": ("values", _bad(_A, "values", np.r_[np.int8(0), _A["values"][1:]])),
    "mask too short": ("mask", _bad(_A, "mask", _A["mask"][:-1])),
    "layout of 17 inputs": ("layout", _bad(_A, "layout", np.array([17, 6, 5, 12], np.int32))),
    "layout without 12 logits": ("layout", _bad(_A, "layout", np.array([3, 6, 5, 10], np.int32))),
    "layout float": ("layout", _bad(_A, "layout", _A["layout"].astype(np.float32))),
    "channels transposed": ("channels", _bad(_A, "channels", _A["channels"].T.copy())),
    "multiplier out of range": (
        "channels",
        _bad(_A, "channels", np.vstack([_A["channels"][:1], np.ones((2, 23), np.int32)])),
    ),
    "swish exponent 99": ("swish", _bad(_A, "swish", np.array([99, 5], np.int32))),
    "scales negative": ("scales", _bad(_A, "scales", -_A["scales"])),
    "scales short": ("scales", _bad(_A, "scales", _A["scales"][:2])),
}


@pytest.mark.parametrize("case", sorted(_BAD_FILES))
def test_a_bad_int8_file_is_one_line_naming_the_key(tmp_path, case):
    key, arrays = _BAD_FILES[case]
    path = tmp_path / "bad.npz"
    write_archive(path, "int8", {"observation": "paper"}, arrays)
    with pytest.raises(PolicyFileError) as info:
        read_policy_file(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"policy file {path}: {key}: expected ")
    assert info.value.key == key


def test_a_float_file_labelled_int8_names_the_missing_array(tmp_path):
    float_path = tmp_path / "f.npz"
    write_float_policy(float_path, baseline_teacher())
    with np.load(float_path) as npz:
        arrays = {k: npz[k] for k in npz.files if k.startswith(("w", "b"))}
    path = tmp_path / "mislabelled.npz"
    write_archive(path, "int8", {"observation": "paper"}, arrays)
    with pytest.raises(PolicyFileError, match=r": layout: expected .*found missing$"):
        read_policy_file(path)


def test_a_file_that_is_not_npz_is_one_line(tmp_path):
    path = tmp_path / "notes.npz"
    path.write_text("not a policy\n")
    with pytest.raises(PolicyFileError) as info:
        load_policy(str(path))
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value)


def test_the_meta_carries_the_observation_kind(tmp_path):
    params = _random_params(np.random.default_rng(4), "extended", [4])
    path = tmp_path / "e.npz"
    write_quantized_policy(path, params, {"name": "e", "observation": "paper"})
    with np.load(path) as npz:
        meta = json.loads(str(npz["meta"]))
    assert meta["observation"] == "extended"
    assert read_policy_file(Path(path)).observation_kind == "extended"
