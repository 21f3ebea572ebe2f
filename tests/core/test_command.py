"""The branch numbering: value 1 is right on yaw and side, as in the published network."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from hil.core.command import Action, ActionMapping, action_to_flight_control

MAPPING = ActionMapping(horizontal_mps=0.7, vertical_mps=0.3, yaw_rate_dps=25.0)


def test_value_1_turns_and_slides_right_and_2_left():
    right = action_to_flight_control(Action(yaw=1, side=1), MAPPING)
    left = action_to_flight_control(Action(yaw=2, side=2), MAPPING)
    # DJI: positive yaw rate is clockwise seen from above (a right turn), and in
    # VELOCITY/BODY mode pitch is the rightward velocity.
    assert (right.yaw, right.pitch) == (25.0, 0.7)
    assert (left.yaw, left.pitch) == (-25.0, -0.7)


@given(st.tuples(*(st.integers(0, 2) for _ in range(4))))
def test_each_branch_drives_only_its_own_axis_and_0_is_still(values):
    flight = action_to_flight_control(Action(*values), MAPPING)
    yaw, altitude, forward, side = values
    sign = {0: 0.0, 1: 1.0, 2: -1.0}
    assert flight.yaw == 25.0 * sign[yaw]
    assert flight.vertical_throttle == 0.3 * sign[altitude]
    assert flight.roll == 0.7 * sign[forward]
    assert flight.pitch == 0.7 * sign[side]
