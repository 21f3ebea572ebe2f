"""The Q15 sigmoid table of the int8 policy's integer Swish (`hil.policy.int_kernels`).

Generated data: ``round(2^15 · σ(x))`` at ``x = (i - 128) / 8`` for ``i = 0..256`` (σ
the logistic function, ``x`` from -16 to 16 in steps of 1/8), computed once in exact
decimal arithmetic::

    from decimal import Decimal, getcontext
    getcontext().prec = 50
    table = [int((32768 / (1 + (Decimal(128 - i) / 8).exp())).to_integral_value())
             for i in range(257)]

The values are written out rather than computed at import, so that no machine's
``exp`` decides a rounding and the int8 policy gives the same actions everywhere.
Every value is at least 0.0008 away from a half, so the rounding is not in doubt
(tests/learn/test_quantized.py checks the table against ``math.exp``).
"""

from __future__ import annotations

__all__ = ["SIGMOID_Q15", "SIGMOID_STEP_BITS"]

#: Entries per unit of x: ``2^SIGMOID_STEP_BITS`` = 8, so the pre-activation unit
#: 2^-m spans 2^(m - 3) codes per entry.
SIGMOID_STEP_BITS = 3

#: ``round(2^15 · σ(x))`` at ``x = (i - 128) / 8``, i = 0..256; a row per unit of x.
# fmt: off
SIGMOID_Q15: tuple[int, ...] = (
        0,     0,     0,     0,     0,     0,     0,     0,  # x = -16
        0,     0,     0,     0,     0,     0,     0,     0,  # x = -15
        0,     0,     0,     0,     0,     0,     0,     0,  # x = -14
        0,     0,     0,     0,     0,     0,     0,     0,  # x = -13
        0,     0,     0,     0,     0,     0,     0,     0,  # x = -12
        1,     1,     1,     1,     1,     1,     1,     1,  # x = -11
        1,     2,     2,     2,     2,     3,     3,     4,  # x = -10
        4,     5,     5,     6,     7,     8,     9,    10,  # x = -9
       11,    12,    14,    16,    18,    21,    23,    26,  # x = -8
       30,    34,    38,    43,    49,    56,    63,    72,  # x = -7
       81,    92,   104,   118,   133,   151,   171,   194,  # x = -6
      219,   248,   281,   318,   360,   407,   461,   521,  # x = -5
      589,   666,   753,   851,   961,  1084,  1223,  1379,  # x = -4
     1554,  1750,  1969,  2213,  2486,  2789,  3124,  3496,  # x = -3
     3906,  4357,  4851,  5391,  5978,  6613,  7297,  8031,  # x = -2
     8813,  9641, 10513, 11424, 12371, 13348, 14347, 15361,  # x = -1
    16384, 17407, 18421, 19420, 20397, 21344, 22255, 23127,  # x = 0
    23955, 24737, 25471, 26155, 26790, 27377, 27917, 28411,  # x = 1
    28862, 29272, 29644, 29979, 30282, 30555, 30799, 31018,  # x = 2
    31214, 31389, 31545, 31684, 31807, 31917, 32015, 32102,  # x = 3
    32179, 32247, 32307, 32361, 32408, 32450, 32487, 32520,  # x = 4
    32549, 32574, 32597, 32617, 32635, 32650, 32664, 32676,  # x = 5
    32687, 32696, 32705, 32712, 32719, 32725, 32730, 32734,  # x = 6
    32738, 32742, 32745, 32747, 32750, 32752, 32754, 32756,  # x = 7
    32757, 32758, 32759, 32760, 32761, 32762, 32763, 32763,  # x = 8
    32764, 32764, 32765, 32765, 32766, 32766, 32766, 32766,  # x = 9
    32767, 32767, 32767, 32767, 32767, 32767, 32767, 32767,  # x = 10
    32767, 32768, 32768, 32768, 32768, 32768, 32768, 32768,  # x = 11
    32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768,  # x = 12
    32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768,  # x = 13
    32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768,  # x = 14
    32768, 32768, 32768, 32768, 32768, 32768, 32768, 32768,  # x = 15
    32768,  # x = 16
)
# fmt: on
