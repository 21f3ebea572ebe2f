"""Reading and writing hil policy files: the float kind, and any policy file.

A hil policy file is a policy archive (`hil.policy.archive`) of kind ``float`` (this
module: layers ``w0, b0, w1, b1, ...`` in float32, ``y = x @ W + b``, Swish between
layers) or ``int8`` (`hil.policy.quantized_file`). ONNX files (``.onnx``, the
ML-Agents layout) are read by `hil.policy.onnx_policy`; `read_policy_file`
dispatches on the suffix and the ``kind``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.policy.archive import PolicyArchive, archive_meanings, read_archive, write_archive
from hil.policy.branch_words import IDENTITY, Relabelled
from hil.policy.errors import PolicyFileError
from hil.policy.network import OBSERVATION_KINDS, MlpParams, MlpPolicy
from hil.policy.protocol import Policy
from hil.policy.quantized import QuantizedPolicy
from hil.policy.quantized_file import read_quantized_params
from hil.tomltable import shown

__all__ = ["read_float_params", "read_policy_file", "write_float_policy"]


def write_float_policy(
    path: str | os.PathLike[str], params: MlpParams, meta: dict[str, Any] | None = None
) -> None:
    """Write float weights as a ``kind = float`` policy file.

    Args:
        path: Destination (``.npz``).
        params: The weights.
        meta: Extra metadata (name, provenance); ``observation`` is set from params.
    """
    arrays: dict[str, NDArray[Any]] = {}
    for i, (w, b) in enumerate(zip(params.weights, params.biases, strict=True)):
        arrays[f"w{i}"] = np.asarray(w, dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(b, dtype=np.float32)
    write_archive(path, "float", {**(meta or {}), "observation": params.observation}, arrays)


def read_float_params(source: str, archive: PolicyArchive) -> MlpParams:
    """Build `MlpParams` from a ``kind = float`` archive, checking every shape.

    Args:
        source: The file's name, for errors.
        archive: What `read_archive` returned.

    Returns:
        The weights.

    Raises:
        PolicyFileError: Missing layers, wrong dtypes or shapes.
    """
    arrays, meta = archive
    n_layers = sum(1 for name in arrays if name.startswith("w"))
    weights: list[NDArray[np.float32]] = []
    biases: list[NDArray[np.float32]] = []
    rows = OBSERVATION_KINDS[meta["observation"]]
    for i in range(n_layers):
        w, b = arrays.get(f"w{i}"), arrays.get(f"b{i}")
        if w is None or b is None:
            raise PolicyFileError(
                source,
                f"w{i}/b{i}",
                "layers w0, b0, w1, b1, ... without gaps",
                None,
                found_text="missing",
            )
        if w.dtype != np.float32 or b.dtype != np.float32:
            raise PolicyFileError(source, f"w{i}", "float32 arrays", str(w.dtype))
        if w.ndim != 2 or w.shape[0] != rows or b.shape != (w.shape[1],):
            raise PolicyFileError(
                source,
                f"w{i}",
                f"W({rows}, n) with b(n,)",
                None,
                found_text=f"W{w.shape} b{b.shape}",
            )
        rows = w.shape[1]
        weights.append(w)
        biases.append(b)
    if not weights or rows != 12:
        raise PolicyFileError(
            source,
            "layers",
            "a last layer with 12 outputs (4 branches x 3)",
            rows if weights else None,
        )
    if not all(np.isfinite(a).all() for a in (*weights, *biases)):
        raise PolicyFileError(source, "weights", "finite numbers", None, found_text="NaN or inf")
    return MlpParams(tuple(weights), tuple(biases), meta["observation"])


def read_policy_file(path: str | os.PathLike[str]) -> Policy:
    """Load any policy file: float or int8 ``.npz``, or ML-Agents ``.onnx``.

    Args:
        path: The file.

    Returns:
        A policy, named after the file's ``meta.name`` or its stem; a network whose
        ``meta.branches`` numbers its branches otherwise than hil (every version-1
        file) comes wrapped in `Relabelled`.

    Raises:
        PolicyFileError: The file is not a usable policy.
    """
    source = os.fspath(path)
    if source.endswith(".onnx"):
        from hil.policy.onnx_policy import load_onnx_policy  # onnxruntime only when asked

        return load_onnx_policy(source)
    kind, archive = read_archive(source)
    name = archive[1].get("name")
    if name is not None and not isinstance(name, str):
        raise PolicyFileError(source, "meta.name", "a string", None, found_text=shown(name))
    label = name or Path(source).stem
    network: Policy
    if kind == "float":
        network = MlpPolicy(read_float_params(source, archive), label)
    elif kind == "int8":
        network = QuantizedPolicy(read_quantized_params(source, archive), label)
    else:
        raise PolicyFileError(source, "kind", "'float' or 'int8'", kind)
    meanings = archive_meanings(source, archive[1])
    return network if meanings == IDENTITY else Relabelled(network, meanings)
