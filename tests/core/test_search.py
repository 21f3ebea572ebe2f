"""The acquisition search: bounded turns, bounded climbs, bounded time, ended by a sighting.

The pure search is checked on its own, then the controller's search is flown in the
world model (`hil.sim.world.World`, no rendering) with frames that come late.
"""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.command import FlightControl, VerticalMode, YawMode
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    Phase,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.geometry import BBox
from hil.core.search import (
    SearchParams,
    SearchStage,
    dji_heading,
    search_begin,
    search_step,
    wrap_deg,
)
from hil.policy.baseline import BaselinePolicy
from hil.sim.platform import PlatformParams
from hil.sim.scenario import Scenario, UavStart
from hil.sim.world import World, telemetry_of

MS = 1_000_000
NS = 1_000_000_000
CENTRE = BBox(620, 340, 660, 380)
ACT = BaselinePolicy().act


def test_search_params_reject_an_unbounded_step():
    for step in (0.0, -5.0, 61.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="yaw_step_deg"):
            SearchParams(yaw_step_deg=step)
    with pytest.raises(ValueError, match="pitches_deg"):
        SearchParams(pitches_deg=())
    with pytest.raises(ValueError, match="pitches_deg"):
        SearchParams(pitches_deg=(-45.0, 10.0))


@given(
    yaw=st.floats(-180, 180),
    direction=st.sampled_from([-1, 1]),
    step=st.floats(1.0, 60.0),
)
def test_each_sweep_command_heads_one_step_past_the_heading_at_capture(yaw, direction, step):
    params = SearchParams(yaw_step_deg=step)
    state = search_begin(0, yaw, direction, ceiling_m=20.0)
    _, flight, gimbal = search_step(state, 125 * MS, 6.0, yaw, params)
    assert flight.yaw_mode == YawMode.ANGLE
    # Clockwise (right) is a larger DJI heading; never more than the step away.
    ahead = wrap_deg(flight.yaw - dji_heading(yaw))
    assert ahead == pytest.approx(direction * step, abs=1e-9)
    assert (flight.roll, flight.pitch, flight.vertical_throttle) == (0.0, 0.0, 0.0)
    assert gimbal.pitch == params.pitches_deg[0]


def _fly_search(scenario_yaw, late_ms, h0, ceiling, params, frames):
    """Fly the controller with no sighting in the world model; frames come late."""
    scenario = Scenario(
        name="nothing",
        uav=UavStart(
            start_m=(-300.0, 0.0, h0),  # the platform is far beyond sight
            yaw_deg=scenario_yaw,
            start_jitter_m=0.0,
            yaw_jitter_deg=0.0,
        ),
        platform=PlatformParams(motion="static"),
        timeout_s=1e3,
    )
    world = World(scenario, 1)
    cparams = ControllerParams(search=params, search_ceiling_m=ceiling)
    state = initial_state()
    t = 0
    log = []
    for delay in late_ms[:frames]:
        world.advance_to(t)
        tel = telemetry_of(world.state)
        state, out = controller_step(
            state, ControllerInput(t, None, tel), cparams, MAVIC_AIR_LIVE, ACT
        )
        world.set_flight_command(out.flight)
        world.set_gimbal_command(out.gimbal)
        log.append((t, tel, out, state))
        t += 125 * MS + delay * MS
    return log


@settings(max_examples=25, deadline=None)
@given(
    yaw=st.floats(-180, 180),
    late_ms=st.lists(st.sampled_from([0, 0, 0, 0, 40, 125, 400, 900]), min_size=400, max_size=400),
    h0=st.floats(2.0, 28.0),
    step=st.sampled_from([10.0, 20.0, 30.0]),
)
def test_in_the_world_the_turn_between_frames_never_exceeds_the_step(yaw, late_ms, h0, step):
    params = SearchParams(yaw_step_deg=step, limit_s=1e3)
    log = _fly_search(yaw, late_ms, h0, 30.0, params, 400)
    turns = [
        abs(wrap_deg(b[1].yaw_deg - a[1].yaw_deg))
        for a, b in itertools.pairwise(log)
        if a[2].phase == Phase.SEARCH
    ]
    assert turns, "the search never swept"
    # The heading loop settles without overshoot beyond a hundredth of the step.
    assert max(turns) <= step * 1.01
    assert any(o.phase == Phase.SEARCH for _, _, o, _ in log)
    for _, _, out, _ in log:
        assert (out.flight.roll, out.flight.pitch) == (0.0, 0.0)


@settings(max_examples=15, deadline=None)
@given(h0=st.floats(2.0, 29.5), ceiling=st.floats(3.0, 30.0))
def test_in_the_world_the_search_never_climbs_above_its_ceiling(h0, ceiling):
    params = SearchParams(yaw_step_deg=30.0, sweep_deg=90.0, limit_s=1e3)
    log = _fly_search(0.0, [0] * 700, h0, ceiling, params, 700)
    top = max(h0, min(h0 + ControllerParams().search_climb_m, ceiling))
    heights = [tel.height_m for _, tel, _, _ in log]
    assert max(heights) <= top + 0.01
    for _, _, out, _ in log:
        if out.flight.vertical_mode == VerticalMode.POSITION:
            assert out.flight.vertical_throttle <= top  # an altitude, never above the top
        else:
            assert out.flight.vertical_throttle == 0.0
    climbed = [s.search.stage for _, _, _, s in log if s.search is not None]
    if top > h0 + 0.5:
        assert SearchStage.CLIMB in climbed
        assert max(heights) >= top - 0.2  # it did climb to the top


@given(limit=st.floats(1.0, 60.0), extra=st.integers(1, 200))
def test_the_search_hovers_once_its_time_is_up(limit, extra):
    params = ControllerParams(search=SearchParams(limit_s=limit))
    state = initial_state()
    tel = Telemetry(6.0, -60.0)
    start = None
    n = int((limit + params.lost_hover_s) * 8) + extra
    for k in range(n):
        t = k * 125 * MS
        state, out = controller_step(
            state, ControllerInput(t, None, tel), params, MAVIC_AIR_LIVE, ACT
        )
        if state.search is not None and start is None:
            start = state.search.since_ns
        if start is not None and t - start >= round(limit * NS):
            assert out.phase == Phase.LOST_HOVER
            assert out.flight.yaw_mode == YawMode.ANGULAR_VELOCITY
            assert (out.flight.yaw, out.flight.vertical_throttle) == (0.0, 0.0)
            assert (out.flight.roll, out.flight.pitch) == (0.0, 0.0)
    assert start is not None


@given(
    seen_after=st.integers(0, 600),
    h=st.floats(1.5, 25.0),
    theta_side=st.sampled_from([-1, 1]),
)
def test_a_sighting_always_ends_the_search(seen_after, h, theta_side):
    tel = Telemetry(h, -45.0)
    state = initial_state()
    # Seen once on one side, then lost for a while: the search turns towards that side.
    side_box = BBox(900, 340, 940, 380) if theta_side > 0 else BBox(340, 340, 380, 380)
    state, _ = controller_step(
        state, ControllerInput(0, side_box, tel), ControllerParams(), MAVIC_AIR_LIVE, ACT
    )
    for k in range(1, seen_after + 1):
        state, out = controller_step(
            state, ControllerInput(k * 125 * MS, None, tel), ControllerParams(), MAVIC_AIR_LIVE, ACT
        )
        if out.phase == Phase.SEARCH:
            ahead = wrap_deg(out.flight.yaw - dji_heading(tel.yaw_deg))
            assert math.copysign(1.0, ahead) == theta_side
    t = (seen_after + 1) * 125 * MS
    state, out = controller_step(
        state, ControllerInput(t, CENTRE, tel), ControllerParams(), MAVIC_AIR_LIVE, ACT
    )
    assert out.phase == Phase.TRACKING
    assert not out.target_lost
    assert state.search is None
    assert out.flight.yaw_mode == YawMode.ANGULAR_VELOCITY


def test_without_frames_the_aircraft_hovers_and_the_search_waits():
    params = ControllerParams()
    tel = Telemetry(6.0, -60.0)
    state, _ = controller_step(
        initial_state(), ControllerInput(0, CENTRE, tel), params, MAVIC_AIR_LIVE, ACT
    )
    for k in range(1, 200):  # 25 s of a silent camera
        blind = ControllerInput(k * 125 * MS, None, tel, camera=False)
        state, out = controller_step(state, blind, params, MAVIC_AIR_LIVE, ACT)
        assert out.phase == Phase.LOST_HOVER
        assert out.flight == FlightControl()
        assert out.gimbal.pitch == tel.gimbal_pitch_deg
        assert state.search is None
    # Frames again, still no target: the re-acquire window has long passed.
    state, out = controller_step(
        state, ControllerInput(200 * 125 * MS, None, tel), params, MAVIC_AIR_LIVE, ACT
    )
    assert out.phase == Phase.SEARCH


@pytest.mark.parametrize("h0", [0.4, 1.2, 2.5])
def test_a_search_that_begins_low_climbs_to_its_floor_before_it_sweeps(h0):
    # A target lost in the last metres: a sweep from 1.2 m sees the ground only
    # 0.5-2.9 m out, so the search climbs to floor_m first, straight up.
    params = SearchParams(limit_s=1e3)
    log = _fly_search(0.0, [0] * 160, h0, 30.0, params, 160)
    phases = (Phase.SEARCH, Phase.LOST_CLIMB)
    searching = [(tel, out) for _, tel, out, _ in log if out.phase in phases]
    assert searching, "the search never began"
    assert searching[0][1].phase == Phase.LOST_CLIMB
    assert searching[0][1].flight.vertical_mode == VerticalMode.POSITION
    assert searching[0][1].flight.vertical_throttle == pytest.approx(params.floor_m)
    sweeps = [tel.height_m for tel, out in searching if out.phase == Phase.SEARCH]
    assert sweeps, "it never swept"
    assert min(sweeps) >= params.floor_m - 0.1
    for _, out in searching:
        assert (out.flight.roll, out.flight.pitch) == (0.0, 0.0)
    # Above the floor, or with no floor, it sweeps where it is, as before.
    high = _fly_search(0.0, [0] * 30, params.floor_m + 1.0, 30.0, params, 30)
    flat = _fly_search(0.0, [0] * 30, h0, 30.0, SearchParams(limit_s=1e3, floor_m=0.0), 30)
    for flown in (high, flat):
        assert next(o.phase for _, _, o, _ in flown if o.phase != Phase.LOST_HOVER) == Phase.SEARCH


def test_search_params_reject_a_negative_floor():
    for floor in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="floor_m"):
            SearchParams(floor_m=floor)
