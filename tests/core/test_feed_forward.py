"""The TRACKING feed-forward of the platform's velocity and its descent gate."""

import math
import random

from hypothesis import given
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.command import (
    HORIZONTAL_LIMIT_MPS,
    Action,
    ActionMapping,
    FlightControl,
    action_to_flight_control,
)
from hil.core.controller import ControllerParams, Telemetry, _feed_forward
from hil.core.tracking import (
    PlatformTrack,
    track_offset,
    track_velocity,
    track_velocity_now,
    world_to_body,
)
from hil.detect.registry import load_detector
from hil.pipeline import Pipeline
from hil.policy.baseline import BaselinePolicy
from hil.policy.wrappers import DisabledBranches

NS = 1_000_000_000
PARAMS = ControllerParams(mapping=ActionMapping(horizontal_mps=2.0), tracking_feed_forward=True)
branch = st.integers(0, 2)
speed = st.floats(-20.0, 20.0, allow_nan=False)


def moving_track(vx: float, vy: float, n: int = 12) -> PlatformTrack:
    """A platform seen every 125 ms moving at (vx, vy) from the origin."""
    pts = tuple((i * NS // 8, vx * i / 8, vy * i / 8) for i in range(n))
    return PlatformTrack(pts[-1][0], (0.0, 0.0), (0.0, 0.0), pts)


@given(branch, branch, branch, speed, speed, st.floats(-180, 180), speed, speed)
def test_the_command_never_exceeds_the_dji_horizontal_limit(alt, fwd, side, vx, vy, yaw, ox, oy):
    flight = action_to_flight_control(Action(0, alt, fwd, side), PARAMS.mapping)
    tel = Telemetry(5.0, -60.0, yaw, (ox, oy))
    out = _feed_forward(flight, (ox, oy), moving_track(vx, vy), tel, PARAMS)
    assert math.hypot(out.roll, out.pitch) <= HORIZONTAL_LIMIT_MPS + 1e-9
    assert abs(out.vertical_throttle) <= PARAMS.mapping.vertical_mps


@given(branch, branch, branch, st.floats(-180, 180), speed, speed, speed, speed)
def test_a_still_or_slow_platform_gives_the_policys_command(alt, fwd, side, yaw, f, r, ox, oy):
    flight = action_to_flight_control(Action(0, alt, fwd, side), PARAMS.mapping)
    tel = Telemetry(5.0, -60.0, yaw, (ox, oy))
    assert _feed_forward(flight, (f, r), moving_track(0.0, 0.0), tel, PARAMS) == flight
    slow = PARAMS.feed_forward_fade_mps[0]
    assert _feed_forward(flight, (f, r), moving_track(0.0, slow), tel, PARAMS) == flight


@given(branch, branch, st.floats(-180, 180), st.floats(-30, 30), st.floats(-30, 30))
def test_a_fast_platform_keeps_the_policys_directions_at_a_speed_set_by_the_offset(
    fwd, side, yaw, off_f, off_r
):
    vx, vy = 1.2, -0.9  # 1.5 m/s: the whole feed-forward
    flight = action_to_flight_control(Action(0, 0, fwd, side), PARAMS.mapping)
    tel = Telemetry(5.0, -60.0, yaw, (vx, vy))
    out = _feed_forward(flight, (off_f, off_r), moving_track(vx, vy), tel, PARAMS)
    pf, pr = world_to_body((vx, vy), yaw)
    v = PARAMS.mapping.horizontal_mps
    for cmd, got, off in (
        (flight.roll, out.roll - pf, off_f),
        (flight.pitch, out.pitch - pr, off_r),
    ):
        want = (
            math.copysign(min(v, max(PARAMS.feed_forward_min_mps, abs(off))), cmd) if cmd else 0.0
        )
        assert math.isclose(got, want, abs_tol=1e-6)


@given(st.floats(0.0, 2.0), st.floats(0.0, 2 * math.pi))
def test_the_feed_forward_fades_in_with_the_platform_speed(v, heading):
    vx, vy = v * math.cos(heading), v * math.sin(heading)
    out = _feed_forward(
        FlightControl(), (0.0, 0.0), moving_track(vx, vy), Telemetry(5.0, -60.0), PARAMS
    )
    lo, hi = PARAMS.feed_forward_fade_mps
    w = min(1.0, max(0.0, (v - lo) / (hi - lo)))
    assert math.isclose(math.hypot(out.roll, out.pitch), w * v, abs_tol=1e-6)


def test_without_a_velocity_estimate_the_command_is_the_policys():
    flight = action_to_flight_control(Action(0, 2, 1, 2), PARAMS.mapping)
    out = _feed_forward(flight, (0.1, 0.1), PlatformTrack(), Telemetry(5.0, -60.0), PARAMS)
    assert out == flight


@given(st.floats(-180, 180), st.floats(1.0, 10.0), st.floats(0.0, 2 * math.pi))
def test_the_platform_velocity_is_fed_forward_in_body_axes(yaw, v, heading):
    vx, vy = v * math.cos(heading), v * math.sin(heading)
    flight = action_to_flight_control(Action(), PARAMS.mapping)  # no correction
    out = _feed_forward(
        flight, (0.0, 0.0), moving_track(vx, vy), Telemetry(5.0, -60.0, yaw, (vx, vy)), PARAMS
    )
    want = world_to_body((vx, vy), yaw)
    assert math.isclose(out.roll, want[0], abs_tol=1e-6)
    assert math.isclose(out.pitch, want[1], abs_tol=1e-6)


@given(st.floats(0.0, 5.0), st.floats(0.0, 2 * math.pi))
def test_descent_only_while_the_relative_velocity_is_small(rel, direction):
    flight = action_to_flight_control(Action(altitude=2), PARAMS.mapping)
    own = (1.5 + rel * math.cos(direction), rel * math.sin(direction))
    out = _feed_forward(
        flight, (0.0, 0.0), moving_track(1.5, 0.0), Telemetry(5.0, -60.0, 0.0, own), PARAMS
    )
    if rel > PARAMS.descent_max_relative_mps + 1e-6:
        assert out.vertical_throttle == 0.0
    elif rel < PARAMS.descent_max_relative_mps - 1e-6:
        assert out.vertical_throttle == flight.vertical_throttle
    # Climbing is never held back.
    up = action_to_flight_control(Action(altitude=1), PARAMS.mapping)
    assert (
        _feed_forward(
            up, (0.0, 0.0), moving_track(1.5, 0.0), Telemetry(5.0, -60.0, 0.0, own), PARAMS
        ).vertical_throttle
        > 0
    )


def test_the_parabola_follows_a_platform_on_a_circle_where_the_line_lags():
    r, v = 9.0, 1.3
    pts = []
    for i in range(13):
        a = v / r * i / 8
        pts.append((i * NS // 8, r * math.sin(a), r * (1 - math.cos(a))))
    track = PlatformTrack(pts[-1][0], (0.0, 0.0), (0.0, 0.0), tuple(pts))
    a = v / r * 12 / 8
    true_v = (v * math.cos(a), v * math.sin(a))
    line, now = track_velocity(track, 0.4), track_velocity_now(track, 0.4)
    assert line is not None
    assert now is not None
    assert math.dist(line, true_v) > 0.1
    assert math.dist(now, true_v) < 0.01
    off = track_offset(track, 0.4)
    assert off is not None
    assert math.dist(off, pts[-1][1:]) < 0.005


@given(st.floats(-15, 15), st.floats(-15, 15))
def test_on_a_straight_line_the_parabola_is_the_line(vx, vy):
    track = moving_track(vx, vy)
    now = track_velocity_now(track, 0.4)
    assert now is not None
    assert math.dist(now, (vx, vy)) < 1e-6


def test_the_baseline_declares_the_feed_forward_and_wrappers_pass_it_on():
    params = ControllerParams()
    assert not params.tracking_feed_forward
    det = load_detector("hsv")
    assert Pipeline(det, BaselinePolicy(), params, MAVIC_AIR_LIVE).params.tracking_feed_forward
    wrapped = DisabledBranches(BaselinePolicy(), ("yaw",))
    assert Pipeline(det, wrapped, params, MAVIC_AIR_LIVE).params.tracking_feed_forward


def test_on_a_noisy_straight_line_the_curvature_is_not_used():
    rng = random.Random(0)
    pts = tuple(
        (i * NS // 8, 0.5 * i / 8 + rng.gauss(0, 0.02), rng.gauss(0, 0.02)) for i in range(12)
    )
    track = PlatformTrack(pts[-1][0], (0.0, 0.0), (0.0, 0.0), pts)
    assert track_velocity_now(track, 0.4) == track_velocity(track, 0.4)
