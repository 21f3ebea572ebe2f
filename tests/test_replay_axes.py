"""`hil.replay.compare.axes_difference`: a generic setpoint against the one received."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hil.log.joy_setpoint import FLAG_COMPARED
from hil.replay.compare import axes_difference

_AXIS = st.floats(-15.0, 15.0, allow_nan=False, width=32)
_FLAG = st.integers(0, 255)


@given(st.lists(_AXIS, min_size=4, max_size=4), _FLAG, st.floats(0.0, 1.0))
def test_the_same_axes_never_differ(axes: list[float], flag: int, tol: float) -> None:
    assert axes_difference([*axes, flag], [*axes, flag], tol) is None


@given(
    st.lists(_AXIS, min_size=4, max_size=4),
    st.lists(_AXIS, min_size=4, max_size=4),
    _FLAG,
    st.floats(0.0, 1.0),
)
def test_an_axis_differs_exactly_when_it_is_beyond_the_tolerance(
    mine: list[float], got: list[float], flag: int, tol: float
) -> None:
    diff = axes_difference([*mine, flag], [*got, flag], tol)
    beyond = [i for i in range(4) if abs(float(np.float32(mine[i])) - got[i]) > tol]
    if not beyond:
        assert diff is None
    else:
        assert diff is not None
        assert diff[0] == f"axes.{beyond[0]}"  # the first one, named
        assert diff[1] == got[beyond[0]]


@given(_FLAG, _FLAG)
def test_the_flag_must_agree_in_the_bits_compared(a: int, b: int) -> None:
    diff = axes_difference([0.0, 0.0, 0.0, 0.0, a], [0.0, 0.0, 0.0, 0.0, b])
    if a & FLAG_COMPARED == b & FLAG_COMPARED:
        assert diff is None
    else:
        assert diff == ("axes.4 (flag)", b, a)
