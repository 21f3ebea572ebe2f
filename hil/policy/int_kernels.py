"""The integer kernels of the int8 policy: code ranges, the Q15 Swish, fixed-point scales.

The pieces of the integer definition (`hil.policy.quantized`) that work on single
codes and scales: the ranges of the input, weight and pre-activation codes, the
integer Swish (`swish_codes`: the Q15 sigmoid of `hil.policy.q15_table`, interpolated
in integers) and its per-layer lookup tables, the choice of a layer's Swish exponent,
and a real multiplier written as ``M · 2^-n`` (`fixed_point`).
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from hil.policy.q15_table import SIGMOID_Q15, SIGMOID_STEP_BITS

__all__ = [
    "EXACT_LIMIT",
    "INPUT_MAX",
    "INT32_MAX",
    "MULT_HI",
    "MULT_LO",
    "PRE_MAX",
    "PRE_MIN",
    "SHIFT_MAX",
    "SWISH_EXPONENTS",
    "WEIGHT_MAX",
    "fixed_point",
    "swish_codes",
    "swish_exponent",
    "swish_table",
    "swish_table_f64",
]

I64 = NDArray[np.int64]
F64 = NDArray[np.float64]

#: Largest input code (int16, symmetric).
INPUT_MAX = 32767
#: Largest weight code (int8, symmetric: -127..127).
WEIGHT_MAX = 127
#: Pre-activation codes (int16).
PRE_MIN, PRE_MAX = -32768, 32767
#: Allowed Swish exponents: the pre-activation unit is 2^-m.
SWISH_EXPONENTS = range(3, 41)
#: Multipliers are normalised into ``[2^14, 2^15)``.
_MULT_BITS = 15
MULT_LO, MULT_HI = 1 << (_MULT_BITS - 1), 1 << _MULT_BITS
SHIFT_MAX = 62
#: Integers below this are exact in float64.
EXACT_LIMIT = 1 << 53
INT32_MAX = (1 << 31) - 1


def swish_codes(p: NDArray[np.integer], m: int) -> I64:
    """The integer Swish: activation codes for pre-activation codes ``p`` (unit 2^-m).

    Args:
        p: Pre-activation codes (any int array, int16 range).
        m: The layer's exponent, in `SWISH_EXPONENTS`.

    Returns:
        ``a = (p · σ_q15(p) + 2^14) >> 15``, int64, same shape as ``p``.
    """
    table = np.asarray(SIGMOID_Q15, dtype=np.int64)
    k = m - SIGMOID_STEP_BITS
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
def swish_table(m: int) -> I64:
    """`swish_codes` of every int16 pre-activation code, indexed by code + 32768."""
    table = swish_codes(np.arange(PRE_MIN, PRE_MAX + 1, dtype=np.int64), m)
    table.setflags(write=False)
    return table


@functools.cache
def swish_table_f64(m: int) -> F64:
    """`swish_table` as float64 (exact: |codes| < 2^15), for the fast path."""
    table = swish_table(m).astype(np.float64)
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
    m = math.floor(math.log2(PRE_MAX / peak))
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
    m = round(frac * MULT_HI)
    if m == MULT_HI:
        m, exp = m // 2, exp + 1
    n = _MULT_BITS - exp
    if not 1 <= n <= SHIFT_MAX:
        raise ValueError(f"multiplier {real!r} needs a shift of {n}, expected 1..{SHIFT_MAX}")
    return m, n
