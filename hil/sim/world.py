"""The simulated world: UAV, gimbal, moving platform and wind, stepped together.

This module is the one world model: `hil land`, the adapters, replay's scenery and
both training environments (`hil.learn.env`, `hil.learn.batch_env`, whose batch is
N of these worlds) run it. `advance_world` is the pure integrator over a frozen
`WorldState` (Gymnasium's functional env), built from the aircraft's, the gimbal's,
the wind's and the platform's own step functions (`hil.sim.uav`, `hil.sim.gimbal`,
`hil.sim.wind`, `hil.sim.platform`); `World` is the thin mutable wrapper that holds
the state and the random generators and integrates to a requested time.

Randomness: every stream is a `numpy.random.Generator` made from the scenario seed
by `stream_rng`, ``default_rng(SeedSequence(seed, spawn_key=(stream,)))``, which is
exactly the ``stream``-th child of ``SeedSequence(seed).spawn(...)``. The streams are
numbered (`STREAM_WIND` = 0, `STREAM_PLATFORM` = 1, `STREAM_RENDER` = 2 for the
renderer's sensor noise, `STREAM_START` = 3 for the start jitter, `STREAM_PIPELINE` = 4 for the
`[pipeline]` latencies and drops), so adding a
stream never shifts the others, and a wind change never changes the platform's
path.

Determinism, what is guaranteed:

* Same scenario, seed and command sequence (same commands set at the same
  ``t_ns``), same ``advance_to`` times ⇒ bit-identical states.
* `World.advance_to` integrates in sub-steps that end on the global grid of
  `WorldParams.max_step_ns` (10 ms), on the camera's frame stamps when
  `WorldParams.camera_fps` is set, and on the requested time. So splitting one
  ``advance_to`` into several at times on that grid gives bit-identical states.
  Splitting at an off-grid time adds a sub-step boundary there; the platform and the
  wind are still bit-identical (they are exact functions of time and their streams),
  but the UAV's integration differs at the level of its discretisation error.
* The wind and platform draws happen on their own 100 ms grids of stream time, so
  the step sizes never change which random numbers are drawn.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from hil.core.command import FlightControl, GimbalCommand
from hil.core.controller import Telemetry
from hil.core.schedule import frame_stamp_ns, newest_frame_index
from hil.sim.gimbal import (
    GimbalAxis,
    GimbalParams,
    GimbalState,
    apply_gimbal_command,
    gimbal_substep,
    initial_gimbal_state,
)
from hil.sim.platform import (
    PLATFORM_SIZE_M,
    TARGET_SIZE_M,
    PlatformParams,
    PlatformState,
    initial_platform_state,
    step_platform,
)
from hil.sim.scenario import Scenario
from hil.sim.uav import (
    Kinematics,
    UavParams,
    UavState,
    initial_uav_state,
    reduce_command,
    step_gains,
    uav_state_of,
    uav_substep,
)
from hil.sim.wind import (
    GUST_GRID_NS,
    GustCell,
    WindParams,
    WindState,
    advance_cells,
    initial_wind_state,
    wind_at,
    wind_state_of,
)

__all__ = [
    "MAX_STEP_NS",
    "STREAM_PIPELINE",
    "STREAM_PLATFORM",
    "STREAM_RENDER",
    "STREAM_START",
    "STREAM_WIND",
    "Touchdown",
    "World",
    "WorldParams",
    "WorldRng",
    "WorldState",
    "advance_world",
    "initial_world_state",
    "stream_rng",
    "telemetry_of",
    "touchdown_of",
    "with_flight_command",
    "with_gimbal_command",
]

#: Longest physics sub-step (100 steps per simulated second).
MAX_STEP_NS = 10_000_000

#: Random stream of the wind gusts.
STREAM_WIND = 0
#: Random stream of the platform's random walk.
STREAM_PLATFORM = 1
#: Random stream reserved for the renderer (sensor noise).
STREAM_RENDER = 2
#: Random stream of the start pose jitter.
STREAM_START = 3
#: Random stream of the ``[pipeline]`` latencies and frame drops, one child per
#: camera frame (`hil.sim.pipeline_timing`).
STREAM_PIPELINE = 4


def stream_rng(seed: int, stream: int) -> np.random.Generator:
    """Return the generator of one numbered random stream of a seed.

    Args:
        seed: The scenario seed (>= 0).
        stream: The stream number (`STREAM_WIND`, `STREAM_PLATFORM`, ...).

    Returns:
        ``default_rng(SeedSequence(seed, spawn_key=(stream,)))``, the same as the
        ``stream``-th child of ``SeedSequence(seed).spawn(n)``.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(stream,)))


@dataclass(frozen=True, slots=True)
class WorldParams:
    """Everything that stays fixed during a run.

    Attributes:
        uav: Aircraft dynamics.
        gimbal: Gimbal limits.
        platform: Platform motion.
        wind: Wind field.
        max_step_ns: Longest sub-step of `advance_world` (10 ms).
        camera_fps: When set, sub-steps also end on every camera frame stamp
            (`hil.core.schedule.frame_stamp_ns`), as they do when the caller stops
            the world at each frame; None: only the grid and the requested times.
    """

    uav: UavParams = field(default_factory=UavParams)
    gimbal: GimbalParams = field(default_factory=GimbalParams)
    platform: PlatformParams = field(default_factory=PlatformParams)
    wind: WindParams = field(default_factory=WindParams)
    max_step_ns: int = MAX_STEP_NS
    camera_fps: int | None = None


@dataclass(frozen=True, slots=True)
class WorldRng:
    """The world's random streams.

    Attributes:
        wind: Stream `STREAM_WIND`.
        platform: Stream `STREAM_PLATFORM`.
        start: Stream `STREAM_START`.
    """

    wind: np.random.Generator
    platform: np.random.Generator
    start: np.random.Generator

    @classmethod
    def from_seed(cls, seed: int) -> WorldRng:
        """Make both streams from a scenario seed (see `stream_rng`).

        Args:
            seed: The scenario seed.

        Returns:
            The streams.
        """
        return cls(
            wind=stream_rng(seed, STREAM_WIND),
            platform=stream_rng(seed, STREAM_PLATFORM),
            start=stream_rng(seed, STREAM_START),
        )


@dataclass(frozen=True, slots=True)
class Touchdown:
    """Where the aircraft touched down, relative to the platform.

    ``dx``/``dy`` are in the platform frame: x along the platform's heading, y to its
    left, origin at its centre.

    Attributes:
        t_ns: End of the sub-step in which z reached 0 (resolution: one sub-step).
        dx: Aircraft minus platform centre along the platform's heading, m.
        dy: Aircraft minus platform centre to the platform's left, m.
        uav_x: Aircraft east at touchdown, m.
        uav_y: Aircraft north at touchdown, m.
        platform_x: Platform centre east, m.
        platform_y: Platform centre north, m.
        platform_heading_deg: Platform heading, degrees CCW from +x.
    """

    t_ns: int
    dx: float
    dy: float
    uav_x: float
    uav_y: float
    platform_x: float
    platform_y: float
    platform_heading_deg: float

    @property
    def deviation_m(self) -> float:
        """Horizontal distance from the platform centre, m."""
        return math.hypot(self.dx, self.dy)

    @property
    def inside_target(self) -> bool:
        """Within the 60x60 cm target (|dx| and |dy| at most 0.3 m)."""
        half = TARGET_SIZE_M / 2.0
        return abs(self.dx) <= half and abs(self.dy) <= half

    @property
    def on_platform(self) -> bool:
        """Within the 100x100 cm platform (|dx| and |dy| at most 0.5 m)."""
        half = PLATFORM_SIZE_M / 2.0
        return abs(self.dx) <= half and abs(self.dy) <= half


@dataclass(frozen=True, slots=True)
class WorldState:
    """The whole world at one instant.

    Attributes:
        t_ns: Stream time.
        uav: Aircraft.
        gimbal: Gimbal.
        platform: Platform.
        wind: Wind.
        flight_command: Last flight command received (None: none yet).
        flight_command_ns: When it was received.
        gimbal_command: Last gimbal command received (None: none yet).
        gimbal_command_ns: When it was received.
        touchdown: Set once the aircraft has touched down; the world is then frozen.
    """

    t_ns: int
    uav: UavState
    gimbal: GimbalState
    platform: PlatformState
    wind: WindState
    flight_command: FlightControl | None = None
    flight_command_ns: int = 0
    gimbal_command: GimbalCommand | None = None
    gimbal_command_ns: int = 0
    touchdown: Touchdown | None = None


def telemetry_of(state: WorldState) -> Telemetry:
    """The aircraft state a pipeline is given with a frame captured in ``state``."""
    uav = state.uav
    return Telemetry(
        height_m=uav.z,
        gimbal_pitch_deg=state.gimbal.pitch_deg,
        yaw_deg=uav.yaw_deg,
        velocity_mps=(uav.vx, uav.vy),
    )


def touchdown_of(t_ns: int, uav: UavState, platform: PlatformState) -> Touchdown:
    """Build the touchdown record of an aircraft relative to a platform.

    Args:
        t_ns: Time of touchdown.
        uav: The aircraft.
        platform: The platform at the same time.

    Returns:
        The record.
    """
    h = math.radians(platform.heading_deg)
    c, s = math.cos(h), math.sin(h)
    rx = uav.x - platform.x
    ry = uav.y - platform.y
    return Touchdown(
        t_ns=t_ns,
        dx=c * rx + s * ry,
        dy=-s * rx + c * ry,
        uav_x=uav.x,
        uav_y=uav.y,
        platform_x=platform.x,
        platform_y=platform.y,
        platform_heading_deg=platform.heading_deg,
    )


def _start_jitter(scenario: Scenario, rng: np.random.Generator) -> tuple[float, float, float]:
    """Draw the start's horizontal shift (uniform over a disc) and yaw turn."""
    radius = scenario.uav.start_jitter_m * math.sqrt(rng.random())
    angle = 2.0 * math.pi * rng.random()
    yaw = scenario.uav.yaw_jitter_deg * (2.0 * rng.random() - 1.0)
    return (radius * math.cos(angle), radius * math.sin(angle), yaw)


def initial_world_state(scenario: Scenario, params: WorldParams, rng: WorldRng) -> WorldState:
    """Return the world at time 0 of a scenario.

    The platform starts at the origin; the aircraft at the platform's start plus
    ``scenario.uav.start_m``, with the scenario's yaw, gimbal pitch and start velocity
    (at rest by default).

    Args:
        scenario: The scenario.
        params: The world's parameters (its platform and wind are used).
        rng: The random streams (the wind draws its initial gusts).

    Returns:
        The state.
    """
    platform = initial_platform_state(params.platform)
    sx, sy, sz = scenario.uav.start_m
    # Seeded jitter of the start, from its own stream so it moves no other draw.
    jx, jy, jyaw = _start_jitter(scenario, rng.start)
    uav = initial_uav_state(
        (platform.x + sx + jx, platform.y + sy + jy, sz),
        scenario.uav.yaw_deg + jyaw,
        scenario.uav.start_velocity_mps,
    )
    return WorldState(
        t_ns=0,
        uav=uav,
        gimbal=initial_gimbal_state(scenario.uav.gimbal_pitch_deg),
        platform=platform,
        wind=initial_wind_state(params.wind, rng.wind),
    )


def with_flight_command(state: WorldState, command: FlightControl) -> WorldState:
    """Receive a flight command now (stamped with ``state.t_ns`` for the timeout).

    Args:
        state: The world.
        command: The command.

    Returns:
        The world holding the command.
    """
    return WorldState(
        t_ns=state.t_ns,
        uav=state.uav,
        gimbal=state.gimbal,
        platform=state.platform,
        wind=state.wind,
        flight_command=command,
        flight_command_ns=state.t_ns,
        gimbal_command=state.gimbal_command,
        gimbal_command_ns=state.gimbal_command_ns,
        touchdown=state.touchdown,
    )


def with_gimbal_command(
    state: WorldState, command: GimbalCommand, params: WorldParams
) -> WorldState:
    """Receive a gimbal command now; it changes the gimbal's target at once.

    Args:
        state: The world.
        command: The command.
        params: The world's parameters (gimbal limits).

    Returns:
        The world with the command applied.
    """
    return WorldState(
        t_ns=state.t_ns,
        uav=state.uav,
        gimbal=apply_gimbal_command(state.gimbal, command, params.gimbal),
        platform=state.platform,
        wind=state.wind,
        flight_command=state.flight_command,
        flight_command_ns=state.flight_command_ns,
        gimbal_command=command,
        gimbal_command_ns=state.t_ns,
        touchdown=state.touchdown,
    )


def advance_world(state: WorldState, params: WorldParams, rng: WorldRng, t_ns: int) -> WorldState:
    """Integrate the world up to a time: the one integrator of the simulated world.

    Sub-steps end on multiples of ``params.max_step_ns``, on every camera frame stamp
    when ``params.camera_fps`` is set, and on ``t_ns``. In each, the aircraft feels the
    wind of the step's start and follows the last flight command if it is fresh at
    the step's start (`hil.sim.uav.uav_substep`), and the gimbal moves
    (`hil.sim.gimbal.gimbal_substep`); the gust grid is closed at the step's end
    (`hil.sim.wind.advance_cells`). The platform does not act on the aircraft, so it
    is evaluated once, at the end (or at touchdown): its motions are exact functions
    of time and of their own stream, whatever the steps. The step that reaches z = 0
    is the touchdown; after it only ``t_ns`` moves.

    The loop runs on plain floats and builds the frozen state once, at the end: this
    is the hot path of `hil land` and of training alike.

    Args:
        state: The world now.
        params: The world's parameters.
        rng: The random streams.
        t_ns: The time to reach, not before ``state.t_ns``.

    Returns:
        The world at ``t_ns``.

    Raises:
        ValueError: ``t_ns`` is before the world's time.
    """
    if t_ns < state.t_ns:
        raise ValueError(f"advance_to({t_ns}) is before the world's time {state.t_ns}")
    if t_ns == state.t_ns:
        return state
    if state.touchdown is not None:
        return dataclasses.replace(state, t_ns=t_ns)
    up, wind_params = params.uav, params.wind
    u, gim, wind = state.uav, state.gimbal, state.wind
    s: Kinematics = (u.x, u.y, u.z, u.vx, u.vy, u.vz, u.yaw_deg, u.yaw_rate_dps)
    landing, fresh, touched = u.landing, u.command_fresh, False
    g: GimbalAxis = (gim.pitch_deg, gim.target_pitch_deg, gim.speed_dps, gim.speed_left_ns)
    cell: GustCell = (wind.cell_ns, wind.gust0, wind.gust1)
    command = state.flight_command
    reduced = reduce_command(command, up) if command is not None else None
    cmd_ns, timeout = state.flight_command_ns, up.command_timeout_ns
    step, fps = params.max_step_ns, params.camera_fps
    t = state.t_ns
    # The next frame stamp and gust grid point, tracked rather than recomputed.
    stamp = t_ns if fps is None else frame_stamp_ns(newest_frame_index(t, fps) + 1, fps)
    next_cell = cell[0] + GUST_GRID_NS
    while t < t_ns:
        end = (t // step + 1) * step
        if end > t_ns:
            end = t_ns
        if stamp < end:
            end = stamp
        dt_ns = end - t
        fresh = reduced is not None and 0 <= t - cmd_ns <= timeout
        wx, wy = wind_at(t, cell, wind_params)
        s, landing, touched = uav_substep(
            s, landing, reduced if fresh else None, wx, wy, up, step_gains(up, dt_ns)
        )
        g = gimbal_substep(g, params.gimbal, dt_ns)
        t = end
        if t >= next_cell:
            cell = advance_cells(t, cell, wind_params, rng.wind)
            next_cell = cell[0] + GUST_GRID_NS
        if fps is not None and t == stamp:
            stamp = frame_stamp_ns(newest_frame_index(t, fps) + 1, fps)
        if touched:
            break
    uav = uav_state_of(s, landing, touched, fresh)
    platform = step_platform(state.platform, params.platform, t - state.platform.t_ns, rng.platform)
    return WorldState(
        t_ns if touched else t,
        uav,
        GimbalState(*g),
        platform,
        wind_state_of(t, cell, wind_params),
        state.flight_command,
        state.flight_command_ns,
        state.gimbal_command,
        state.gimbal_command_ns,
        touchdown_of(t, uav, platform) if touched else None,
    )


class World:
    """A scenario's world, stepped to the times the caller asks for.

    Args:
        scenario: The scenario (platform motion, wind, start pose, seed).
        seed: Overrides ``scenario.seed`` when given.
        uav_params: Aircraft dynamics (default `UavParams()`).
        gimbal_params: Gimbal limits (default `GimbalParams()`).
        max_step_ns: Longest physics sub-step (default 10 ms).
        camera_fps: End sub-steps on this camera's frame stamps too (default: no).
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int | None = None,
        *,
        uav_params: UavParams | None = None,
        gimbal_params: GimbalParams | None = None,
        max_step_ns: int = MAX_STEP_NS,
        camera_fps: int | None = None,
    ) -> None:
        if max_step_ns <= 0:
            raise ValueError(f"max_step_ns={max_step_ns!r}, expected > 0")
        if camera_fps is not None and camera_fps <= 0:
            raise ValueError(f"camera_fps={camera_fps!r}, expected > 0")
        self.scenario = scenario if seed is None else scenario.with_seed(seed)
        self.seed = self.scenario.seed
        self.params = WorldParams(
            uav=uav_params if uav_params is not None else UavParams(),
            gimbal=gimbal_params if gimbal_params is not None else GimbalParams(),
            platform=self.scenario.platform,
            wind=self.scenario.wind,
            max_step_ns=max_step_ns,
            camera_fps=camera_fps,
        )
        self.rng = WorldRng.from_seed(self.seed)
        self._state = initial_world_state(self.scenario, self.params, self.rng)

    @property
    def state(self) -> WorldState:
        """The world now."""
        return self._state

    @property
    def t_ns(self) -> int:
        """Stream time now."""
        return self._state.t_ns

    @property
    def touchdown(self) -> Touchdown | None:
        """The touchdown record, once the aircraft has touched down."""
        return self._state.touchdown

    def set_flight_command(self, command: FlightControl) -> None:
        """Receive a flight command at the current time.

        Args:
            command: The command; it replaces the previous one and is followed until
                it is older than the aircraft's command timeout.
        """
        self._state = with_flight_command(self._state, command)

    def drop_flight_command(self) -> None:
        """Forget the flight command: the aircraft hovers from now on, as with no command."""
        self._state = dataclasses.replace(self._state, flight_command=None)

    def set_gimbal_command(self, command: GimbalCommand) -> None:
        """Receive a gimbal command at the current time.

        Args:
            command: The command.
        """
        self._state = with_gimbal_command(self._state, command, self.params)

    def advance_to(self, t_ns: int) -> None:
        """Integrate up to a time, exactly.

        Sub-steps end on multiples of ``max_step_ns`` and on ``t_ns``. After
        touchdown the clock still moves to ``t_ns`` but nothing else changes.

        Args:
            t_ns: The time to reach; not before the current time.

        Raises:
            ValueError: ``t_ns`` is before the current time.
        """
        self._state = advance_world(self._state, self.params, self.rng, t_ns)

    def step(self, dt_ns: int) -> None:
        """Integrate for a duration (``advance_to(t_ns + dt_ns)``).

        Args:
            dt_ns: The duration, >= 0.
        """
        self.advance_to(self._state.t_ns + dt_ns)
