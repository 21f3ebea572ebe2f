import argparse
import dataclasses
import itertools

import numpy as np
import onnx
import onnxruntime as ort
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from onnx import TensorProto, helper, numpy_helper

from hil.commands import export_onnx as export_onnx_command
from hil.core.command import Action
from hil.errors import UsageError
from hil.land import run_landing
from hil.policy.errors import PolicyFileError
from hil.policy.network import (
    N_LOGITS,
    OBSERVATION_KINDS,
    MlpParams,
    MlpPolicy,
    branch_log_probs,
    greedy_branches,
    mlp_logits,
)
from hil.policy.onnx_export import build_model, export_onnx, network_params
from hil.policy.onnx_policy import OnnxPolicy, load_onnx_policy
from hil.policy.onnx_sidecar import (
    BRANCH_WORDS,
    DEFAULT_ORDER,
    Sidecar,
    format_sidecar,
    parse_sidecar,
    sidecar_path,
)
from hil.policy.policyfile import read_policy_file, write_float_policy
from hil.policy.protocol import Policy
from hil.policy.registry import load_policy
from hil.sim.scenario import load_scenario

ML_AGENTS_OUTPUTS = {
    "action",
    "version_number",
    "memory_size",
    "is_continuous_control",
    "action_output_shape",
}


def random_params(seed, kind="paper", hidden=(128, 128)):
    """A random network with He-like weights (logits of order 1) and non-zero biases."""
    rng = np.random.default_rng(seed)
    sizes = [OBSERVATION_KINDS[kind], *hidden, N_LOGITS]
    weights = tuple(
        rng.normal(0.0, 1.0 / np.sqrt(a), (a, b)).astype(np.float32)
        for a, b in itertools.pairwise(sizes)
    )
    biases = tuple(rng.normal(0.0, 0.1, b).astype(np.float32) for b in sizes[1:])
    return MlpParams(weights, biases, kind)


def fixed_params(biases, kind="paper", weights=None):
    """A single-layer network (k -> 12) whose logits are ``obs @ weights + biases``."""
    k = OBSERVATION_KINDS[kind]
    w = np.zeros((k, N_LOGITS), np.float32) if weights is None else np.asarray(weights, np.float32)
    return MlpParams((w,), (np.asarray(biases, np.float32),), kind)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The paper-shaped (3 -> 128 -> 128 -> 12) and extended (17 -> ...) nets, exported."""
    folder = tmp_path_factory.mktemp("onnx")
    out = {}
    for seed, kind in ((1, "paper"), (2, "extended")):
        params = random_params(seed, kind)
        path = export_onnx(params, folder / f"{kind}.onnx")
        out[kind] = (params, path, load_onnx_policy(str(path)))
    return out


def assert_matches_reference(params, got, obs, masks):
    ref = branch_log_probs(mlp_logits(params, obs), masks)
    n = obs.shape[0]
    allowed = masks.reshape(n, 4, 3) > 0
    # A branch with every choice forbidden is uniform in both (all logits -1e8).
    live = np.repeat(allowed.any(axis=2, keepdims=True), 3, axis=2)
    compare = (allowed | ~live).reshape(n, N_LOGITS)
    np.testing.assert_allclose(got[compare], ref[compare], atol=1e-5, rtol=0)
    forbidden = ~compare
    assert (got[forbidden] < -1e7).all()
    assert (ref[forbidden] < -1e7).all()
    # Identical arg-max, except where the reference itself has a tie within 1e-5.
    pick = greedy_branches(got).reshape(n, 4)
    best = ref.reshape(n, 4, 3).max(axis=2)
    chosen = np.take_along_axis(ref.reshape(n, 4, 3), pick[:, :, None], axis=2)[:, :, 0]
    assert ((pick == greedy_branches(ref)) | (best - chosen <= 1e-5)).all()


observations = st.integers(1, 16).flatmap(
    lambda n: st.tuples(
        hnp.arrays(np.float32, (n, 17), elements=st.floats(-5, 5, width=32)),
        hnp.arrays(np.float32, (n, 12), elements=st.sampled_from([0.0, 1.0])),
    )
)


@settings(max_examples=60, deadline=None)
@given(batch=observations, kind=st.sampled_from(["paper", "extended"]))
def test_onnx_log_probs_match_the_numpy_network(exported, batch, kind):
    params, _, policy = exported[kind]
    obs = batch[0][:, : OBSERVATION_KINDS[kind]].copy()
    masks = batch[1]
    assert_matches_reference(params, policy.log_probs(obs, masks), obs, masks)
    ones = np.ones_like(masks)
    got = policy.log_probs(obs, ones)
    assert_matches_reference(params, got, obs, ones)
    np.testing.assert_allclose(np.exp(got.reshape(-1, 4, 3)).sum(axis=2), 1.0, atol=1e-5)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    hidden=st.lists(st.integers(1, 24), min_size=0, max_size=3),
    kind=st.sampled_from(["paper", "extended"]),
)
def test_any_layer_count_exports_and_matches(seed, hidden, kind):
    params = random_params(seed, kind, tuple(hidden))
    session = ort.InferenceSession(
        build_model(params).SerializeToString(), providers=["CPUExecutionProvider"]
    )
    rng = np.random.default_rng(seed)
    obs = rng.normal(0.0, 2.0, (8, params.input_size)).astype(np.float32)
    masks = (rng.random((8, N_LOGITS)) > 0.3).astype(np.float32)
    (got,) = session.run(["action"], {"vector_observation": obs, "action_masks": masks})
    assert_matches_reference(params, got, obs, masks)


@settings(max_examples=40, deadline=None)
@given(obs=hnp.arrays(np.float32, (3,), elements=st.floats(-3, 3, width=32)))
def test_act_equals_the_in_process_policy(exported, obs):
    params, _, policy = exported["paper"]
    assert policy.act(obs.tolist()) == MlpPolicy(params).act(obs.tolist())


def test_masks_steer_the_choice_away_from_forbidden_actions(exported):
    params, _, policy = exported["paper"]
    obs = np.array([[0.1, 0.3, 0.5]], np.float32)
    free = greedy_branches(policy.log_probs(obs))[0]
    masks = np.ones((1, N_LOGITS), np.float32)
    masks[0, np.arange(4) * 3 + free] = 0.0  # forbid each branch's favourite
    lp = policy.log_probs(obs, masks)
    again = greedy_branches(lp)[0]
    assert (again != free).all()
    assert (lp[0, np.arange(4) * 3 + free] < -1e7).all()
    # What the network ranks second is what it picks now.
    ref = mlp_logits(params, obs).reshape(4, 3)
    ref[np.arange(4), free] = -np.inf
    assert (again == ref.argmax(axis=1)).all()


@pytest.mark.parametrize("kind", ["paper", "extended"])
def test_graph_has_the_ml_agents_1x_layout(exported, kind):
    _, path, _ = exported[kind]
    model = onnx.load(str(path))
    onnx.checker.check_model(model, full_check=True)
    assert [(o.domain, o.version) for o in model.opset_import] == [("", 9)]

    def shape(value_info):
        dims = value_info.type.tensor_type.shape.dim
        return [d.dim_param or d.dim_value for d in dims]

    inputs = {i.name: i for i in model.graph.input}
    assert list(inputs) == ["vector_observation", "action_masks"]
    k = OBSERVATION_KINDS[kind]
    assert shape(inputs["vector_observation"]) == ["batch", k]
    assert shape(inputs["action_masks"]) == ["batch", 12]
    outputs = {o.name: o for o in model.graph.output}
    assert set(outputs) == ML_AGENTS_OUTPUTS
    assert shape(outputs["action"]) == ["batch", 12]
    for value_info in (*inputs.values(), *outputs.values()):
        assert value_info.type.tensor_type.elem_type == TensorProto.FLOAT

    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    feeds = {
        "vector_observation": np.zeros((5, k), np.float32),
        "action_masks": np.ones((5, 12), np.float32),
    }
    values = dict(
        zip([o.name for o in session.get_outputs()], session.run(None, feeds), strict=True)
    )
    assert values["action"].shape == (5, 12)  # the batch axis is free
    assert values["version_number"].tolist() == [2.0]
    assert values["memory_size"].tolist() == [0.0]
    assert values["is_continuous_control"].tolist() == [0.0]
    assert values["action_output_shape"].tolist() == [12.0]
    ops = {n.op_type for n in model.graph.node}
    assert {"Gemm", "Sigmoid", "Mul", "LogSoftmax"} <= ops


def test_sidecar_written_by_export_reads_back_as_the_defaults(exported):
    _, path, policy = exported["extended"]
    assert sidecar_path(path).name == "extended.onnx.toml"
    text = sidecar_path(path).read_text()
    side = parse_sidecar(text, "x.toml")
    assert side.observation_kind == "extended"
    assert side.offset == (0.0,) * 17
    assert side.scale == (1.0,) * 17
    assert side.order == DEFAULT_ORDER
    assert side.meanings == tuple(BRANCH_WORDS[b] for b in DEFAULT_ORDER)
    assert policy.name == "extended"
    assert policy.observation_kind == "extended"


@given(
    order=st.permutations(DEFAULT_ORDER),
    perms=st.tuples(*(st.permutations(BRANCH_WORDS[b]) for b in DEFAULT_ORDER)),
    offset=st.lists(st.floats(-10, 10), min_size=3, max_size=3),
    scale=st.lists(st.floats(0.1, 10), min_size=3, max_size=3),
    name=st.text(min_size=1, max_size=12).filter(lambda s: s.strip()),
)
def test_sidecar_round_trips(order, perms, offset, scale, name):
    side = Sidecar(
        name=name,
        observation_kind="paper",
        offset=tuple(offset),
        scale=tuple(scale),
        order=tuple(order),
        meanings=tuple(tuple(p) for p in perms),
    )
    assert parse_sidecar(format_sidecar(side, 3), "x.toml") == side


def test_missing_sidecar_gives_the_paper_defaults_and_infers_k(tmp_path):
    params = fixed_params([0, 5, 0, 0, 0, 5, 5, 0, 0, 0, 5, 0])
    path = export_onnx(params, tmp_path / "p.onnx", sidecar=False)
    assert not sidecar_path(path).exists()
    policy = load_onnx_policy(str(path))
    assert policy.observation_kind == "paper"
    assert policy.name == "p"
    assert policy.act([0.0, 0.0, 0.0]) == Action(yaw=1, altitude=2, forward=0, side=1)
    ext = export_onnx(random_params(3, "extended"), tmp_path / "e.onnx", sidecar=False)
    assert load_onnx_policy(str(ext)).observation_kind == "extended"


def test_sidecar_maps_branches_and_normalises(tmp_path):
    # Output branch 0 prefers index 1, branch 1 index 2, branch 2 index 0, branch 3 index 1;
    # branch 0's index 1 vs 2 also follows the sign of the (normalised) first observation.
    w = np.zeros((3, N_LOGITS), np.float32)
    w[0, 1], w[0, 2] = 10.0, -10.0
    params = fixed_params([0, 1, 0, 0, 0, 5, 5, 0, 0, 0, 5, 0], weights=w)
    path = export_onnx(params, tmp_path / "m.onnx", sidecar=False)
    assert load_onnx_policy(str(path)).act([0.3, 0, 0]) == Action(1, 2, 0, 1)
    sidecar_path(path).write_text(
        'name = "mapped"\n'
        "[observation]\n"
        "offset = [0.5, 0.0, 0.0]\n"
        "scale = [2.0, 1.0, 1.0]\n"
        "[branches]\n"
        'order = ["side", "yaw", "altitude", "forward"]\n'
        'side = ["right", "left", "none"]\n'
        'yaw = ["left", "none", "right"]\n'
    )
    policy = load_onnx_policy(str(path))
    assert policy.name == "mapped"
    # (0.3 - 0.5) / 2 < 0: output branch 0 now picks index 2 -> side "none";
    # branch 1 index 2 -> yaw "right"; branch 2 index 0 -> altitude "none";
    # branch 3 index 1 -> forward "forward".
    # hil numbers right 1 and left 2 on yaw and side.
    assert policy.act([0.3, 0, 0]) == Action(yaw=1, altitude=0, forward=1, side=0)
    # (0.9 - 0.5) / 2 > 0: index 1 -> side "left".
    assert policy.act([0.9, 0, 0]) == Action(yaw=1, altitude=0, forward=1, side=2)


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("[observation]\nkind = 'fancy'\n", "[observation] kind", "one of 'paper', 'extended'"),
        ("[observation]\nwidth = 3\n", "[observation] width", "one of the keys kind"),
        ("[observatoin]\nkind = 'paper'\n", "[observatoin]", "one of the sections"),
        ("colour = 'red'\n", "colour", "the key name"),
        ("[observation]\nkind = 'paper'\noffset = [0, 0]\n", "offset", "a list of 3 numbers"),
        ("[observation]\nscale = [1, 0, 1]\n", "[observation] scale", "none of them 0"),
        ("[observation]\nscale = [1, 'x', 1]\n", "[observation] scale", "finite numbers"),
        (
            "[branches]\norder = ['yaw', 'yaw', 'forward', 'side']\n",
            "[branches] order",
            "a permutation of 'yaw', 'altitude', 'forward', 'side'",
        ),
        ("[branches]\naltitude = ['none', 'up', 'left']\n", "[branches] altitude", "permutation"),
        ("[branches]\nside = 'left'\n", "[branches] side", "permutation"),
        ("observation = 3\n", "[observation]", "a table"),
        ("[observation\nkind = 'paper'\n", "line 1", "valid TOML"),
        ("name = ''\n", "name", "a non-empty string"),
    ],
)
def test_bad_sidecars_are_one_line_errors(tmp_path, text, key, expected):
    path = export_onnx(random_params(4, hidden=(8,)), tmp_path / "b.onnx", sidecar=False)
    sidecar_path(path).write_text(text)
    with pytest.raises(PolicyFileError) as info:
        load_onnx_policy(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"policy file {sidecar_path(path)}: ")
    assert key in message
    assert expected in message


def test_sidecar_kind_must_match_the_graph(tmp_path):
    path = export_onnx(random_params(5, hidden=(8,)), tmp_path / "k.onnx", sidecar=False)
    sidecar_path(path).write_text("[observation]\nkind = 'extended'\n")
    with pytest.raises(PolicyFileError) as info:
        load_onnx_policy(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"policy file {path}: ")
    assert "vector_observation" in message
    assert "[N, 17]" in message
    assert "[batch, 3]" in message


def foreign_model(
    inputs=(("vector_observation", 3), ("action_masks", 12)),
    action_width=12,
    constants=None,
    elem=TensorProto.FLOAT,
):
    """A valid ONNX graph: action = Concat of zero-weighted Gemm outputs (any names)."""
    nodes, inits = [], []
    in_infos = [helper.make_tensor_value_info(n, elem, ["batch", w]) for n, w in inputs]
    first, width = inputs[0]
    inits.append(numpy_helper.from_array(np.zeros((width, action_width), np.float32), "w"))
    inits.append(numpy_helper.from_array(np.zeros(action_width, np.float32), "b"))
    source = first
    if elem != TensorProto.FLOAT:
        nodes.append(helper.make_node("Cast", [first], ["x"], to=TensorProto.FLOAT))
        source = "x"
    nodes.append(helper.make_node("Gemm", [source, "w", "b"], ["action"]))
    outputs = [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", action_width])]
    for name, value in (constants or {}).items():
        tensor = numpy_helper.from_array(np.array([value], np.float32), name + ".v")
        nodes.append(helper.make_node("Constant", [], [name], value=tensor))
        outputs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, [1]))
    graph = helper.make_graph(nodes, "foreign", in_infos, outputs, initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], ir_version=8)
    onnx.checker.check_model(model)
    return model


@pytest.mark.parametrize(
    ("model", "key", "expected"),
    [
        (
            foreign_model(inputs=(("obs_0", 3), ("action_masks", 12))),
            "inputs",
            "exactly vector_observation[N, k] and action_masks[N, 12]",
        ),
        (
            foreign_model(inputs=(("vector_observation", 3),)),
            "inputs",
            "exactly vector_observation",
        ),
        (
            foreign_model(
                inputs=(("vector_observation", 3), ("action_masks", 12), ("memories", 8))
            ),
            "inputs",
            "exactly vector_observation",
        ),
        (foreign_model(inputs=(("vector_observation", 5), ("action_masks", 12))), "k = 5", "k = 3"),
        (
            foreign_model(inputs=(("vector_observation", 3), ("action_masks", 7))),
            "input action_masks",
            "float [N, 12]",
        ),
        (foreign_model(action_width=4), "output action", "float [N, 12]"),
        (
            foreign_model(elem=TensorProto.DOUBLE),
            "input vector_observation",
            "float [N, 3]",
        ),
        (
            foreign_model(constants={"is_continuous_control": 1.0}),
            "output is_continuous_control",
            "[0] (discrete actions)",
        ),
        (
            foreign_model(constants={"version_number": 3.0}),
            "output version_number",
            "[2] (the ML-Agents 1.x layout)",
        ),
        (
            foreign_model(constants={"memory_size": 16.0}),
            "output memory_size",
            "[0] (a memoryless policy)",
        ),
    ],
)
def test_onnx_graphs_without_the_layout_are_one_line_errors(tmp_path, model, key, expected):
    path = tmp_path / "foreign.onnx"
    onnx.save(model, str(path))
    with pytest.raises(PolicyFileError) as info:
        load_onnx_policy(str(path))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"policy file {path}: ")
    assert key in message
    assert expected in message


def test_a_foreign_graph_in_the_layout_loads(tmp_path):
    path = tmp_path / "ok.onnx"
    onnx.save(foreign_model(constants={"version_number": 2.0, "memory_size": 0.0}), str(path))
    assert load_onnx_policy(str(path)).act([0.0, 0.0, 0.0]) == Action()


@pytest.mark.parametrize(
    "content",
    [b"not an onnx model at all\n", b"", b"\x08\x07\x12\x03hil" * 5, b"PK\x03\x04" + bytes(60)],
)
def test_files_that_are_not_onnx_are_one_line_errors(tmp_path, content):
    path = tmp_path / "junk.onnx"
    path.write_bytes(content)
    with pytest.raises(PolicyFileError) as info:
        read_policy_file(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"policy file {path}")


def test_missing_onnx_file_is_a_one_line_error(tmp_path):
    with pytest.raises(PolicyFileError, match="no such file"):
        load_onnx_policy(str(tmp_path / "absent.onnx"))


def test_onnx_files_load_through_the_policy_registry(exported):
    _, path, _ = exported["paper"]
    for policy in (read_policy_file(path), load_policy(str(path))):
        assert isinstance(policy, OnnxPolicy)
        assert isinstance(policy, Policy)
    wrapped = load_policy(f"{path}:no-yaw")
    assert wrapped.name == "paper:no-yaw"
    assert wrapped.act([0.1, 0.2, 0.3]).yaw == 0


def test_exporter_accepts_policies_and_dequantizable_weights(tmp_path):
    params = random_params(6, hidden=(16,))

    class Int8Weights:
        def dequantized(self):
            return params

    @dataclasses.dataclass
    class Int8Policy:
        params: object
        name: str = "int8"

    for i, source in enumerate(
        (params, MlpPolicy(params), Int8Weights(), Int8Policy(Int8Weights()))
    ):
        assert network_params(source) is params
        path = export_onnx(source, tmp_path / f"q{i}.onnx")
        obs = np.array([[0.2, -0.1, 0.4]], np.float32)
        got = load_onnx_policy(str(path)).log_probs(obs)
        assert_matches_reference(params, got, obs, np.ones((1, 12), np.float32))
    baseline = load_policy("baseline")
    assert network_params(baseline) is None
    with pytest.raises(TypeError):
        export_onnx(baseline, tmp_path / "b.onnx")


def run_command(argv):
    assert argv[0] == "export-onnx"
    parser = argparse.ArgumentParser(prog="hil export-onnx")
    export_onnx_command.add_arguments(parser)
    return export_onnx_command.run(parser.parse_args(argv[1:]))


def test_export_onnx_command_round_trips_a_float_policy_file(tmp_path, capsys):
    params = random_params(7)
    npz = tmp_path / "float.npz"
    write_float_policy(npz, params, {"name": "trained"})
    out = tmp_path / "float.onnx"
    assert run_command(["export-onnx", str(npz), "-o", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    policy = load_policy(str(out))
    assert policy.name == "trained"
    rng = np.random.default_rng(0)
    for obs in rng.normal(0.0, 1.0, (50, 3)):
        assert policy.act(obs.tolist()) == MlpPolicy(params).act(obs.tolist())
    # Again without --force: refused; with it: rewritten.
    with pytest.raises(UsageError, match="--force"):
        run_command(["export-onnx", str(npz), "-o", str(out)])
    assert run_command(["export-onnx", str(npz), "-o", str(out), "--force"]) == 0
    bare = tmp_path / "bare.onnx"
    assert run_command(["export-onnx", str(npz), "-o", str(bare), "--no-sidecar"]) == 0
    assert not sidecar_path(bare).exists()


@pytest.mark.parametrize(
    ("spec", "output", "expected"),
    [
        ("baseline", "b.onnx", "policy 'baseline' (baseline) is not a network"),
        ("NET:no-yaw", "w.onnx", "is not a network"),
        ("NET", "n.npz", "expected a path ending in .onnx"),
        ("NET", "missing/n.onnx", "does not exist"),
    ],
)
def test_export_onnx_command_refuses_bad_input_in_one_line(tmp_path, spec, output, expected):
    npz = tmp_path / "net.npz"
    write_float_policy(npz, random_params(8, hidden=(4,)))
    argv = ["export-onnx", spec.replace("NET", str(npz)), "-o", str(tmp_path / output)]
    with pytest.raises(UsageError) as info:
        run_command(argv)
    assert "\n" not in str(info.value)
    assert expected in str(info.value)


def test_export_onnx_command_refuses_a_file_that_is_not_a_policy(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"nope")
    with pytest.raises(PolicyFileError) as info:
        run_command(["export-onnx", str(junk), "-o", str(tmp_path / "j.onnx")])
    assert "\n" not in str(info.value)


def test_hil_land_flies_an_onnx_policy(exported):
    _, _, policy = exported["paper"]
    # 3 s of flight: the point is that the loop flies the ONNX policy, not that this
    # untrained network lands (it flew static's whole 60 s timeout).
    short = dataclasses.replace(load_scenario("static"), timeout_s=3.0)
    result = run_landing(short, 1, policy)
    assert result.policy == "paper"
    assert result.frames_processed > 0


def test_onnx_and_in_process_policy_fly_the_same_landing(exported):
    params, _, policy = exported["paper"]
    short = dataclasses.replace(load_scenario("static"), timeout_s=10.0)
    onnx_run = run_landing(short, 2, policy)
    numpy_run = run_landing(short, 2, MlpPolicy(params, label="paper"))
    assert onnx_run.digest == numpy_run.digest


def published_numbering_params():
    """A one-layer network that answers as the published one does: 1 = right.

    Yaw 1 beyond θ = +25°, 2 beyond −25°; side 1 beyond +3°, 2 beyond −3°; forward 1
    beyond d2 = +0.2 m, back within −0.2 m; down within d2 = 0.4 m; never up.
    """
    k = 1000.0
    w = np.zeros((3, N_LOGITS), np.float32)
    b = np.zeros(N_LOGITS, np.float32)
    yaw_t, side_t = 25 / 180, 3 / 180
    w[0, 1], w[0, 2], b[1], b[2] = k, -k, -k * yaw_t, -k * yaw_t
    b[4] = -10.0
    w[1, 5], b[5] = -k, k * (2.5 + 0.4) / 30
    w[1, 7], b[7] = k, -k * (2.5 + 0.2) / 30
    w[1, 8], b[8] = -k, k * (2.5 - 0.2) / 30
    w[0, 10], w[0, 11], b[10], b[11] = k, -k, -k * side_t, -k * side_t
    return fixed_params(b, weights=w)


def test_a_network_with_the_published_numbering_lands_with_no_sidecar(tmp_path):
    path = export_onnx(published_numbering_params(), tmp_path / "published.onnx", sidecar=False)
    policy = load_policy(str(path))
    # Target to the right (θ = +40°, 8 m): turn right and slide right.
    right = policy.act([40 / 180, (8 + 2.5) / 30, 6 / 7])
    assert (right.yaw, right.side, right.forward) == (1, 1, 1)
    left = policy.act([-40 / 180, (8 + 2.5) / 30, 6 / 7])
    assert (left.yaw, left.side) == (2, 2)
    result = run_landing(load_scenario("linear"), 1, policy)
    assert result.inside_target, result
    # The same file read as numbered the old way (1 = left) turns away instead.
    sidecar_path(path).write_text(
        '[branches]\nyaw = ["none", "left", "right"]\nside = ["none", "left", "right"]\n'
    )
    mirrored = load_policy(str(path)).act([40 / 180, (8 + 2.5) / 30, 6 / 7])
    assert (mirrored.yaw, mirrored.side) == (2, 2)


def test_hil_main_exits_2_with_one_error_line(tmp_path, capsys):
    from hil import cli

    assert cli.main(["export-onnx", "baseline", "-o", str(tmp_path / "b.onnx")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: hil export-onnx: policy 'baseline'")
    assert err.count("\n") == 1
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"junk")
    assert cli.main(["land", "--scenario", "static", "--policy", str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: policy file {junk}: expected an ONNX model")
    assert err.count("\n") == 1
