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
   is ``a = (p · σ(p) + 2^14) >> 15``: ``σ`` in Q15 from
   `hil.policy.q15_table.SIGMOID_Q15` (257 fixed integers, σ at ``x = -16, -15.875,
   ..., 16``) interpolated linearly in integers between entries. Per layer that is
   one table over the int16 domain, built at load time from integers only.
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

`quantize_mlp` makes the integers from float weights; `hil.policy.quantized_file`
reads and writes them as a ``kind = int8`` policy file.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.core.command import Action
from hil.policy.int_kernels import (
    EXACT_LIMIT,
    INPUT_MAX,
    INT32_MAX,
    MULT_HI,
    MULT_LO,
    PRE_MAX,
    PRE_MIN,
    SHIFT_MAX,
    SWISH_EXPONENTS,
    WEIGHT_MAX,
    fixed_point,
    swish_table,
    swish_table_f64,
)
from hil.policy.network import BRANCH_SIZES, N_LOGITS, OBSERVATION_KINDS, MlpParams

__all__ = [
    "QuantizedLayer",
    "QuantizedParams",
    "QuantizedPolicy",
    "drop_dead_units",
    "quantize_mlp",
]

I8 = NDArray[np.int8]
I32 = NDArray[np.int32]
I64 = NDArray[np.int64]
F64 = NDArray[np.float64]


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
        if ((self.multiplier < MULT_LO) | (self.multiplier >= MULT_HI)).any():
            raise ValueError(f"multiplier: expected values in [{MULT_LO}, {MULT_HI})")
        if ((self.shift < 1) | (self.shift > SHIFT_MAX)).any():
            raise ValueError(f"shift: expected values in 1..{SHIFT_MAX}")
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
                amax = int(np.abs(swish_table(layer.swish)).max())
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
        offset = (1 << (shift - 1)) + ((-PRE_MIN + 1) << shift if hidden else 0)
        top = int(worst_acc[c]) * int(layer.multiplier[c]) + offset
        if top >= EXACT_LIMIT:
            raise ValueError(f"layer {i} channel {c}: worst case {top} reaches 2^53")
        if not hidden and top >> shift > INT32_MAX:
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
            a = swish_table(layer.swish)[np.clip(y, PRE_MIN, PRE_MAX) - PRE_MIN]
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
        if (np.abs(b_q) > INT32_MAX).any():
            raise ValueError(f"layer {i}: a bias leaves int32")
        layers.append(QuantizedLayer(w_q, b_q.astype(np.int32), mult, shift, swish))
        s_in = np.full(w_q.shape[1], s_out)
    return QuantizedParams(drop_dead_units(tuple(layers)), scale0, logit_scale, params.observation)


def _pre_code_constant(layer: QuantizedLayer, j: int) -> int:
    """The pre-activation code of unit ``j`` when all its weights are zero."""
    shift = int(layer.shift[j])
    y = (int(layer.bias[j]) * int(layer.multiplier[j]) + (1 << (shift - 1))) >> shift
    return min(max(y, PRE_MIN), PRE_MAX)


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
                code = int(swish_table(layer.swish)[_pre_code_constant(layer, int(j)) - PRE_MIN])
                bias = bias + code * nxt.weight[j].astype(np.int64)
            if (np.abs(bias) > INT32_MAX).any():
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
        out: F64 = v
        return out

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
    return mat, offset - PRE_MIN, swish_table_f64(layer.swish)
