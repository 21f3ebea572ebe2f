"""The dji_sdk wrapper's conventions (`hil_adapters.ros1_convert`), checked without ROS.

The setpoint conversion is the wrapper's ``flightControl`` (dji_sdk_node_control.cpp);
hil's field-log reader writes the inverse (`hil.log.joy_setpoint.setpoint_axes`), so a
command through both comes back as it was. The task answers follow the OSDK's ack codes;
the rate gate keeps a topic at its package's rate on the simulation clock.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from hil_adapters.ros1_convert import (
    ACK_ALREADY_RUNNING,
    ACK_IN_AIR,
    ACK_MOTOR_OFF,
    ACK_NO_HOMEPOINT,
    ACK_NO_RIGHTS,
    ACK_NOT_IN_AIR,
    FILL_MAX_NS,
    FLAG_ENU_VELOCITY_YAWRATE,
    RateGate,
    Refused,
    between,
    display_mode,
    lerp_yaw,
    motion,
    setpoint,
    task_answer,
)
from hypothesis import given
from hypothesis import strategies as st

from hil.core.command import dji_heading
from hil.log.joy_setpoint import setpoint_axes

_F = st.floats(-20.0, 20.0, allow_nan=False)
_ANGLE = st.floats(-30.0, 30.0, allow_nan=False)


@given(
    roll=_F,
    pitch=_F,
    vertical=_F,
    yaw=st.floats(-100.0, 100.0, allow_nan=False),
    body=st.booleans(),
    position=st.booleans(),
)
def test_velocity_setpoint_round_trips_through_the_wrapper_convention(
    roll: float, pitch: float, vertical: float, yaw: float, body: bool, position: bool
) -> None:
    fc = SimpleNamespace(
        roll=roll,
        pitch=pitch,
        yaw=yaw,
        vertical_throttle=vertical,
        roll_pitch_mode=1,
        yaw_mode=1,
        vertical_mode=int(position),
        coordinate_system=int(body),
    )
    axes = setpoint_axes(fc)
    assert axes is not None
    sp = setpoint([*axes[:4], float(axes[4] | 0x01)])
    assert (sp.roll_pitch_mode, sp.yaw_mode) == (1, 1)
    assert (sp.vertical_mode, sp.coordinate_system) == (int(position), int(body))
    assert sp.roll == pytest.approx(roll, abs=1e-9)
    assert sp.pitch == pytest.approx(pitch, abs=1e-9)
    assert sp.vertical == vertical
    assert sp.yaw == pytest.approx(yaw, abs=1e-9)
    assert sp.stable


@given(roll=_ANGLE, pitch=_ANGLE, frame=st.sampled_from([0x00, 0x02]))
def test_angle_setpoint_is_body_roll_right_pitch_nose_up(
    roll: float, pitch: float, frame: int
) -> None:
    x, y = math.radians(roll), -math.radians(pitch)  # REP 103: about forward, about left
    sp = setpoint([x, y, 5.0, 0.0, float(0x00 | 0x10 | 0x08 | frame | 0x01)])
    assert sp.roll_pitch_mode == 0
    assert sp.vertical_mode == 1
    assert sp.coordinate_system == 1  # the FC reads angles in the body frame, either flag
    assert sp.roll == pytest.approx(roll, abs=1e-9)
    assert sp.pitch == pytest.approx(pitch, abs=1e-9)
    assert sp.mode == "angle/position/rate/body"


@given(yaw=st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False))
def test_yaw_angle_is_the_dji_heading(yaw: float) -> None:
    sp = setpoint([0.0, 0.0, 0.0, yaw, float(0x40 | 0x00 | 0x00 | 0x02 | 0x01)])
    assert sp.yaw_mode == 0
    assert -180.0 <= sp.yaw < 180.0
    diff = (sp.yaw - dji_heading(math.degrees(yaw)) + 180.0) % 360.0 - 180.0
    assert abs(diff) < 1e-9


def test_enu_velocity_topic_flag_is_ground_velocity_yaw_rate() -> None:
    sp = setpoint([1.0, 2.0, -0.5, 0.1], FLAG_ENU_VELOCITY_YAWRATE)
    assert (sp.roll, sp.pitch, sp.vertical) == (2.0, 1.0, -0.5)  # north, east, up
    assert sp.yaw == pytest.approx(-math.degrees(0.1))
    assert sp.mode == "velocity/velocity/rate/ground"


@pytest.mark.parametrize(
    ("flag", "reason"),
    [
        (0x80 | 0x10 | 0x00 | 0x00 | 0x01, "horizontal_position"),  # the PxPyPzYaw topic's
        (0xC0 | 0x00 | 0x08 | 0x02 | 0x01, "horizontal_rate"),
        (0x00 | 0x20 | 0x08 | 0x02 | 0x01, "vertical_thrust"),
        (0x40 | 0x30 | 0x08 | 0x02 | 0x01, "vertical_mode"),
        (0x40 | 0x00 | 0x08 | 0x04 | 0x01, "frame"),
        (0x40 | 0x00 | 0x08 | 0x06 | 0x01, "frame"),
    ],
)
def test_modes_hil_cannot_fly_are_refused_by_reason(flag: int, reason: str) -> None:
    with pytest.raises(Refused) as exc:
        setpoint([0.0, 0.0, 0.0, 0.0, float(flag)])
    assert exc.value.reason == reason
    assert f"0x{flag:02x}" in str(exc.value)


def test_bad_axes_are_refused() -> None:
    with pytest.raises(Refused, match="4 axes"):
        setpoint([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(Refused) as exc:
        setpoint([0.0, math.nan, 0.0, 0.0, 75.0])
    assert exc.value.reason == "not_finite"
    with pytest.raises(Refused) as exc:
        setpoint([0.0, 0.0, 0.0, 0.0, math.inf])
    assert exc.value.reason == "not_finite"


def test_stable_bit_is_kept_for_the_count() -> None:
    assert not setpoint([0.0, 0.0, 0.0, 0.0, float(0x40 | 0x08 | 0x02)]).stable


@pytest.mark.parametrize(
    ("task", "authority", "landed", "landing", "result", "ack"),
    [
        (4, True, False, False, False, ACK_IN_AIR),
        (4, True, True, False, False, ACK_MOTOR_OFF),
        (1, True, False, False, False, ACK_NO_HOMEPOINT),
        (6, True, False, False, True, 0),
        (6, True, False, True, False, ACK_ALREADY_RUNNING),
        (6, True, True, False, False, ACK_NOT_IN_AIR),
        (6, False, False, False, False, ACK_NO_RIGHTS),
        (4, False, False, False, False, ACK_NO_RIGHTS),
        (1, False, False, False, False, ACK_NO_RIGHTS),
    ],
)
def test_task_answers(
    task: int, authority: bool, landed: bool, landing: bool, result: bool, ack: int
) -> None:
    answer = task_answer(task, authority, landed, landing)
    assert (answer.result, answer.ack_data, answer.known) == (result, ack, True)


@given(st.integers(0, 255).filter(lambda t: t not in (1, 4, 6)), st.booleans())
def test_unknown_task_is_false(task: int, authority: bool) -> None:
    assert task_answer(task, authority, False, False).known is False
    assert task_answer(task, authority, False, False).result is False


def test_display_mode() -> None:
    assert display_mode(True, True, False) == 12  # AUTO_LANDING
    assert display_mode(True, False, False) == 17  # NAVI_SDK_CTRL
    assert display_mode(False, False, False) == 6  # P_GPS
    assert display_mode(True, True, True) == 6


@given(
    hz=st.sampled_from([50, 100]),
    steps=st.lists(st.integers(1, 40_000_000), min_size=1, max_size=200),
)
def test_rate_gate_publishes_one_sample_per_period(hz: int, steps: list[int]) -> None:
    """Increasing stamps: exactly one published in each period that holds one."""
    gate = RateGate(hz)
    stamps, t = [], 0
    for step in steps:
        t += step
        stamps.append(t)
    published = [s for s in stamps if gate.due(s)]
    period = 1_000_000_000 // hz
    buckets = [s // period for s in published]
    assert buckets == sorted(set(buckets))  # at most one per period, in order
    assert set(buckets) == {s // period for s in stamps}  # and none skipped


def test_rate_gate_halves_a_100hz_stream_to_50hz() -> None:
    gate = RateGate(50)
    stamps = [n * 10_000_000 for n in range(100)]
    assert [s for s in stamps if gate.due(s)] == stamps[::2]


def test_motion_by_difference() -> None:
    rate, enu, flu = motion(0.01, 10.0, 11.0, (1.0, 0.0, 0.0), (1.0, 0.1, -0.02))
    assert rate == pytest.approx(math.radians(1.0) / 0.01)
    assert enu == pytest.approx((0.0, 10.0, -2.0))
    yaw = math.radians(11.0)  # north acceleration seen from a nose 11 deg left of east
    assert flu == pytest.approx((10.0 * math.sin(yaw), 10.0 * math.cos(yaw), -2.0))
    assert motion(0.01, 179.0, -179.0, (0, 0, 0), (0, 0, 0))[0] == pytest.approx(
        math.radians(2.0) / 0.01
    )
    assert motion(0.0, 0.0, 90.0, (0, 0, 0), (5, 5, 5)) == (0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@given(
    t0=st.integers(0, 10**12),
    gap=st.integers(1, 60_000_000),
    period=st.sampled_from([10_000_000, 20_000_000]),
)
def test_between_is_the_grid_inside_a_gap(t0: int, gap: int, period: int) -> None:
    t1 = t0 + gap
    points = between(t0, t1, period)
    if gap > FILL_MAX_NS:
        assert points == []
        return
    assert all(t0 < p < t1 and p % period == 0 for p in points)
    grid = range(t0 // period, t1 // period + 2)
    assert len(points) == sum(t0 < k * period < t1 for k in grid)


def test_between_fills_the_100hz_point_of_50hz_states() -> None:
    assert between(20_000_000, 40_000_000, 10_000_000) == [30_000_000]
    assert between(0, 33_333_333, 10_000_000) == [10_000_000, 20_000_000, 30_000_000]
    assert between(0, 100_000_000, 10_000_000) == []  # states lost: nothing invented


@given(
    a=st.floats(-180.0, 180.0, allow_nan=False),
    turn=st.floats(-179.0, 179.0, allow_nan=False),
    f=st.floats(0.0, 1.0),
)
def test_lerp_yaw_takes_the_short_turn(a: float, turn: float, f: float) -> None:
    b = (a + turn + 180.0) % 360.0 - 180.0
    got = lerp_yaw(a, b, f)
    assert -180.0 <= got <= 180.0
    assert ((got - (a + f * turn)) + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=1e-9)
