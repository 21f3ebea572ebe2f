from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hil.core.command import FlightControl, GimbalCommand, GimbalMode
from hil.sim.platform import PlatformParams, PlatformState, PlatformTrack
from hil.sim.scenario import Scenario, UavStart, load_scenario
from hil.sim.uav import UavState
from hil.sim.wind import WindParams
from hil.sim.world import (
    MAX_STEP_NS,
    STREAM_PLATFORM,
    STREAM_WIND,
    World,
    stream_rng,
    touchdown_of,
)

MS = 1_000_000
S = 1_000_000_000


def busy_scenario(seed: int = 0) -> Scenario:
    """Random-walk platform in gusty wind: every random stream is in use."""
    return Scenario(
        name="busy",
        platform=PlatformParams(motion="random_walk", speed_mps=0.4, turn_rate_dps=20.0),
        wind=WindParams(mean_mps=(1.0, 2.0), gust_mps=1.0),
        seed=seed,
    )


def fly(world: World, until_ns: int, frame_ns: int = 125 * MS) -> None:
    """Send a command at 8 Hz whose value depends on the time, then advance."""
    while world.t_ns < until_ns:
        k = world.t_ns // frame_ns
        world.set_flight_command(FlightControl(roll=0.5 + 0.1 * (k % 3), yaw=5.0 * (k % 2)))
        world.set_gimbal_command(GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -60.0 - (k % 5)))
        world.advance_to(min(world.t_ns + frame_ns, until_ns))


def test_start_jitter_moves_the_start_within_its_bounds_and_differs_by_seed() -> None:
    scenario = dataclasses.replace(
        load_scenario("static"),
        uav=UavStart(
            start_m=(-3.0, 2.0, 7.5), yaw_deg=-30.0, start_jitter_m=1.0, yaw_jitter_deg=10.0
        ),
    )
    starts = set()
    for seed in range(20):
        uav = World(scenario, seed).state.uav
        assert math.hypot(uav.x + 3.0, uav.y - 2.0) <= 1.0
        assert abs(uav.yaw_deg + 30.0) <= 10.0
        assert uav.z == 7.5
        starts.add((uav.x, uav.y, uav.yaw_deg))
        assert World(scenario, seed).state.uav == uav
    assert len(starts) == 20


def test_the_initial_state_comes_from_the_scenario() -> None:
    scenario = dataclasses.replace(
        load_scenario("static"),
        uav=UavStart(
            start_m=(-3.0, 2.0, 7.5),
            yaw_deg=-30.0,
            gimbal_pitch_deg=-45.0,
            start_jitter_m=0.0,
            yaw_jitter_deg=0.0,
        ),
    )
    world = World(scenario)
    uav = world.state.uav
    assert (uav.x, uav.y, uav.z, uav.yaw_deg) == (-3.0, 2.0, 7.5, -30.0)
    assert (uav.vx, uav.vy, uav.vz, uav.yaw_rate_dps) == (0.0, 0.0, 0.0, 0.0)
    assert world.state.gimbal.pitch_deg == -45.0
    assert (world.state.platform.x, world.state.platform.y) == (0.0, 0.0)
    assert world.t_ns == 0
    assert world.touchdown is None


def test_the_same_seed_and_commands_give_bit_identical_states() -> None:
    a, b = World(busy_scenario(5)), World(busy_scenario(5))
    fly(a, 10 * S)
    fly(b, 10 * S)
    assert a.state == b.state


def test_different_seeds_give_different_worlds() -> None:
    a, b = World(busy_scenario(5)), World(busy_scenario(), seed=6)
    fly(a, 5 * S)
    fly(b, 5 * S)
    assert a.state.platform != b.state.platform
    assert a.state.wind != b.state.wind
    assert b.seed == 6


def test_one_advance_equals_many_advances_on_the_step_grid() -> None:
    a, b = World(busy_scenario(1)), World(busy_scenario(1))
    a.set_flight_command(FlightControl(roll=1.0, pitch=-0.5))
    b.set_flight_command(FlightControl(roll=1.0, pitch=-0.5))
    a.advance_to(S // 2)
    for t in range(10 * MS, S // 2 + 1, 10 * MS):
        b.advance_to(t)
    assert a.state == b.state


def test_off_grid_advances_change_only_the_uav_and_only_by_rounding() -> None:
    a, b = World(busy_scenario(2)), World(busy_scenario(2))
    for world in (a, b):
        world.set_flight_command(FlightControl(roll=1.0))
    a.advance_to(400 * MS)
    for t in range(33_333_333, 400 * MS, 33_333_333):  # 30 FPS camera frames
        b.advance_to(t)
    b.advance_to(400 * MS)
    assert a.state.platform == b.state.platform
    assert a.state.wind == b.state.wind
    assert a.state.uav.x == pytest.approx(b.state.uav.x, abs=1e-4)


def test_advance_to_lands_exactly_on_the_requested_time() -> None:
    world = World(busy_scenario())
    world.advance_to(123_456_789)
    assert world.t_ns == 123_456_789
    assert world.state.platform.t_ns == 123_456_789
    assert world.state.wind.t_ns == 123_456_789
    world.advance_to(123_456_789)
    assert world.t_ns == 123_456_789
    with pytest.raises(ValueError, match="before"):
        world.advance_to(1)


def test_the_world_hovers_when_commands_stop() -> None:
    world = World(load_scenario("static"))
    world.set_flight_command(FlightControl(roll=2.0))
    world.advance_to(500 * MS)
    assert world.state.uav.command_fresh
    assert world.state.uav.vx > 1.0
    world.advance_to(520 * MS)
    assert not world.state.uav.command_fresh
    world.advance_to(5 * S)
    assert abs(world.state.uav.vx) < 1e-3


def test_a_gimbal_command_moves_the_gimbal() -> None:
    world = World(load_scenario("static"))
    world.set_gimbal_command(GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -90.0))
    assert world.state.gimbal_command == GimbalCommand(GimbalMode.ABSOLUTE_ANGLE, -90.0)
    world.advance_to(S)
    assert world.state.gimbal.pitch_deg == -90.0


def land_from(start: tuple[float, float, float], motion: str = "static") -> World:
    scenario = Scenario(
        name="drop",
        uav=UavStart(start_m=start, start_jitter_m=0.0, yaw_jitter_deg=0.0),
        platform=PlatformParams(motion=motion, speed_mps=0.3, heading_deg=90.0),  # type: ignore[arg-type]
    )
    world = World(scenario)
    while world.touchdown is None and world.t_ns < 20 * S:
        world.set_flight_command(FlightControl(land=True))
        world.advance_to(world.t_ns + 100 * MS)
    return world


def test_a_landing_above_the_target_touches_down_inside_it() -> None:
    world = land_from((0.1, -0.2, 1.0))
    touchdown = world.touchdown
    assert touchdown is not None
    assert touchdown.inside_target
    assert touchdown.on_platform
    # Platform heading 90: its x axis is north, its y axis west.
    assert touchdown.dx == pytest.approx(-0.2, abs=1e-9)
    assert touchdown.dy == pytest.approx(-0.1, abs=1e-9)
    assert touchdown.deviation_m == pytest.approx(math.hypot(0.1, 0.2))
    assert world.state.uav.touched_down
    assert world.state.uav.z == 0.0


def test_a_landing_on_the_platform_rim_is_outside_the_target() -> None:
    touchdown = land_from((0.4, 0.0, 1.0)).touchdown
    assert touchdown is not None
    assert touchdown.on_platform
    assert not touchdown.inside_target


def test_a_landing_beside_the_platform_is_off_it() -> None:
    touchdown = land_from((2.0, 0.0, 1.0)).touchdown
    assert touchdown is not None
    assert not touchdown.on_platform
    assert touchdown.deviation_m == pytest.approx(2.0)


def test_after_touchdown_only_the_clock_moves() -> None:
    world = land_from((0.0, 0.0, 0.5), motion="linear")
    touchdown = world.touchdown
    assert touchdown is not None
    frozen = world.state
    world.set_flight_command(FlightControl(roll=3.0, vertical_throttle=2.0))
    world.advance_to(world.t_ns + 3 * S)
    assert world.t_ns == frozen.t_ns + 3 * S
    assert world.state.uav == frozen.uav
    assert world.state.platform == frozen.platform
    assert world.touchdown == touchdown


def test_touchdown_offsets_are_in_the_platform_frame() -> None:
    platform = PlatformState(t_ns=0, x=1.0, y=1.0, heading_deg=90.0, speed_mps=0.0, vx=0.0, vy=0.0)
    ahead = touchdown_of(7, UavState(x=1.0, y=1.25, z=0.0), platform)
    assert (ahead.dx, ahead.dy) == pytest.approx((0.25, 0.0))
    left = touchdown_of(7, UavState(x=0.6, y=1.0, z=0.0), platform)
    assert (left.dx, left.dy) == pytest.approx((0.0, 0.4))
    assert left.on_platform
    assert not left.inside_target
    assert ahead.t_ns == 7


def test_streams_are_seed_sequence_children_and_independent_of_each_other() -> None:
    children = np.random.SeedSequence(42).spawn(3)
    for stream in (STREAM_WIND, STREAM_PLATFORM):
        expected = np.random.default_rng(children[stream]).random(4)
        assert list(stream_rng(42, stream).random(4)) == list(expected)
    # A wind change never changes the platform's path.
    calm = World(busy_scenario(3))
    gusty = World(dataclasses.replace(busy_scenario(3), wind=WindParams(gust_mps=3.0)))
    calm.advance_to(3 * S)
    gusty.advance_to(3 * S)
    assert calm.state.platform == gusty.state.platform


def test_the_sub_step_is_at_most_ten_milliseconds() -> None:
    assert MAX_STEP_NS == 10 * MS
    with pytest.raises(ValueError, match="max_step_ns"):
        World(busy_scenario(), max_step_ns=0)


def test_a_start_velocity_starts_the_aircraft_moving_and_the_default_at_rest() -> None:
    still = UavStart(start_jitter_m=0.0, yaw_jitter_deg=0.0)
    moving = dataclasses.replace(still, start_velocity_mps=(1.5, -0.5, -0.4))
    rest = World(Scenario(name="rest", uav=still))
    go = World(Scenario(name="go", uav=moving))
    u0 = go.state.uav
    assert (u0.vx, u0.vy, u0.vz) == (1.5, -0.5, -0.4)
    r0 = rest.state.uav
    assert (r0.vx, r0.vy, r0.vz) == (0.0, 0.0, 0.0)
    assert (u0.x, u0.y, u0.z, u0.yaw_deg) == (r0.x, r0.y, r0.z, r0.yaw_deg)
    rest.advance_to(200 * MS)
    go.advance_to(200 * MS)
    u, r = go.state.uav, rest.state.uav
    # No command: the velocity loop brakes towards hover, having carried it on.
    assert 0.1 < u.x - r.x < 0.3
    assert -0.1 < u.y - r.y < -0.03
    assert u.z < r.z
    assert 0.0 < u.vx < 1.5


@pytest.mark.parametrize("name", ["random-walk", "circle", "waypoints", "stop-and-turn", "linear"])
def test_a_platform_track_is_the_worlds_platform_at_the_same_times(name: str) -> None:
    scenario = load_scenario(name)
    world = World(scenario, 7)
    track = PlatformTrack(scenario.platform, stream_rng(7, STREAM_PLATFORM))
    # The virtual camera's times: frame stamps, irregular, some repeated.
    rng = np.random.default_rng(1)
    t = 0
    for _ in range(200):
        t += int(rng.integers(0, 3)) * 33_333_333 + int(rng.integers(0, 2)) * 7 * MS
        world.advance_to(t)
        pose = track.advance_to(t)
        assert track.t_ns == world.t_ns == t
        assert pose == world.state.platform
    with pytest.raises(ValueError, match="before the platform's time"):
        track.advance_to(t - 1)
