"""Below ``square_height_m`` the aircraft yaws square to the helipad (issue 28)."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.command import FlightControl, YawMode, dji_heading, wrap_deg
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    Phase,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.final_stage import square_to_pad, square_turn_deg
from hil.core.geometry import BBox
from hil.core.tracking import PlatformTrack
from hil.policy.baseline import BaselinePolicy

NS = 1_000_000_000
PARAMS = ControllerParams(square_height_m=2.0)  # off by default
CENTRE = BBox(560, 280, 720, 440)
angle = st.floats(-720.0, 720.0, allow_nan=False)


def moving_track(speed: float, heading_deg: float, n: int = 12) -> PlatformTrack:
    """A platform seen every 125 ms moving at ``speed`` along ``heading_deg``."""
    h = math.radians(heading_deg)
    vx, vy = speed * math.cos(h), speed * math.sin(h)
    pts = tuple((i * NS // 8, vx * i / 8, vy * i / 8) for i in range(n))
    return PlatformTrack(pts[-1][0], (0.0, 0.0), (0.0, 0.0), pts)


@given(angle, angle)
def test_the_turn_is_the_smallest_that_squares_the_pad(yaw, pad):
    turn = square_turn_deg(yaw, pad)
    assert -45.0 <= turn < 45.0
    rest = (pad - (yaw + turn)) % 90.0
    assert min(rest, 90.0 - rest) == pytest.approx(0.0, abs=1e-6)


@given(st.floats(-180.0, 179.0), st.floats(-180.0, 179.0), st.floats(0.35, 2.0))
def test_each_frame_turns_at_most_the_step_and_a_few_frames_square_it(yaw, pad, speed):
    track = moving_track(speed, pad)
    for _ in range(4):  # 45 degrees at 20 a frame
        out = square_to_pad(FlightControl(), track, Telemetry(1.5, -90.0, yaw), PARAMS)
        assert out.yaw_mode == YawMode.ANGLE
        new_yaw = 90.0 - out.yaw  # back from DJI's heading to CCW from east
        assert abs(wrap_deg(new_yaw - yaw)) <= PARAMS.square_step_deg + 1e-6
        yaw = new_yaw
    assert abs(square_turn_deg(yaw, pad)) < 0.5  # the fitted heading's rounding


def test_high_slow_or_unknown_platforms_keep_the_command():
    flight = FlightControl(roll=0.3, yaw=5.0)
    high = Telemetry(PARAMS.square_height_m + 0.1, -90.0, 0.0)
    assert square_to_pad(flight, moving_track(1.0, 30.0), high, PARAMS) == flight
    low = Telemetry(1.5, -90.0, 0.0)
    assert square_to_pad(flight, moving_track(0.1, 30.0), low, PARAMS) == flight
    assert square_to_pad(flight, PlatformTrack(), low, PARAMS) == flight
    assert square_to_pad(flight, moving_track(1.0, 30.0), low, ControllerParams()) == flight


def test_the_final_stage_turns_square_to_a_pad_moving_at_30_degrees():
    # The aircraft holds a centred target while flying with it at 0.6 m/s, 30 deg
    # CCW from east: the track sees the platform move so, and the pad heads that way.
    v = (0.6 * math.cos(math.radians(30.0)), 0.6 * math.sin(math.radians(30.0)))
    state, out = initial_state(), None
    for k in range(8):
        tel = Telemetry(1.0, -90.0, 0.0, v)
        inputs = ControllerInput(k * NS // 8, CENTRE, tel)
        state, out = controller_step(state, inputs, PARAMS, MAVIC_AIR_LIVE, BaselinePolicy().act)
    assert out is not None
    assert out.phase in (Phase.FINAL_PAUSE, Phase.FINAL_DESCENT)
    assert out.flight.yaw_mode == YawMode.ANGLE
    assert out.flight.yaw == pytest.approx(dji_heading(PARAMS.square_step_deg), abs=0.5)
