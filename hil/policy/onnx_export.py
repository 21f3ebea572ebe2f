"""Export a hil network policy to ONNX in the Unity ML-Agents 1.x layout.

The graph is built node by node with `onnx.helper` (no torch), so that it holds
exactly the layout below and nothing a tracer would add.

Layout (ML-Agents model API version 2, "MLAgents1_0", as written by ml-agents'
torch exporter of releases 10-12 and read by com.unity.ml-agents 1.x):

Inputs
    ``vector_observation`` float ``[batch, k]`` (k = 3 ``paper``, 17 ``extended``)
    and ``action_masks`` float ``[batch, 12]`` (1 allows a choice, 0 forbids it).
Outputs
    ``action`` float ``[batch, 12]``: per-branch log-probabilities, branches of 3
    in `Action` order (yaw, altitude, forward, side); ``version_number`` = [2.0],
    ``memory_size`` = [0.0], ``is_continuous_control`` = [0.0] and
    ``action_output_shape`` = [12.0] (the sum of the branch sizes), each float ``[1]``.
Graph
    ``Gemm`` per layer (weights stored ``[out, in]`` with ``transB = 1``, as
    torch's ``Linear`` exports), Swish as ``x * Sigmoid(x)`` between layers, then
    ML-Agents' masking ``logits * mask - 1e8 * (1 - mask)`` (written ``-1 * mask + 1``
    like ml-agents does for Barracuda) and, per branch, ``Slice`` → ``LogSoftmax`` →
    ``Concat``. Opset 9 (ml-agents' ``SerializationSettings.onnx_opset``), IR
    version 4; onnxruntime 1.32 runs it.

Sources (read through the code search of this project):

* ``ml-agents/mlagents/trainers/torch/model_serialization.py`` (torch exporter,
  releases 10-12): input names ``vector_observation``, ``visual_observation_{i}``,
  ``action_masks``, ``memories``; output names ``action``, ``version_number``,
  ``memory_size``, ``is_continuous_control``, ``action_output_shape``; dynamic axis
  0 named ``batch``.
* ``ml-agents/mlagents/trainers/torch/networks.py`` ``SimpleActor``: version_number
  ``torch.Tensor([2.0])``, is_continuous_control ``[int(continuous)]``,
  act_size_vector ``[continuous_size + sum(discrete_branches)]``, memory_size
  ``[network_body.memory_size]``; for discrete actions ``action`` is
  ``torch.cat([dist.all_log_prob() for dist in dists], dim=1)``.
* ``ml-agents/mlagents/trainers/torch/distributions.py``
  ``MultiCategoricalDistribution._mask_branch`` (the masking above) and
  ``CategoricalDistInstance.all_log_prob`` = ``log(softmax + 1e-7)``.
* ``ml-agents/mlagents/trainers/settings.py``: ``onnx_opset = 9``.
* ``com.unity.ml-agents`` ``Runtime/Inference/BarracudaModelExtensions.cs``: a model
  without ``continuous_actions`` / ``discrete_actions`` outputs is read through the
  deprecated 1.x names; its discrete output size is ``action_output_shape[0]``.

Choices where hil differs, and why:

* Exact ``LogSoftmax`` instead of ``log(softmax + 1e-7)``: the output then matches
  `hil.policy.network.branch_log_probs` to float rounding (the epsilon moves
  log-probabilities below about 1e-2 by more than 1e-5); the per-branch arg-max, all
  a deployment reads, is the same.
* No ``memories`` input: the policy is memoryless (``memory_size`` 0), and torch's
  exporter drops that unused input too; no visual inputs.
* No ML-Agents 2.x outputs (``discrete_actions``, ``discrete_action_output_shape``,
  version 3): a 2.x reader would take those instead of ``action``.
* The observation's normalisation and the branch meanings are not in the graph but in
  the sidecar TOML `hil.policy.onnx_sidecar` (identity and the paper's by default).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from hil import __version__
from hil.policy.branch_words import IDENTITY, Meanings, Relabelled
from hil.policy.network import BRANCH_SIZES, N_LOGITS, MlpParams
from hil.policy.onnx_sidecar import Sidecar, write_sidecar

__all__ = [
    "ACTION",
    "ACTION_MASKS",
    "CONSTANT_OUTPUTS",
    "IR_VERSION",
    "MODEL_API_VERSION",
    "OPSET",
    "VECTOR_OBSERVATION",
    "build_model",
    "export_onnx",
    "network_meanings",
    "network_params",
]

VECTOR_OBSERVATION = "vector_observation"
ACTION_MASKS = "action_masks"
ACTION = "action"
#: ML-Agents' model API version of the 1.x layout (``ModelApiVersion.MLAgents1_0``).
MODEL_API_VERSION = 2
OPSET = 9
IR_VERSION = 4
#: The constant outputs of the 1.x layout and their values (each float ``[1]``).
CONSTANT_OUTPUTS: dict[str, float] = {
    "version_number": float(MODEL_API_VERSION),
    "memory_size": 0.0,
    "is_continuous_control": 0.0,
    "action_output_shape": float(N_LOGITS),
}
_BATCH = "batch"
_MASK_VALUE = 1e8


def network_params(policy: Any) -> MlpParams | None:
    """Find the float weights of a network policy.

    Args:
        policy: `MlpParams`; an object with ``dequantized() -> MlpParams`` (int8
            weights); a policy whose ``params`` is one of those; or a `Relabelled`
            one of these (its numbering is `network_meanings`).

    Returns:
        The weights, or None for anything else (the baseline, another wrapper).
    """
    if isinstance(policy, Relabelled):
        policy = policy.policy
    for _ in range(3):  # a policy → its params → their dequantized weights
        if isinstance(policy, MlpParams):
            return policy
        dequantized = getattr(policy, "dequantized", None)
        if callable(dequantized):
            policy = dequantized()
            continue
        params = getattr(policy, "params", None)
        if params is None:
            return None
        policy = params
    return policy if isinstance(policy, MlpParams) else None


def network_meanings(policy: Any) -> Meanings:
    """What a network policy's branch indices mean (hil's own unless `Relabelled`)."""
    return policy.meanings if isinstance(policy, Relabelled) else IDENTITY


def _float_tensor(name: str, values: np.ndarray[Any, Any]) -> TensorProto:
    return numpy_helper.from_array(np.ascontiguousarray(values, dtype=np.float32), name)


def build_model(params: MlpParams) -> onnx.ModelProto:
    """Build the ONNX model of a network (the layout of the module docstring).

    Args:
        params: The float weights.

    Returns:
        The model, checked by `onnx.checker`.
    """
    k = params.input_size
    inits: list[TensorProto] = []
    nodes: list[onnx.NodeProto] = []
    x = VECTOR_OBSERVATION
    last = len(params.weights) - 1
    for i, (w, b) in enumerate(zip(params.weights, params.biases, strict=True)):
        inits.append(_float_tensor(f"layer{i}.weight", np.asarray(w).T))
        inits.append(_float_tensor(f"layer{i}.bias", np.asarray(b)))
        out = f"layer{i}" if i < last else "logits"
        nodes.append(
            helper.make_node(
                "Gemm", [x, f"layer{i}.weight", f"layer{i}.bias"], [out], transB=1, name=out
            )
        )
        if i < last:
            nodes.append(helper.make_node("Sigmoid", [out], [f"{out}.sigmoid"]))
            nodes.append(helper.make_node("Mul", [out, f"{out}.sigmoid"], [f"{out}.swish"]))
            x = f"{out}.swish"

    # ML-Agents' masking: logits * mask - 1e8 * (-1 * mask + 1).
    inits += [
        _float_tensor("minus_one", np.array(-1.0)),
        _float_tensor("one", np.array(1.0)),
        _float_tensor("mask_value", np.array(_MASK_VALUE)),
    ]
    nodes += [
        helper.make_node("Mul", [ACTION_MASKS, "minus_one"], ["mask.negated"]),
        helper.make_node("Add", ["mask.negated", "one"], ["mask.blocked"]),
        helper.make_node("Mul", ["logits", ACTION_MASKS], ["logits.allowed"]),
        helper.make_node("Mul", ["mask.blocked", "mask_value"], ["logits.penalty"]),
        helper.make_node("Sub", ["logits.allowed", "logits.penalty"], ["logits.masked"]),
    ]
    branch_outputs = []
    start = 0
    for i, size in enumerate(BRANCH_SIZES):
        sliced, logp = f"branch{i}.logits", f"branch{i}.log_probs"
        nodes.append(
            helper.make_node(
                "Slice", ["logits.masked"], [sliced], axes=[1], starts=[start], ends=[start + size]
            )
        )
        nodes.append(helper.make_node("LogSoftmax", [sliced], [logp], axis=1))
        branch_outputs.append(logp)
        start += size
    nodes.append(helper.make_node("Concat", branch_outputs, [ACTION], axis=1))

    for name, value in CONSTANT_OUTPUTS.items():
        nodes.append(
            helper.make_node(
                "Constant", [], [name], value=_float_tensor(f"{name}.value", np.array([value]))
            )
        )

    inputs = [
        helper.make_tensor_value_info(VECTOR_OBSERVATION, TensorProto.FLOAT, [_BATCH, k]),
        helper.make_tensor_value_info(ACTION_MASKS, TensorProto.FLOAT, [_BATCH, N_LOGITS]),
    ]
    outputs = [helper.make_tensor_value_info(ACTION, TensorProto.FLOAT, [_BATCH, N_LOGITS])]
    outputs += [
        helper.make_tensor_value_info(name, TensorProto.FLOAT, [1]) for name in CONSTANT_OUTPUTS
    ]
    graph = helper.make_graph(nodes, "hil_policy", inputs, outputs, initializer=inits)
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="hil",
        producer_version=__version__,
        ir_version=IR_VERSION,
        doc_string=(
            f"hil policy network ({params.observation} observation, k={k}) in the ML-Agents "
            "1.x layout: action = per-branch log-probabilities (yaw, altitude, forward, "
            "side; 3 each)."
        ),
    )
    onnx.checker.check_model(model, full_check=True)
    return model


def export_onnx(
    params: Any,
    path: str | os.PathLike[str],
    *,
    sidecar: bool = True,
    name: str | None = None,
) -> Path:
    """Write a network policy as an ONNX file (and its sidecar TOML).

    Args:
        params: `MlpParams`, int8 weights (anything with ``dequantized()``), or a
            policy holding either as ``params`` (see `network_params`).
        path: Destination (``.onnx``); written atomically.
        sidecar: Also write ``<path>.toml`` (`hil.policy.onnx_sidecar`): the
            observation kind, the identity normalisation and the branches' meaning.
        name: The policy name recorded in the sidecar (default: the file's stem).

    Returns:
        The ONNX file's path.

    Raises:
        TypeError: ``params`` holds no network weights.
        ValueError: No sidecar for a network that numbers its branches otherwise
            than hil (it would be read back with the wrong meaning).
    """
    weights = network_params(params)
    if weights is None:
        raise TypeError(f"{type(params).__name__} holds no network weights (MlpParams)")
    meanings = network_meanings(params)
    if not sidecar and meanings != IDENTITY:
        raise ValueError("this network numbers its branches otherwise: it needs its sidecar")
    model = build_model(weights)
    dest = Path(path)
    tmp = dest.with_name(dest.name + ".tmp")
    tmp.write_bytes(model.SerializeToString())
    tmp.replace(dest)
    if sidecar:
        write_sidecar(
            dest,
            Sidecar(
                name=name or dest.stem, observation_kind=weights.observation, meanings=meanings
            ),
            weights.input_size,
            comment=f"Sidecar of {dest.name} (hil {__version__}): how hil feeds it and reads it.",
        )
    return dest
