"""The int8 policy file: a `hil.policy.quantized` network in a policy archive.

The ``kind = int8`` form (`hil.policy.archive`; ``L`` layers, ``C`` output
channels in all, ``k`` inputs):

``layout`` int32 ``(L + 1,)``
    The widths, ``[k, h1, ..., 12]``.
``mask`` uint8
    `numpy.packbits` of ``W != 0`` over every layer, each ``(in, out)`` row-major.
``values`` int8
    The nonzero weight codes, in mask order.
``channels`` int32 ``(3, C)``
    Per output channel: bias, multiplier, shift.
``swish`` int32 ``(L - 1,)``
    The exponent ``m`` of each hidden layer (``3..40``).
``scales`` float64 ``(k + 1,)``
    The input scales, then the logit scale (what one logit unit is worth). Only the
    input scales are used at inference; `QuantizedParams.dequantized` needs both.
"""

from __future__ import annotations

import itertools
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.policy.archive import PolicyArchive, write_archive
from hil.policy.errors import PolicyFileError
from hil.policy.int_kernels import SWISH_EXPONENTS
from hil.policy.network import N_LOGITS, OBSERVATION_KINDS
from hil.policy.quantized import QuantizedLayer, QuantizedParams

__all__ = ["archive_arrays", "encoded_size", "read_quantized_params", "write_quantized_policy"]


def archive_arrays(params: QuantizedParams) -> dict[str, NDArray[Any]]:
    """The arrays of a ``kind = int8`` file (module docstring).

    Args:
        params: The network.

    Returns:
        Arrays by name, for `hil.policy.archive.write_archive`.
    """
    layers = params.layers
    widths = [params.input_size, *(layer.out_size for layer in layers)]
    weights = [layer.weight for layer in layers]
    return {
        "layout": np.array(widths, dtype=np.int32),
        "mask": np.packbits(np.concatenate([(w != 0).ravel() for w in weights])),
        "values": np.concatenate([w[w != 0] for w in weights]).astype(np.int8),
        "channels": np.stack(
            [
                np.concatenate([layer.bias for layer in layers]),
                np.concatenate([layer.multiplier for layer in layers]),
                np.concatenate([layer.shift for layer in layers]),
            ]
        ).astype(np.int32),
        "swish": np.array([layer.swish for layer in layers[:-1]], dtype=np.int32),
        "scales": np.concatenate([params.input_scale, [params.logit_scale]]).astype(np.float64),
    }


def write_quantized_policy(
    path: str | os.PathLike[str], params: QuantizedParams, meta: dict[str, Any] | None = None
) -> None:
    """Write an int8 network as a ``kind = int8`` policy file, atomically.

    Args:
        path: Destination (``.npz``).
        params: The network.
        meta: Extra metadata (name, provenance); ``observation`` is set from params.
    """
    write_archive(
        path, "int8", {**(meta or {}), "observation": params.observation}, archive_arrays(params)
    )


def encoded_size(params: QuantizedParams, meta: dict[str, Any] | None = None) -> int:
    """Bytes that `write_quantized_policy` would write for these arguments."""
    with tempfile.TemporaryDirectory(prefix="hil-int8-") as tmp:
        path = Path(tmp) / "policy.npz"
        write_quantized_policy(path, params, meta)
        return path.stat().st_size


def _array(
    source: str, arrays: dict[str, NDArray[Any]], key: str, dtype: type, shape: str, ndim: int
) -> NDArray[Any]:
    """The array ``key`` with its dtype and number of dimensions checked."""
    a = arrays.get(key)
    if a is None:
        raise PolicyFileError(
            source, key, f"a {np.dtype(dtype)} array {shape}", None, found_text="missing"
        )
    if a.dtype != dtype or a.ndim != ndim:
        raise PolicyFileError(
            source,
            key,
            f"a {np.dtype(dtype)} array {shape}",
            None,
            found_text=f"{a.dtype} {a.shape}",
        )
    return a


def read_quantized_params(source: str, archive: PolicyArchive) -> QuantizedParams:
    """Build `QuantizedParams` from a ``kind = int8`` archive, checking every array.

    Args:
        source: The file's name, for errors.
        archive: What `hil.policy.archive.read_archive` returned.

    Returns:
        The network.

    Raises:
        PolicyFileError: A missing array, a wrong dtype or shape, or values outside
            their ranges; the message names the key and what was expected.
    """
    arrays, meta = archive
    observation = meta["observation"]
    k = OBSERVATION_KINDS[observation]
    layout = _array(source, arrays, "layout", np.int32, f"[{k}, widths..., {N_LOGITS}]", 1)
    widths = [int(v) for v in layout]
    if len(widths) < 2 or widths[0] != k or widths[-1] != N_LOGITS or min(widths) < 1:
        raise PolicyFileError(
            source, "layout", f"[{k}, widths >= 1..., {N_LOGITS}]", layout.tolist()
        )
    n_layers = len(widths) - 1
    n_weights = sum(a * b for a, b in itertools.pairwise(widths))
    n_channels = sum(widths[1:])
    mask = _array(source, arrays, "mask", np.uint8, f"({(n_weights + 7) // 8},)", 1)
    if mask.shape != ((n_weights + 7) // 8,):
        raise PolicyFileError(
            source, "mask", f"{(n_weights + 7) // 8} bytes for {n_weights} weights", mask.size
        )
    bits = np.unpackbits(mask, count=n_weights).astype(bool)
    if np.unpackbits(mask)[n_weights:].any():
        raise PolicyFileError(source, "mask", "zero padding bits", None, found_text="set bits")
    nnz = int(bits.sum())
    values = _array(source, arrays, "values", np.int8, f"({nnz},) nonzero codes", 1)
    if values.shape != (nnz,) or not (values != 0).all() or (values == -128).any():
        raise PolicyFileError(
            source,
            "values",
            f"{nnz} codes in -127..127, none 0 (one per mask bit)",
            None,
            found_text=f"{values.size} values",
        )
    channels = _array(source, arrays, "channels", np.int32, f"(3, {n_channels})", 2)
    if channels.shape != (3, n_channels):
        raise PolicyFileError(source, "channels", f"shape (3, {n_channels})", channels.shape)
    swish = _array(source, arrays, "swish", np.int32, f"({n_layers - 1},)", 1)
    lo, hi = SWISH_EXPONENTS[0], SWISH_EXPONENTS[-1]
    if swish.shape != (n_layers - 1,) or ((swish < lo) | (swish > hi)).any():
        raise PolicyFileError(
            source, "swish", f"{n_layers - 1} exponents in {lo}..{hi}", swish.tolist()
        )
    scales = _array(source, arrays, "scales", np.float64, f"({k + 1},)", 1)
    if scales.shape != (k + 1,) or not (np.isfinite(scales) & (scales > 0)).all():
        raise PolicyFileError(
            source, "scales", f"{k + 1} finite numbers > 0", None, found_text=f"{scales.tolist()}"
        )

    dense = np.zeros(n_weights, dtype=np.int8)
    dense[bits] = values
    layers: list[QuantizedLayer] = []
    w_at = c_at = 0
    try:
        for i in range(n_layers):
            n_in, n_out = widths[i], widths[i + 1]
            weight = dense[w_at : w_at + n_in * n_out].reshape(n_in, n_out)
            bias, mult, shift = (channels[r, c_at : c_at + n_out].copy() for r in range(3))
            exponent = int(swish[i]) if i < n_layers - 1 else None
            layers.append(QuantizedLayer(weight, bias, mult, shift, exponent))
            w_at += n_in * n_out
            c_at += n_out
        return QuantizedParams(tuple(layers), scales[:k].copy(), float(scales[-1]), observation)
    except ValueError as exc:
        raise PolicyFileError(
            source,
            "channels",
            "multipliers in [2^14, 2^15), shifts 1..62 and a worst case within 2^53",
            None,
            found_text=str(exc),
        ) from None
