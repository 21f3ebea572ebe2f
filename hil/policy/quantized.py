"""The int8 policy: pruned int8 weights and a forward pass in integer arithmetic.

Everything between the observation and the four branch choices is integer
arithmetic with one definition, so the same observation gives the same logits, bit
for bit, on any machine:

1. **Input.** Each observation component ``x_k`` becomes an int16 code
   ``q_k = clamp(round_half_even(x_k / s_k), ±32767)`` with a per-component scale
   ``s_k`` (a NaN gives code 0): one IEEE division and one rounding, exact everywhere.
2. **Layers.** Layer ``l`` holds int8 weight codes ``W`` (``-127..127``, 0 where
   pruned), int32 biases ``b`` and, per output channel ``c``, a multiplier ``M_c`` in
   ``[2^14, 2^15)`` and a right shift ``n_c``: ``acc = a @ W + b``, then
   ``y = (acc · M_c + 2^(n_c - 1)) >> n_c`` (a floor shift: round half up). The
   per-output-channel weight scales and the activation scales are folded into ``M``
   and ``n`` when quantizing; no float is used from here on.
3. **Swish.** In a hidden layer ``p = clamp(y, -32768, 32767)`` is the pre-activation
   in units of ``2^-m`` (an exponent per layer) and the activation, in the same units,
   is ``a = (p · σ(p) + 2^14) >> 15``: ``σ`` in Q15 from `SIGMOID_Q15` (257 fixed
   integers, σ at ``x = -16, -15.875, ..., 16``) interpolated linearly in integers
   between entries. Per layer that is one table over the int16 domain, built at load
   time from integers only.
4. **Output.** The last layer's ``y`` are the 12 int32 logits (one common scale). Each
   branch takes the arg-max of its three logits; a tie goes to the lowest index (0,
   "none", wins ties).

`QuantizedPolicy.logits_int` computes this definition in int64 numpy. The
one-observation path of `QuantizedPolicy.act` computes the same integers through
float64 matrix products, which BLAS makes several times faster than numpy's integer
loops: each channel's multiplier, shift and rounding offset are folded into the
float64 matrices as exact dyadic numbers (multiples of ``2^-n_c``), and
`QuantizedParams` refuses parameters whose worst-case intermediate could reach
``2^53 · 2^-n_c``, so every product and partial sum is exact in any summation order
and the result is the integer definition's (tests check both against a pure-Python
reference).

File form (``kind = int8``, `hil.policy.policyfile`; ``L`` layers, ``C`` output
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

import functools
import itertools
import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.core.command import Action
from hil.policy.errors import PolicyFileError
from hil.policy.network import BRANCH_SIZES, N_LOGITS, OBSERVATION_KINDS, MlpParams
from hil.policy.policyfile import PolicyArchive, write_archive

__all__ = [
    "INPUT_MAX",
    "SIGMOID_Q15",
    "SWISH_EXPONENTS",
    "WEIGHT_MAX",
    "QuantizedLayer",
    "QuantizedParams",
    "QuantizedPolicy",
    "archive_arrays",
    "drop_dead_units",
    "encoded_size",
    "fixed_point",
    "quantize_mlp",
    "read_quantized_params",
    "swish_codes",
    "swish_exponent",
    "write_quantized_policy",
]

I8 = NDArray[np.int8]
I32 = NDArray[np.int32]
I64 = NDArray[np.int64]
F64 = NDArray[np.float64]

#: Largest input code (int16, symmetric).
INPUT_MAX = 32767
#: Largest weight code (int8, symmetric: -127..127).
WEIGHT_MAX = 127
#: Pre-activation codes (int16).
_PRE_MIN, _PRE_MAX = -32768, 32767
#: Allowed Swish exponents: the pre-activation unit is 2^-m.
SWISH_EXPONENTS = range(3, 41)
#: Multipliers are normalised into ``[2^14, 2^15)``.
_MULT_BITS = 15
_MULT_LO, _MULT_HI = 1 << (_MULT_BITS - 1), 1 << _MULT_BITS
_SHIFT_MAX = 62
#: Integers below this are exact in float64.
_EXACT = 1 << 53
_INT32_MAX = (1 << 31) - 1

#: ``round(2^15 · σ(x))`` at ``x = (i - 128) / 8``, i = 0..256 (σ the logistic
#: function). Written out rather than computed, so that no machine's ``exp`` decides a
#: rounding (every value is at least 0.0008 away from a half).
SIGMOID_Q15: tuple[int, ...] = (
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    0,
    1,
    1,
    1,
    1,
    1,
    1,
    1,
    1,
    1,
    2,
    2,
    2,
    2,
    3,
    3,
    4,
    4,
    5,
    5,
    6,
    7,
    8,
    9,
    10,
    11,
    12,
    14,
    16,
    18,
    21,
    23,
    26,
    30,
    34,
    38,
    43,
    49,
    56,
    63,
    72,
    81,
    92,
    104,
    118,
    133,
    151,
    171,
    194,
    219,
    248,
    281,
    318,
    360,
    407,
    461,
    521,
    589,
    666,
    753,
    851,
    961,
    1084,
    1223,
    1379,
    1554,
    1750,
    1969,
    2213,
    2486,
    2789,
    3124,
    3496,
    3906,
    4357,
    4851,
    5391,
    5978,
    6613,
    7297,
    8031,
    8813,
    9641,
    10513,
    11424,
    12371,
    13348,
    14347,
    15361,
    16384,
    17407,
    18421,
    19420,
    20397,
    21344,
    22255,
    23127,
    23955,
    24737,
    25471,
    26155,
    26790,
    27377,
    27917,
    28411,
    28862,
    29272,
    29644,
    29979,
    30282,
    30555,
    30799,
    31018,
    31214,
    31389,
    31545,
    31684,
    31807,
    31917,
    32015,
    32102,
    32179,
    32247,
    32307,
    32361,
    32408,
    32450,
    32487,
    32520,
    32549,
    32574,
    32597,
    32617,
    32635,
    32650,
    32664,
    32676,
    32687,
    32696,
    32705,
    32712,
    32719,
    32725,
    32730,
    32734,
    32738,
    32742,
    32745,
    32747,
    32750,
    32752,
    32754,
    32756,
    32757,
    32758,
    32759,
    32760,
    32761,
    32762,
    32763,
    32763,
    32764,
    32764,
    32765,
    32765,
    32766,
    32766,
    32766,
    32766,
    32767,
    32767,
    32767,
    32767,
    32767,
    32767,
    32767,
    32767,
    32767,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
    32768,
)
#: Entries of `SIGMOID_Q15` per unit of x: 8, so the pre-activation unit 2^-m spans
#: 2^(m - 3) codes per entry.
_SIGMOID_STEP_BITS = 3


def swish_codes(p: NDArray[np.integer], m: int) -> I64:
    """The integer Swish: activation codes for pre-activation codes ``p`` (unit 2^-m).

    Args:
        p: Pre-activation codes (any int array, int16 range).
        m: The layer's exponent, in `SWISH_EXPONENTS`.

    Returns:
        ``a = (p · σ_q15(p) + 2^14) >> 15``, int64, same shape as ``p``.
    """
    table = np.asarray(SIGMOID_Q15, dtype=np.int64)
    k = m - _SIGMOID_STEP_BITS
    p = np.asarray(p, dtype=np.int64)
    seg = (p >> k) + 128
    inside = np.clip(seg, 0, len(table) - 2)
    lo, hi = table[inside], table[inside + 1]
    frac = p - ((p >> k) << k)
    half = (1 << (k - 1)) if k > 0 else 0
    sigma = lo + (((hi - lo) * frac + half) >> k)
    sigma = np.where(seg < 0, table[0], np.where(seg > len(table) - 2, table[-1], sigma))
    out: I64 = (p * sigma + (1 << 14)) >> 15
    return out


@functools.cache
def _swish_table(m: int) -> I64:
    """`swish_codes` of every int16 pre-activation code, indexed by code + 32768."""
    table = swish_codes(np.arange(_PRE_MIN, _PRE_MAX + 1, dtype=np.int64), m)
    table.setflags(write=False)
    return table


@functools.cache
def _swish_table_f64(m: int) -> F64:
    """`_swish_table` as float64 (exact: |codes| < 2^15), for the fast path."""
    table = _swish_table(m).astype(np.float64)
    table.setflags(write=False)
    return table


def swish_exponent(peak: float) -> int:
    """The exponent ``m`` whose int16 codes (unit 2^-m) reach ``peak``.

    Args:
        peak: The largest pre-activation magnitude to represent.

    Returns:
        The largest ``m`` of `SWISH_EXPONENTS` with ``32767 · 2^-m >= peak``.
    """
    if not peak > 0 or not math.isfinite(peak):
        return SWISH_EXPONENTS[-1] if peak == 0 else SWISH_EXPONENTS[0]
    m = math.floor(math.log2(_PRE_MAX / peak))
    return min(max(m, SWISH_EXPONENTS[0]), SWISH_EXPONENTS[-1])


def fixed_point(real: float) -> tuple[int, int]:
    """Write a positive real multiplier as ``M · 2^-n`` with ``M`` in ``[2^14, 2^15)``.

    Args:
        real: The multiplier, > 0.

    Returns:
        ``(M, n)`` with ``1 <= n <= 62``.

    Raises:
        ValueError: ``real`` is not positive or needs a shift outside ``1..62``.
    """
    if not (real > 0 and math.isfinite(real)):
        raise ValueError(f"multiplier {real!r}, expected a finite number > 0")
    frac, exp = math.frexp(real)  # real = frac · 2^exp, frac in [0.5, 1)
    m = round(frac * _MULT_HI)
    if m == _MULT_HI:
        m, exp = m // 2, exp + 1
    n = _MULT_BITS - exp
    if not 1 <= n <= _SHIFT_MAX:
        raise ValueError(f"multiplier {real!r} needs a shift of {n}, expected 1..{_SHIFT_MAX}")
    return m, n


@dataclass(frozen=True, slots=True, eq=False)
class QuantizedLayer:
    """One layer's integers.

    Attributes:
        weight: ``(in, out)`` int8 codes in ``-127..127``, 0 where pruned.
        bias: ``(out,)`` int32, in accumulator units.
        multiplier: ``(out,)`` int32 in ``[2^14, 2^15)``.
        shift: ``(out,)`` int32 in ``1..62``.
        swish: The exponent ``m`` of a hidden layer (its Swish); None for the last.
    """

    weight: I8
    bias: I32
    multiplier: I32
    shift: I32
    swish: int | None

    def __post_init__(self) -> None:
        w = self.weight
        if w.dtype != np.int8 or w.ndim != 2:
            raise ValueError(f"weight: {w.dtype}{w.shape}, expected a 2-d int8 array")
        n_out = w.shape[1]
        for name in ("bias", "multiplier", "shift"):
            a = getattr(self, name)
            if a.dtype != np.int32 or a.shape != (n_out,):
                raise ValueError(f"{name}: {a.dtype}{a.shape}, expected int32 ({n_out},)")
        if (w == -128).any():
            raise ValueError("weight: code -128, expected codes in -127..127")
        if ((self.multiplier < _MULT_LO) | (self.multiplier >= _MULT_HI)).any():
            raise ValueError(f"multiplier: expected values in [{_MULT_LO}, {_MULT_HI})")
        if ((self.shift < 1) | (self.shift > _SHIFT_MAX)).any():
            raise ValueError(f"shift: expected values in 1..{_SHIFT_MAX}")
        if self.swish is not None and self.swish not in SWISH_EXPONENTS:
            raise ValueError(
                f"swish exponent {self.swish}, expected {SWISH_EXPONENTS[0]}..{SWISH_EXPONENTS[-1]}"
            )

    @property
    def out_size(self) -> int:
        """Output channels."""
        return int(self.weight.shape[1])


@dataclass(frozen=True, slots=True, eq=False)
class QuantizedParams:
    """A whole int8 network.

    Attributes:
        layers: Hidden layers (with a Swish exponent), then the output layer.
        input_scale: ``(k,)`` float64 > 0, the unit of each input code.
        logit_scale: What one logit unit is worth (for `dequantized`).
        observation: ``paper`` or ``extended``.
    """

    layers: tuple[QuantizedLayer, ...]
    input_scale: F64
    logit_scale: float
    observation: str = "paper"

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATION_KINDS:
            raise ValueError(
                f"observation={self.observation!r}, expected one of {sorted(OBSERVATION_KINDS)}"
            )
        k = OBSERVATION_KINDS[self.observation]
        s = self.input_scale
        if s.dtype != np.float64 or s.shape != (k,) or not (np.isfinite(s) & (s > 0)).all():
            raise ValueError(f"input_scale: {s.dtype}{s.shape}, expected ({k},) finite > 0")
        if not self.layers:
            raise ValueError("layers: expected at least one layer")
        if not (self.logit_scale > 0 and math.isfinite(self.logit_scale)):
            raise ValueError(f"logit_scale={self.logit_scale!r}, expected a finite number > 0")
        rows = k
        amax = INPUT_MAX
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if layer.weight.shape[0] != rows:
                raise ValueError(f"layer {i}: {layer.weight.shape[0]} inputs, expected {rows}")
            if (layer.swish is None) != (i == last):
                raise ValueError(f"layer {i}: a Swish exponent belongs to hidden layers only")
            _check_bounds(i, layer, amax)
            rows = layer.out_size
            if layer.swish is not None:
                amax = int(np.abs(_swish_table(layer.swish)).max())
        if rows != N_LOGITS:
            raise ValueError(f"last layer has {rows} outputs, expected {N_LOGITS}")

    @property
    def input_size(self) -> int:
        """Length of the observation vector."""
        return OBSERVATION_KINDS[self.observation]

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        """Widths of the hidden layers."""
        return tuple(layer.out_size for layer in self.layers[:-1])

    @property
    def weight_count(self) -> int:
        """Weights of the dense layers, pruned or not."""
        return sum(int(layer.weight.size) for layer in self.layers)

    @property
    def nonzero_count(self) -> int:
        """Weights left after pruning."""
        return sum(int(np.count_nonzero(layer.weight)) for layer in self.layers)

    @property
    def sparsity(self) -> float:
        """Fraction of the weights that are zero."""
        return 1.0 - self.nonzero_count / self.weight_count

    def equals(self, other: QuantizedParams) -> bool:
        """Whether two networks hold the same integers, scales and observation kind."""
        if (
            self.observation != other.observation
            or len(self.layers) != len(other.layers)
            or self.logit_scale != other.logit_scale
            or not np.array_equal(self.input_scale, other.input_scale)
        ):
            return False
        for a, b in zip(self.layers, other.layers, strict=True):
            if a.swish != b.swish:
                return False
            pairs: list[tuple[NDArray[Any], NDArray[Any]]] = [
                (a.weight, b.weight),
                (a.bias, b.bias),
                (a.multiplier, b.multiplier),
                (a.shift, b.shift),
            ]
            if not all(x.shape == y.shape and np.array_equal(x, y) for x, y in pairs):
                return False
        return True

    def dequantized(self) -> MlpParams:
        """The float network these integers stand for (exact Swish, no rounding).

        Returns:
            Float32 weights in the `MlpParams` convention (``y = x @ W + b``).
        """
        weights: list[NDArray[np.float32]] = []
        biases: list[NDArray[np.float32]] = []
        s_in = self.input_scale
        for layer in self.layers:
            # y ≈ acc · ratio, in units of s_out; acc = codes @ W + b, codes = x / s_in.
            s_out = self.logit_scale if layer.swish is None else 2.0**-layer.swish
            ratio = layer.multiplier * np.exp2(-layer.shift.astype(np.float64))
            w = layer.weight.astype(np.float64) * (s_out * ratio)[None, :] / s_in[:, None]
            weights.append(w.astype(np.float32))
            biases.append((s_out * ratio * layer.bias).astype(np.float32))
            s_in = np.full(layer.out_size, s_out)
        return MlpParams(tuple(weights), tuple(biases), self.observation)


def _check_bounds(i: int, layer: QuantizedLayer, amax: int) -> None:
    """Refuse a layer whose worst case leaves exact float64 (or int32, for logits)."""
    worst_acc = np.abs(layer.weight.astype(np.int64)).sum(axis=0) * amax + np.abs(
        layer.bias.astype(np.int64)
    )
    hidden = layer.swish is not None
    # Python ints: the worst case may exceed int64 before it is refused.
    for c in range(layer.out_size):
        shift = int(layer.shift[c])
        offset = (1 << (shift - 1)) + ((-_PRE_MIN + 1) << shift if hidden else 0)
        top = int(worst_acc[c]) * int(layer.multiplier[c]) + offset
        if top >= _EXACT:
            raise ValueError(f"layer {i} channel {c}: worst case {top} reaches 2^53")
        if not hidden and top >> shift > _INT32_MAX:
            raise ValueError(f"layer {i} channel {c}: a logit may leave int32")


def _input_codes(params: QuantizedParams, observations: NDArray[Any]) -> I64:
    """Step 1: ``(N, k)`` observations → int16-range codes (NaN → 0)."""
    x = np.asarray(observations, dtype=np.float64)
    q = np.rint(x / params.input_scale)
    q = np.nan_to_num(q, nan=0.0, posinf=INPUT_MAX, neginf=-INPUT_MAX)
    return np.clip(q, -INPUT_MAX, INPUT_MAX).astype(np.int64)


def _logits_int(params: QuantizedParams, observations: NDArray[Any]) -> I32:
    """The integer definition (module docstring), in int64 numpy."""
    a = _input_codes(params, observations)
    y = a
    for layer in params.layers:
        acc = a @ layer.weight.astype(np.int64) + layer.bias.astype(np.int64)
        offset = np.left_shift(np.int64(1), layer.shift.astype(np.int64) - 1)
        y = (acc * layer.multiplier.astype(np.int64) + offset) >> layer.shift
        if layer.swish is not None:
            a = _swish_table(layer.swish)[np.clip(y, _PRE_MIN, _PRE_MAX) - _PRE_MIN]
    return y.astype(np.int32)


def _logit_scale(
    w_eff: F64, w_scale: F64, live: NDArray[np.bool_], bias: NDArray[np.floating]
) -> float:
    """The common unit of the 12 logits.

    The finest live channel's weight scale (no channel loses resolution), coarsened
    where needed so that every multiplier stays below 2^13 and the worst logit (the
    inputs at their largest code) inside int32.
    """
    if live.any():
        scale = max(float(w_scale[live].min()), float(w_scale[live].max()) / 2.0**13)
    else:
        scale = 2.0**-16
    worst_real = (np.abs(w_eff).sum(axis=0) * INPUT_MAX + np.abs(bias.astype(np.float64))).max()
    return max(scale, 2.0 * float(worst_real) / 2.0**31)


def quantize_mlp(
    params: MlpParams, input_scale: NDArray[np.floating], exponents: Sequence[int]
) -> QuantizedParams:
    """Quantize float weights: per-output-channel symmetric int8, int32 biases.

    Zeros stay zeros (pruned weights are not brought back); a weight that rounds to
    code 0 is pruned too. Each layer's input unit is folded into its weights before
    the per-channel scale is chosen, so the first layer's scale covers the inputs'
    ranges.

    Args:
        params: The float network (pruned or not).
        input_scale: ``(k,)`` unit of each input code.
        exponents: The Swish exponent ``m`` of each hidden layer (`swish_exponent`).

    Returns:
        The integer network.

    Raises:
        ValueError: Mismatched exponents, or a network whose integers leave the exact
            range.
    """
    if len(exponents) != len(params.weights) - 1:
        raise ValueError(f"{len(exponents)} Swish exponents, expected {len(params.weights) - 1}")
    scale0 = np.asarray(input_scale, dtype=np.float64).copy()
    s_in = scale0
    layers: list[QuantizedLayer] = []
    last = len(params.weights) - 1
    logit_scale = 1.0
    for i, (w_f, b_f) in enumerate(zip(params.weights, params.biases, strict=True)):
        w_eff = w_f.astype(np.float64) * s_in[:, None]  # the weights on input codes
        peak = np.abs(w_eff).max(axis=0)
        live = peak > 0
        w_scale = np.where(live, peak, 1.0) / WEIGHT_MAX
        swish = int(exponents[i]) if i < last else None
        if swish is not None:
            s_out = 2.0**-swish
        else:
            s_out = logit_scale = _logit_scale(w_eff, w_scale, live, b_f)
        # A column far below the output unit contributes nothing: prune it. An empty
        # column takes the output unit as its scale, so that its bias keeps its
        # resolution (its unit is then constant).
        live &= w_scale / s_out >= 2.0**-40
        w_scale = np.where(live, w_scale, s_out)
        w_q = np.clip(np.rint(w_eff / w_scale), -WEIGHT_MAX, WEIGHT_MAX).astype(np.int8)
        w_q[:, ~live] = 0
        mults, shifts = zip(*(fixed_point(float(s) / s_out) for s in w_scale), strict=True)
        mult = np.asarray(mults, dtype=np.int32)
        shift = np.asarray(shifts, dtype=np.int32)
        ratio = mult * np.exp2(-shift.astype(np.float64))
        b_q = np.rint(b_f.astype(np.float64) / (s_out * ratio))
        if (np.abs(b_q) > _INT32_MAX).any():
            raise ValueError(f"layer {i}: a bias leaves int32")
        layers.append(QuantizedLayer(w_q, b_q.astype(np.int32), mult, shift, swish))
        s_in = np.full(w_q.shape[1], s_out)
    return QuantizedParams(drop_dead_units(tuple(layers)), scale0, logit_scale, params.observation)


def _pre_code_constant(layer: QuantizedLayer, j: int) -> int:
    """The pre-activation code of unit ``j`` when all its weights are zero."""
    shift = int(layer.shift[j])
    y = (int(layer.bias[j]) * int(layer.multiplier[j]) + (1 << (shift - 1))) >> shift
    return min(max(y, _PRE_MIN), _PRE_MAX)


def _select(layer: QuantizedLayer, keep: NDArray[np.bool_], *, rows: bool) -> QuantizedLayer:
    """The layer with only the ``keep`` input rows (or output columns)."""
    if rows:
        return QuantizedLayer(
            layer.weight[keep], layer.bias, layer.multiplier, layer.shift, layer.swish
        )
    return QuantizedLayer(
        layer.weight[:, keep],
        layer.bias[keep],
        layer.multiplier[keep],
        layer.shift[keep],
        layer.swish,
    )


def drop_dead_units(layers: tuple[QuantizedLayer, ...]) -> tuple[QuantizedLayer, ...]:
    """Remove hidden units that pruning left without inputs or outputs, exactly.

    A unit with no nonzero outgoing weight changes nothing; one with no nonzero
    incoming weight has a constant activation code, whose contribution is added to
    the next layer's biases (integers: the logits do not change). Repeated until no
    unit is dead; every hidden layer keeps at least one unit.

    Args:
        layers: The network's layers.

    Returns:
        The layers without the dead units.

    Raises:
        ValueError: A folded bias would leave int32.
    """
    out = list(layers)
    changed = True
    while changed:
        changed = False
        for i in range(len(out) - 1):
            layer, nxt = out[i], out[i + 1]
            if layer.swish is None:  # pragma: no cover - only the last layer has none
                continue
            no_out = ~(nxt.weight != 0).any(axis=1)
            no_in = ~(layer.weight != 0).any(axis=0)
            dead = no_out | no_in
            if not dead.any():
                continue
            if dead.all():  # keep one unit so that the shapes stay valid
                dead[int(np.argmin(no_out))] = False
                if not dead.any():
                    continue
            bias = nxt.bias.astype(np.int64)
            for j in np.flatnonzero(dead & no_in & ~no_out):
                code = int(_swish_table(layer.swish)[_pre_code_constant(layer, int(j)) - _PRE_MIN])
                bias = bias + code * nxt.weight[j].astype(np.int64)
            if (np.abs(bias) > _INT32_MAX).any():
                raise ValueError(f"layer {i + 1}: a folded bias leaves int32")
            keep = ~dead
            out[i] = _select(layer, keep, rows=False)
            nxt = QuantizedLayer(
                nxt.weight, bias.astype(np.int32), nxt.multiplier, nxt.shift, nxt.swish
            )
            out[i + 1] = _select(nxt, keep, rows=True)
            changed = True
    return tuple(out)


class QuantizedPolicy:
    """An int8 network in the policy slot (greedy branches, ties to the lowest index).

    Thread-safe: `act` keeps no state between calls.

    Attributes:
        params: The integers.
        label: Name reported in summaries and logs.
    """

    __slots__ = ("_first", "_rest", "_scale", "label", "params")

    def __init__(self, params: QuantizedParams, label: str = "int8") -> None:
        self.params = params
        self.label = label
        # The input gets a trailing 1 (scale 1: its code stays 1) that carries the
        # first layer's bias row.
        self._scale = np.append(params.input_scale, 1.0)
        folded = [_fold(layer) for layer in params.layers]
        mat, offset, table = folded[0]
        self._first = (np.vstack([mat, offset[None, :]]), table)
        self._rest = tuple(folded[1:])

    @property
    def name(self) -> str:
        """Name reported in summaries."""
        return self.label

    @property
    def observation_kind(self) -> str:
        """``paper`` or ``extended``: what the controller must feed `act`."""
        return self.params.observation

    def logits_int(self, observations: NDArray[Any]) -> I32:
        """``(N, k)`` observations → ``(N, 12)`` int32 logits (the integer definition)."""
        obs = np.asarray(observations, dtype=np.float64)
        if obs.ndim != 2 or obs.shape[1] != self.params.input_size:
            raise ValueError(f"observations {obs.shape}, expected (N, {self.params.input_size})")
        return _logits_int(self.params, obs)

    def greedy(self, observations: NDArray[Any]) -> NDArray[np.int64]:
        """``(N, k)`` observations → ``(N, 4)`` branch choices."""
        logits = self.logits_int(observations)
        choices: NDArray[np.int64] = logits.reshape(len(logits), len(BRANCH_SIZES), 3).argmax(
            axis=2
        )
        return choices

    def logits_one(self, observation: Sequence[float]) -> I32:
        """One observation's 12 logits by the fast path (equal to `logits_int`)."""
        return self._logits_fast(observation).astype(np.int32)

    def _logits_fast(self, observation: Sequence[float]) -> F64:
        x = np.array((*observation, 1.0), dtype=np.float64)
        if x.shape != self._scale.shape:
            k = self.params.input_size
            raise ValueError(f"observation of {len(x) - 1} numbers, expected {k}")
        np.divide(x, self._scale, out=x)
        np.rint(x, out=x)
        np.maximum(x, -INPUT_MAX, out=x)
        np.minimum(x, INPUT_MAX, out=x)
        total = x.sum()
        if total != total:  # a NaN component: code 0
            np.nan_to_num(x, copy=False, nan=0.0)
        mat, table = self._first
        v = x @ mat
        for mat, offset, next_table in self._rest:
            # Truncating then clamping the index equals flooring then clamping: the
            # two differ only below 0, which clamps to 0 either way.
            x = table.take(v.astype(np.intp), mode="clip")
            v = x @ mat
            v += offset
            table = next_table
        np.floor(v, out=v)
        return v

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation."""
        v = self._logits_fast(observation)
        yaw, altitude, forward, side = v.reshape(len(BRANCH_SIZES), 3).argmax(axis=1).tolist()
        action: Action = _ACTIONS[yaw][altitude][forward][side]
        return action


#: Every `Action`, by its four branch values (frozen: safe to share).
_ACTIONS = tuple(
    tuple(tuple(tuple(Action(a, b, c, d) for d in range(3)) for c in range(3)) for b in range(3))
    for a in range(3)
)


def _fold(layer: QuantizedLayer) -> tuple[F64, F64, F64]:
    """A layer as float64 ``(matrix, offset, table)`` for the fast path.

    ``x @ matrix + offset`` is ``(acc · M + 2^(n - 1)) · 2^-n`` per channel (plus
    32768, the table's index offset, on a hidden layer), exactly: every entry is a
    multiple of ``2^-n`` whose integer part `QuantizedParams` bounds below 2^53.
    """
    shift = layer.shift.astype(np.float64)
    mult = layer.multiplier.astype(np.float64)
    mat = layer.weight.astype(np.float64) * (mult * np.exp2(-shift))[None, :]
    offset = (layer.bias.astype(np.float64) * mult + np.exp2(shift - 1)) * np.exp2(-shift)
    if layer.swish is None:
        return mat, offset, np.empty(0)
    return mat, offset - _PRE_MIN, _swish_table_f64(layer.swish)


# --- files ---------------------------------------------------------------------------


def archive_arrays(params: QuantizedParams) -> dict[str, NDArray[Any]]:
    """The arrays of a ``kind = int8`` file (module docstring).

    Args:
        params: The network.

    Returns:
        Arrays by name, for `hil.policy.policyfile.write_archive`.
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
        archive: What `hil.policy.policyfile.read_archive` returned.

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
