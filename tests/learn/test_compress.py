"""Compression (hil.learn.compress, hil compress): prune, fine-tune, quantize, ≤ 7 KB."""

from __future__ import annotations

import dataclasses
import itertools
import json

import numpy as np
import pytest

from hil import cli
from hil.land import run_landing
from hil.learn.compress import compress_policy, read_teacher
from hil.learn.compress_config import (
    CompressConfig,
    CompressConfigError,
    load_compress_config,
    parse_compress_config,
)
from hil.learn.compress_data import ObservationSet, collect_observations
from hil.policy.errors import PolicyFileError
from hil.policy.network import MlpParams, MlpPolicy, greedy_branches, mlp_logits
from hil.policy.policyfile import write_float_policy
from hil.policy.quantized import QuantizedPolicy
from hil.policy.quantized_file import write_quantized_policy
from hil.policy.registry import load_policy
from hil.sim.scenario import load_scenario

from ..json_contract import check_documented
from .teacher import baseline_teacher, teacher_observations

#: Small enough for the test suite: two landings flown, fewer uniform samples.
SMALL = CompressConfig(scenarios=("static", "linear"), seeds=(1,), uniform_samples=4096, epochs=6)
#: Uniform samples only, one epoch: for the properties that do not need quality.
TINY = dataclasses.replace(
    SMALL, scenarios=(), uniform_samples=1500, epochs=1, sparsity=(0.5, 0.8), target_bytes=16_000
)


@pytest.fixture(scope="module")
def teacher() -> MlpParams:
    return baseline_teacher()


@pytest.fixture(scope="module")
def observations(teacher) -> ObservationSet:
    return collect_observations(MlpPolicy(teacher, "teacher"), "paper", SMALL)


@pytest.fixture(scope="module")
def compressed(teacher, observations):
    return compress_policy(teacher, SMALL, observations, meta={"name": "small"})


@pytest.fixture(scope="module")
def small_file(compressed, tmp_path_factory):
    params, _ = compressed
    path = tmp_path_factory.mktemp("small") / "small.npz"
    write_quantized_policy(path, params, {"name": "small"})
    return path


# --- the library ----------------------------------------------------------------------


def test_observations_come_from_the_landings_and_the_box(observations):
    assert len(observations.landing) > 100  # two landings at 8 FPS, network phase
    assert observations.uniform.shape == (4096, 3)
    lo, hi = observations.landing.min(axis=0), observations.landing.max(axis=0)
    assert np.all(observations.uniform.min(axis=0) < lo)
    assert np.all(observations.uniform.max(axis=0) > hi)


def test_the_compressed_paper_network_is_at_most_7_kb_on_disk(compressed, small_file):
    params, report = compressed
    assert small_file.stat().st_size <= 7168
    assert report.fits
    assert report.bytes == small_file.stat().st_size
    assert report.float_weights == 3 * 128 + 128 * 128 + 128 * 12
    assert report.nonzero_weights == params.nonzero_count
    assert report.sparsity > 0.5


def test_pruning_stops_at_the_first_step_that_fits(compressed):
    _, report = compressed
    assert all(step.bytes > 7168 for step in report.steps[:-1])
    assert report.steps[-1].bytes <= 7168
    sparsities = [step.sparsity for step in report.steps]
    assert sparsities == sorted(sparsities)


def test_the_int8_network_agrees_with_the_float_teacher(teacher, compressed):
    params, report = compressed
    assert min(report.agreement_landing) >= 0.9
    assert min(report.agreement_uniform) >= 0.95
    # And on observations it never saw.
    obs = teacher_observations(4000, 21)
    got = QuantizedPolicy(params).greedy(obs)
    want = greedy_branches(mlp_logits(teacher, obs))
    assert (got == want).mean(axis=0).min() >= 0.95


@pytest.mark.parametrize("scenario", ["linear", "static"])
def test_the_compressed_teacher_lands_inside_the_target(small_file, scenario):
    policy = load_policy(str(small_file))
    assert isinstance(policy, QuantizedPolicy)
    result = run_landing(load_scenario(scenario), 3, policy)  # a seed not flown to collect
    assert result.inside_target, result.deviation_m


def test_compression_is_deterministic_for_a_seed(teacher, observations):
    obs = ObservationSet(observations.landing[:0], observations.uniform[:1500])
    first, _ = compress_policy(teacher, TINY, obs)
    again, _ = compress_policy(teacher, TINY, obs)
    other, _ = compress_policy(teacher, dataclasses.replace(TINY, seed=1), obs)
    assert first.equals(again)
    assert not first.equals(other)


def test_a_limit_no_step_reaches_is_reported_as_not_fitting(teacher, observations):
    obs = ObservationSet(observations.landing[:0], observations.uniform[:1500])
    config = dataclasses.replace(TINY, target_bytes=1024, sparsity=(0.5,))
    _, report = compress_policy(teacher, config, obs)
    assert not report.fits
    assert report.bytes > 1024


def test_hidden_removes_whole_units_before_pruning(teacher, observations):
    obs = ObservationSet(observations.landing[:0], observations.uniform[:1500])
    config = dataclasses.replace(TINY, hidden=(32, 24), sparsity=(0.3,), target_bytes=1024)
    params, report = compress_policy(teacher, config, obs)
    assert report.steps[0].target_sparsity is None
    assert params.hidden_sizes[0] <= 32
    assert params.hidden_sizes[1] <= 24


def test_an_extended_policy_is_flown_and_compressed(tmp_path):
    rng = np.random.default_rng(0)
    widths = [17, 16, 16, 12]
    extended = MlpParams(
        tuple(rng.normal(0, 0.5, wh).astype(np.float32) for wh in itertools.pairwise(widths)),
        tuple(np.zeros(b, np.float32) for b in widths[1:]),
        "extended",
    )
    # 3 s of `static`: the random network never lands, and the point is only that the
    # loop asks it in the extended form (a full 60 s timeout flight took most of the time).
    short = tmp_path / "short-static.toml"
    short.write_text('name = "short-static"\n[run]\ntimeout_s = 3.0\n')
    config = dataclasses.replace(TINY, scenarios=(str(short),), seeds=(1,))
    obs = collect_observations(MlpPolicy(extended), "extended", config)
    assert obs.landing.shape[1] == 17
    assert len(obs.landing) > 0  # the closed loop asked it with the extended form
    onehot = obs.uniform[:, 5:].reshape(-1, 4, 3)
    assert np.all(onehot.sum(axis=2) == 1)
    params, report = compress_policy(extended, config, obs)
    assert params.observation == "extended"
    assert report.fits


def test_mismatched_observations_are_refused(teacher):
    obs = ObservationSet(np.zeros((0, 17), np.float32), np.zeros((20, 17), np.float32))
    with pytest.raises(ValueError, match="length 17"):
        compress_policy(teacher, TINY, obs)


# --- the config -----------------------------------------------------------------------


def test_a_missing_table_gives_the_defaults_and_other_tables_are_ignored():
    assert parse_compress_config("") == CompressConfig()
    assert parse_compress_config("[train]\nseed = 3\n") == CompressConfig()
    assert load_compress_config(None) == CompressConfig()


def test_every_key_is_read(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(
        "[compress]\ntarget_bytes = 6000\nsparsity = [0.6, 0.9]\nhidden = [64, 64]\n"
        "epochs = 3\nbatch_size = 64\nlearning_rate = 0.01\nkl_weight = 0\nseed = 5\n"
        'scenarios = ["static"]\nseeds = [7, 8]\nuniform_samples = 100\n'
        "landing_weight = 2\nbox_margin = 0.5\nvalidation_fraction = 0.3\nheadroom = 2\n"
    )
    config = load_compress_config(path)
    assert config == CompressConfig(
        target_bytes=6000,
        sparsity=(0.6, 0.9),
        hidden=(64, 64),
        epochs=3,
        batch_size=64,
        learning_rate=0.01,
        kl_weight=0,
        seed=5,
        scenarios=("static",),
        seeds=(7, 8),
        uniform_samples=100,
        landing_weight=2,
        box_margin=0.5,
        validation_fraction=0.3,
        headroom=2,
    )


@pytest.mark.parametrize(
    ("text", "key", "found"),
    [
        ("[compress]\nepochz = 3\n", "[compress] epochz", "unknown key 'epochz'"),
        ("[compress]\nepochs = -1\n", "[compress] epochs", "-1"),
        ("[compress]\nepochs = 2.5\n", "[compress] epochs", "2.5"),
        ("[compress]\ntarget_bytes = 100\n", "[compress] target_bytes", "100"),
        ("[compress]\nsparsity = [0.9, 0.5]\n", "[compress] sparsity", "[0.9, 0.5]"),
        ("[compress]\nsparsity = [1.0]\n", "[compress] sparsity", "[1.0]"),
        ("[compress]\nsparsity = []\n", "[compress] sparsity", "[]"),
        ("[compress]\nlearning_rate = 0\n", "[compress] learning_rate", "0"),
        ("[compress]\nseeds = [-1]\n", "[compress] seeds", "[-1]"),
        ("[compress]\nhidden = [0]\n", "[compress] hidden", "[0]"),
        ('[compress]\nseed = "x"\n', "[compress] seed", "'x'"),
        ("compress = 3\n", "[compress]", "3"),
        (
            "[compress]\nscenarios = []\nuniform_samples = 5\n",
            "[compress] uniform_samples",
            "5",
        ),
    ],
)
def test_a_bad_value_is_one_line_naming_the_key(text, key, found):
    with pytest.raises(CompressConfigError) as info:
        parse_compress_config(text, "c.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"compression config c.toml: {key}: expected ")
    assert message.endswith(f"found {found}")


def test_bad_toml_and_a_missing_file_are_one_line(tmp_path):
    with pytest.raises(CompressConfigError, match=r"c.toml: line 2, column \d+: expected valid"):
        parse_compress_config("[compress]\nepochs = = 3\n", "c.toml")
    missing = tmp_path / "none.toml"
    with pytest.raises(CompressConfigError, match="expected an existing TOML file, found no such"):
        load_compress_config(missing)


# --- the command ----------------------------------------------------------------------


def _hil(capsys, *argv):
    """Run ``hil`` in process: ``(exit code, stdout, stderr)``."""
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def float_file(teacher, tmp_path_factory):
    path = tmp_path_factory.mktemp("float") / "teacher.npz"
    write_float_policy(path, teacher, {"name": "teacher"})
    return path


@pytest.fixture
def quick_config(tmp_path):
    # The first 4 s of `static`: enough frames in the network phase for the landing
    # agreement, without flying the whole landing (most of the command's time).
    scenario = tmp_path / "quick-static.toml"
    scenario.write_text('name = "quick-static"\n[run]\ntimeout_s = 4.0\n')
    path = tmp_path / "quick.toml"
    path.write_text(
        f'[compress]\nscenarios = ["{scenario}"]\nseeds = [1]\nuniform_samples = 2048\nepochs = 2\n'
    )
    return path


def test_hil_compress_writes_an_int8_file_and_reports_it(
    capsys, float_file, quick_config, tmp_path
):
    out = tmp_path / "small.npz"
    code, stdout, err = _hil(
        capsys,
        "compress",
        str(float_file),
        "-o",
        str(out),
        "--config",
        str(quick_config),
    )
    assert code == 0, err
    size = out.stat().st_size
    assert size <= 7168
    assert f"{size} bytes on disk (limit 7168)" in stdout
    assert f"{float_file.stat().st_size} bytes on disk" in stdout
    assert "agreement landing  yaw" in stdout
    assert "quick-static seed 1: outside, " in err  # progress on stderr (4 s: no touchdown)
    policy = load_policy(str(out))
    assert policy.name == "small"


def test_hil_compress_json_is_one_object(capsys, float_file, quick_config, tmp_path):
    out = tmp_path / "small.npz"
    argv = ["compress", str(float_file), "-o", str(out), "--config", str(quick_config)]
    code, stdout, _ = _hil(capsys, *argv, "--json", "--seed", "4")
    assert code == 0
    doc = json.loads(stdout)
    check_documented(doc)
    assert doc["int8_bytes"] == out.stat().st_size
    assert doc["float_bytes"] == float_file.stat().st_size
    assert doc["seed"] == 4
    assert doc["branches"] == ["yaw", "altitude", "forward", "side"]
    assert len(doc["agreement_landing"]) == 4
    assert doc["fits"] is True


def test_hil_compress_refuses_an_int8_policy(capsys, small_file, tmp_path):
    code, _, err = _hil(capsys, "compress", str(small_file), "-o", str(tmp_path / "x.npz"))
    assert code == 2
    assert err.count("\n") == 1
    assert err.startswith(f"error: policy file {small_file}: kind: expected a float policy")
    assert "found 'int8'" in err
    with pytest.raises(PolicyFileError):
        read_teacher(small_file)


def test_hil_compress_refuses_a_file_that_is_not_a_policy(capsys, tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00" * 100)
    code, _, err = _hil(capsys, "compress", str(bad), "-o", str(tmp_path / "x.npz"))
    assert code == 2
    assert err.count("\n") == 1
    assert f"policy file {bad}" in err
    onnx = tmp_path / "p.onnx"
    onnx.write_bytes(b"onnx")
    code, _, err = _hil(capsys, "compress", str(onnx), "-o", str(tmp_path / "x.npz"))
    assert code == 2
    assert "found an ONNX model" in err


def test_hil_compress_refuses_an_output_over_the_limit_and_writes_nothing(
    capsys, float_file, tmp_path
):
    config = tmp_path / "tight.toml"
    config.write_text(
        "[compress]\nscenarios = []\nuniform_samples = 500\nepochs = 1\n"
        "sparsity = [0.5]\ntarget_bytes = 2000\n"
    )
    out = tmp_path / "x.npz"
    argv = ["compress", str(float_file), "-o", str(out), "--config", str(config)]
    code, _, err = _hil(capsys, *argv)
    assert code == 2
    assert err.splitlines()[-1].startswith("error: hil compress: the int8 policy would be ")
    assert "over the 2000-byte limit" in err
    assert not out.exists()


def test_hil_compress_bad_usage_is_one_line(capsys, float_file, tmp_path):
    exists = tmp_path / "exists.npz"
    exists.write_bytes(b"")
    for argv, words in [
        (["-o", str(exists)], "exists (use --force"),
        (["-o", str(tmp_path / "x.onnx")], "expected a .npz policy file name"),
        (["-o", str(tmp_path / "x.npz"), "--seed", "-2"], "expected an integer in [0, 2**64)"),
        (["-o", str(tmp_path / "x.npz"), "--config", str(tmp_path / "no.toml")], "no such file"),
    ]:
        code, _, err = _hil(capsys, "compress", str(float_file), *argv)
        assert code == 2
        assert err.count("\n") == 1
        assert words in err
