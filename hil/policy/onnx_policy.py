"""ONNX policies in the ML-Agents 1.x layout, run with onnxruntime (``--policy file.onnx``).

`load_onnx_policy` opens the file on the CPU with one thread, checks the graph
against the layout of `hil.policy.onnx_export` (inputs ``vector_observation[N, k]``
and ``action_masks[N, 12]``, output ``action[N, 12]``, all float; the constant
outputs, where present, must say discrete, memoryless, 12 actions, API version 2)
and reads the sidecar TOML (`hil.policy.onnx_sidecar`) for the observation kind, its
normalisation and the branch mapping. Any mismatch is one `PolicyFileError` naming
the file and what was expected.

`OnnxPolicy.act` feeds all-ones masks (every choice allowed), takes the arg-max of
each branch of ``action`` and maps it through the sidecar to an `Action`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import onnxruntime as ort  # type: ignore[import-untyped]
from numpy.typing import NDArray

from hil.core.command import Action
from hil.policy.errors import PolicyFileError
from hil.policy.network import BRANCH_SIZES, N_LOGITS, OBSERVATION_KINDS
from hil.policy.onnx_export import (
    ACTION,
    ACTION_MASKS,
    CONSTANT_OUTPUTS,
    VECTOR_OBSERVATION,
)
from hil.policy.onnx_sidecar import Sidecar, read_sidecar

__all__ = ["OnnxPolicy", "load_onnx_policy"]

F32 = NDArray[np.float32]
_FLOAT = "tensor(float)"


def _shape_text(shape: Sequence[object]) -> str:
    """``['batch', 3]`` → ``[batch, 3]`` (None, an unknown dimension, as ``?``)."""
    return "[" + ", ".join("?" if d is None else str(d) for d in shape) + "]"


class OnnxPolicy:
    """An ML-Agents 1.x ONNX network in the policy slot (greedy branches).

    Build it with `load_onnx_policy`, which checks the graph first.

    Attributes:
        path: The ONNX file.
        sidecar: The sidecar's settings (the paper's defaults if there was none).
    """

    def __init__(
        self,
        session: Any,
        path: str,
        sidecar: Sidecar,
        observation_kind: str,
        label: str,
    ) -> None:
        self._session = session
        self.path = path
        self.sidecar = sidecar
        self._kind = observation_kind
        self._label = label
        k = OBSERVATION_KINDS[observation_kind]
        self._offset = np.asarray(sidecar.offset or (0.0,) * k, dtype=np.float32)
        self._scale = np.asarray(sidecar.scale or (1.0,) * k, dtype=np.float32)
        self._identity = sidecar.is_identity
        self._masks = np.ones((1, N_LOGITS), dtype=np.float32)
        self._width = k
        self._table = sidecar.decode_table  # computed once: act runs per decision

    @property
    def name(self) -> str:
        """Name reported in summaries (the sidecar's ``name`` or the file's stem)."""
        return self._label

    @property
    def observation_kind(self) -> str:
        """``paper`` or ``extended``: what the controller must feed `act`."""
        return self._kind

    def log_probs(self, observations: F32, masks: F32 | None = None) -> F32:
        """Run the graph on a batch.

        Args:
            observations: ``(N, k)`` hil observations (the sidecar's normalisation is
                applied here).
            masks: ``(N, 12)`` of 0/1; None allows every choice.

        Returns:
            ``(N, 12)``: the graph's ``action``, per-branch log-probabilities in the
            network's own branch order.
        """
        obs = np.asarray(observations, dtype=np.float32).reshape(-1, self._width)
        if not self._identity:
            obs = (obs - self._offset) / self._scale
        if masks is None:
            masks = np.ones((obs.shape[0], N_LOGITS), dtype=np.float32)
        feeds = {VECTOR_OBSERVATION: obs, ACTION_MASKS: np.asarray(masks, dtype=np.float32)}
        out: F32 = self._session.run([ACTION], feeds)[0]
        return out

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation."""
        obs = np.asarray(observation, dtype=np.float32).reshape(1, self._width)
        if not self._identity:
            obs = (obs - self._offset) / self._scale
        out = self._session.run([ACTION], {VECTOR_OBSERVATION: obs, ACTION_MASKS: self._masks})
        choices = out[0].reshape(len(BRANCH_SIZES), 3).argmax(axis=1).tolist()
        fields = [0, 0, 0, 0]
        for (field, values), choice in zip(self._table, choices, strict=True):
            fields[field] = values[choice]
        return Action(*fields)


def _open_session(source: str) -> Any:
    """Open an onnxruntime session (CPU, one thread), or raise a one-line error."""
    if not os.path.exists(source):
        raise PolicyFileError(source, "", "an existing file", None, found_text="no such file")
    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 3  # errors only: ours are raised, not logged
    try:
        return ort.InferenceSession(source, options, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime's errors derive from Exception only
        reason = (str(exc).strip().splitlines() or [""])[0]
        reason = reason.rsplit(" : ", 1)[-1].strip()[:160]
        raise PolicyFileError(
            source,
            "",
            "an ONNX model that onnxruntime can load",
            None,
            found_text=f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__,
        ) from None


def _check_tensor(source: str, arg: Any, width: int, why: str, role: str) -> None:
    """Check one input or output: float, rank 2, batch free (or 1), last dim ``width``."""
    expected = f"float [N, {width}]{why}"
    shape = arg.shape
    found = f"{arg.type.removeprefix('tensor(').removesuffix(')')} {_shape_text(shape or [])}"
    if arg.type != _FLOAT:
        raise PolicyFileError(source, f"{role} {arg.name}", expected, None, found_text=found)
    if shape is None or len(shape) != 2:
        raise PolicyFileError(source, f"{role} {arg.name}", expected, None, found_text=found)
    batch, last = shape
    if (isinstance(batch, int) and batch != 1) or (last is not None and last != width):
        raise PolicyFileError(source, f"{role} {arg.name}", expected, None, found_text=found)
    if last is None and role == "input":
        raise PolicyFileError(source, f"{role} {arg.name}", expected, None, found_text=found)


def _observation_kind(
    source: str, width: object, sidecar: Sidecar, sidecar_source: str | None
) -> str:
    """Choose the observation kind: the sidecar's, checked against the graph's k."""
    if sidecar.observation_kind is not None:
        return sidecar.observation_kind
    for kind, k in OBSERVATION_KINDS.items():
        if k == width:
            return kind
    widths = " or ".join(f"{k} ({kind})" for kind, k in OBSERVATION_KINDS.items())
    where = f" (no kind in {sidecar_source})" if sidecar_source else " (no sidecar)"
    raise PolicyFileError(
        source,
        f"input {VECTOR_OBSERVATION}",
        f"float [N, k] with k = {widths}{where}",
        None,
        found_text=f"k = {width}",
    )


def _check_constants(source: str, session: Any, width: int) -> None:
    """Run the graph once; check ``action``'s shape and the constants present."""
    names = [o.name for o in session.get_outputs()]
    feeds = {
        VECTOR_OBSERVATION: np.zeros((1, width), dtype=np.float32),
        ACTION_MASKS: np.ones((1, N_LOGITS), dtype=np.float32),
    }
    try:
        values = dict(zip(names, session.run(names, feeds), strict=True))
    except Exception as exc:  # a graph that loads but cannot run
        reason = (str(exc).strip().splitlines() or [""])[0][:160]
        raise PolicyFileError(
            source, "", "a graph that runs", None, found_text=f"{type(exc).__name__}: {reason}"
        ) from None
    action = np.asarray(values[ACTION])
    if action.shape != (1, N_LOGITS) or action.dtype != np.float32:
        raise PolicyFileError(
            source,
            f"output {ACTION}",
            f"float [N, {N_LOGITS}] per-branch log-probabilities (ML-Agents 1.x)",
            None,
            found_text=f"{action.dtype} {list(action.shape)} for N = 1",
        )
    meaning = {
        "version_number": "(the ML-Agents 1.x layout)",
        "memory_size": "(a memoryless policy)",
        "is_continuous_control": "(discrete actions)",
        "action_output_shape": "(4 branches x 3)",
    }
    for name, value in CONSTANT_OUTPUTS.items():
        if name not in values:
            continue
        got = np.asarray(values[name]).ravel()
        if got.size != 1 or float(got[0]) != value:
            raise PolicyFileError(
                source,
                f"output {name}",
                f"[{value:g}] {meaning[name]}",
                None,
                found_text=str(got.tolist()),
            )


def load_onnx_policy(path: str) -> OnnxPolicy:
    """Open an ML-Agents 1.x ONNX policy and its sidecar, checking both.

    Args:
        path: The ``.onnx`` file; its sidecar is ``<path>.toml`` (optional).

    Returns:
        The policy, named after the sidecar's ``name`` or the file's stem.

    Raises:
        PolicyFileError: The file is missing or not ONNX; the graph lacks the
            expected inputs and outputs or has other types or shapes; k does not
            match the observation kind; the sidecar is invalid.
    """
    source = os.fspath(path)
    session = _open_session(source)
    sidecar, sidecar_source = read_sidecar(source)

    inputs = {i.name: i for i in session.get_inputs()}
    outputs = {o.name: o for o in session.get_outputs()}
    wanted_inputs = (VECTOR_OBSERVATION, ACTION_MASKS)
    if set(inputs) != set(wanted_inputs):
        raise PolicyFileError(
            source,
            "inputs",
            f"exactly {VECTOR_OBSERVATION}[N, k] and {ACTION_MASKS}[N, {N_LOGITS}] (ML-Agents 1.x)",
            None,
            found_text=", ".join(f"{n}{_shape_text(a.shape or [])}" for n, a in inputs.items())
            or "none",
        )
    if ACTION not in outputs:
        raise PolicyFileError(
            source,
            "outputs",
            f"an output {ACTION}[N, {N_LOGITS}] (ML-Agents 1.x)",
            None,
            found_text=", ".join(outputs) or "none",
        )

    obs_arg = inputs[VECTOR_OBSERVATION]
    shape = obs_arg.shape or []
    width = shape[1] if len(shape) == 2 else None
    kind = _observation_kind(source, width, sidecar, sidecar_source)
    k = OBSERVATION_KINDS[kind]
    because = f" (kind {kind!r} from {sidecar_source})" if sidecar.observation_kind else ""
    _check_tensor(source, obs_arg, k, because, "input")
    _check_tensor(source, inputs[ACTION_MASKS], N_LOGITS, "", "input")
    _check_tensor(source, outputs[ACTION], N_LOGITS, "", "output")
    if sidecar_source is not None:
        for key, vector in (("offset", sidecar.offset), ("scale", sidecar.scale)):
            if vector is not None and len(vector) != k:
                raise PolicyFileError(
                    sidecar_source,
                    f"[observation] {key}",
                    f"a list of {k} numbers (the graph's k)",
                    list(vector),
                )
    _check_constants(source, session, k)
    label = sidecar.name or Path(source).stem
    return OnnxPolicy(session, source, sidecar, kind, label)
