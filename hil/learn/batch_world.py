"""The simulated world for N landings at once: `hil.sim.world` as numpy arrays.

`BatchWorld` holds N independent worlds (aircraft, gimbal, platform, wind) as a
struct of arrays and integrates each to its own requested time, with the same
equations, constants and sub-step grid as the scalar `hil.sim.world.World`: sub-steps
end on the global 10 ms grid, on the requested time and, when a camera rate is
given, on every camera frame stamp (the training loop's world stops at each frame,
as `hil.learn.env.LandingEnv` does). Each world has its own random streams, made by
`hil.sim.world.stream_rng` from its seed exactly as `World` makes them, and the
same draws happen on the same 100 ms grids, so world ``i`` of a batch is the scalar
world of its scenario and seed, whatever the other worlds do.

How the work is split:

* The aircraft, gimbal and wind sub-step is vectorised over the worlds that move.
  When only a few worlds move (the tail of a round, when most worlds already wait
  for the agent), a per-world loop over plain floats runs the same equations
  instead, since numpy's per-call overhead would dominate (`scalar_below`).
* The platform does not act on the aircraft, so it is evaluated only where it is
  looked at (camera frames, touchdown, `platform_pose`), after the sub-steps and in
  time order: vectorised from its closed forms or the random walk's cells (closed
  per world with the scalar `hil.sim.platform.step_platform`, every 100 ms of
  stream time), or, for a few looks, with `step_platform` itself per world.
* Gust draws are per world, on the 100 ms grid (a world without gusts skips them:
  its wind is the mean either way).

What matches the scalar `World` (same scenario, seed, commands and times):

* Bit for bit: every random draw; the wind (pure arithmetic on the draws); the
  start state; all integer time keeping; the gimbal; the platform of the
  ``static``, ``linear`` and ``waypoints`` motions (their trigonometry is of
  constants, evaluated once with `math`); the aircraft's step arithmetic, which
  follows `hil.sim.uav.step_uav` operation by operation, with its ``exp`` gains
  and ``hypot`` limit taken from `math` as the scalar code does.
* Bit for bit where numpy's float64 ``sin``/``cos`` agree with the C library's
  (they do on the x86-64 glibc machine this was written on, checked over 2e5
  arguments; elsewhere to about 1 ulp): the vectorised path's heading rotation and
  its ``circle`` and ``random_walk`` poses. The per-world path uses `math` and is
  bit for bit everywhere. The tests check every state field to 1e-9; here they
  agree exactly (the summation order of every expression is the scalar code's).
* `Touchdown` records are computed with `math`, as `hil.sim.world.touchdown_of`.
* Not kept: the zero gusts of a world without gusts may differ in the sign of
  zero (``-0.0`` against ``0.0``), which changes no wind value.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.core.command import (
    CoordinateSystem,
    FlightControl,
    GimbalCommand,
    GimbalMode,
    RollPitchMode,
    VerticalMode,
    YawMode,
)
from hil.sim.gimbal import PITCH_MAX_DEG, PITCH_MIN_DEG, GimbalParams, GimbalState
from hil.sim.platform import (
    WALK_GRID_NS,
    PlatformParams,
    PlatformState,
    step_platform,
)
from hil.sim.scenario import Scenario
from hil.sim.uav import GRAVITY_MPS2, UavParams, UavState
from hil.sim.wind import GUST_GRID_NS, WindState
from hil.sim.world import (
    MAX_STEP_NS,
    Touchdown,
    WorldParams,
    WorldRng,
    WorldState,
    initial_world_state,
)

__all__ = ["FRAME_FIELDS", "BatchWorld"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_NS = 1_000_000_000

# --- float columns of the state (one row per world) ----------------------------------
_X, _Y, _Z, _VX, _VY, _VZ, _YAW, _RATE = range(8)
_PITCH, _GTARGET, _GSPEED = 8, 9, 10
_WMX, _WMY, _G0X, _G0Y, _G1X, _G1Y = 11, 12, 13, 14, 15, 16
# The last flight command, reduced to what the sub-step reads (see _command_row).
_CA, _CB, _CVZ, _CYAW = 17, 18, 19, 20
# The wind inside its gust cell is P + Q * frac (P = mean + gust0, Q = gust1 - gust0).
_WPX, _WPY, _WQX, _WQY = 21, 22, 23, 24
_NF = 25
# --- int columns -------------------------------------------------------------------
_T, _CMD_NS, _WCELL, _GLEFT = range(4)
_NI = 4
# --- bool columns ------------------------------------------------------------------
_LANDING, _TOUCHED, _FRESH, _HAS_CMD = range(4)
_C_ANGLE, _C_BODY, _C_VPOS, _C_YHEAD, _C_LAND, _GUSTY = range(4, 10)
_NB = 10

#: Columns of a recorded camera frame (`BatchWorld.frames`).
FRAME_FIELDS = ("x", "y", "z", "yaw_deg", "vx", "vy", "pitch_deg", "px", "py", "pheading_deg")
_NFR = len(FRAME_FIELDS)

#: The closed-form motions draw nothing; `step_platform` still wants a generator.
_NO_RNG = np.random.default_rng(0)

# Platform motions, as codes.
_STATIC, _LINEAR, _CIRCLE, _WAYPOINTS, _WALK = range(5)
_MOTION_CODE = {"static": _STATIC, "linear": _LINEAR, "circle": _CIRCLE}
_MOTION_CODE |= {"waypoints": _WAYPOINTS, "random_walk": _WALK}


def _wrap(angle: float) -> float:
    """`hil.sim.uav.wrap_deg`."""
    return (angle + 180.0) % 360.0 - 180.0


def _wrap_a(angle: FloatArray) -> FloatArray:
    """`_wrap` over an array (numpy's ``%`` on floats is Python's)."""
    return np.asarray((angle + 180.0) % 360.0 - 180.0, dtype=np.float64)


def _frac_of(t: IntArray, ints: IntArray) -> FloatArray:
    """Where in its gust cell each world is (`hil.sim.wind`'s ``frac``)."""
    frac: FloatArray = (t - ints[:, _WCELL]) / GUST_GRID_NS
    return frac


def _clamp(value: float, limit: float) -> float:
    """`hil.sim.uav._clamp`: clamp to [-limit, limit], NaN counts as 0."""
    if value != value:  # NaN
        return 0.0
    return -limit if value < -limit else (limit if value > limit else value)


def _clamp_pitch(value: float) -> float:
    """`hil.sim.gimbal._clamp_pitch`."""
    return PITCH_MIN_DEG if value < PITCH_MIN_DEG else min(value, PITCH_MAX_DEG)


@dataclass(frozen=True, slots=True)
class _StepConsts:
    """What one sub-step length gives, computed once per length with `math`."""

    dt: float
    gain_h: float
    gain_v: float
    gain_r: float
    max_dv: float
    max_dvz: float
    k_w: float
    half: float
    gimbal_move: float


class BatchWorld:
    """N worlds stepped together (module docstring).

    Worlds are set up with `reset`; until then a world holds a placeholder and must
    not be advanced.

    Args:
        n: Number of worlds.
        uav_params: Aircraft dynamics of every world (default `UavParams()`).
        gimbal_params: Gimbal limits of every world (default `GimbalParams()`).
        max_step_ns: Longest physics sub-step (default 10 ms, as `World`).
        camera_fps: When set, sub-steps also end on every frame stamp
            ``floor(k * 1e9 / camera_fps)`` and the frames are recorded.
        frame_history: How many of the newest frames to keep per world (>= 1).
        scalar_below: Advance with the per-world float loop when fewer worlds than
            this move, and look at the platform per world when fewer looks than this
            are asked for (0: always vectorised).

    Raises:
        ValueError: An argument is out of range.
    """

    def __init__(
        self,
        n: int,
        *,
        uav_params: UavParams | None = None,
        gimbal_params: GimbalParams | None = None,
        max_step_ns: int = MAX_STEP_NS,
        camera_fps: int | None = None,
        frame_history: int = 1,
        scalar_below: int = 32,
    ) -> None:
        if n < 1:
            raise ValueError(f"n={n!r}, expected >= 1")
        if max_step_ns <= 0:
            raise ValueError(f"max_step_ns={max_step_ns!r}, expected > 0")
        if camera_fps is not None and camera_fps <= 0:
            raise ValueError(f"camera_fps={camera_fps!r}, expected > 0")
        if frame_history < 1:
            raise ValueError(f"frame_history={frame_history!r}, expected >= 1")
        self.n = n
        self.uav_params = uav_params if uav_params is not None else UavParams()
        self.gimbal_params = gimbal_params if gimbal_params is not None else GimbalParams()
        self.max_step_ns = max_step_ns
        self.camera_fps = camera_fps
        self.frame_history = frame_history
        self.scalar_below = scalar_below
        self._f = np.zeros((n, _NF))
        self._i = np.zeros((n, _NI), np.int64)
        self._b = np.zeros((n, _NB), np.bool_)
        self._consts: dict[int, _StepConsts] = {}
        # Per world, not on the hot path.
        self._scenarios: list[Scenario | None] = [None] * n
        self._wind_rng: list[np.random.Generator | None] = [None] * n
        self._platform_rng: list[np.random.Generator | None] = [None] * n
        self._wind_rho = [0.0] * n
        self._wind_scale = [0.0] * n
        self._flight: list[FlightControl | None] = [None] * n
        self._gimbal_cmd: list[GimbalCommand | None] = [None] * n
        self._gimbal_cmd_ns = [0] * n
        # Platform: motion, constants of the closed forms, random-walk cells.
        self._motion = np.zeros(n, np.int8)
        self._platform_params: list[PlatformParams] = [PlatformParams()] * n
        self._p_state0: list[PlatformState] = [PlatformState(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)] * n
        self._p_speed = np.zeros(n)
        self._p_head = np.zeros(n)  # wrapped heading of static/linear
        self._p_cos = np.zeros(n)  # linear: cos/sin of the heading
        self._p_sin = np.zeros(n)
        self._p_r = np.ones(n)  # circle
        self._p_h0 = np.zeros(n)
        self._p_w = np.zeros(n)  # circle: speed / r, rad/s
        self._p_sinh0 = np.zeros(n)
        self._p_cosh0 = np.zeros(n)
        self._p_rate = np.zeros(n)  # circle: turn rate, deg/s
        self._p_init = np.zeros((n, 5))  # pose at t = 0: heading, speed, vx, vy, rate
        # Waypoints: x0 y0 x1 y1 start end length heading cos sin per leg.
        self._legs = np.zeros((n, 1, 10))
        self._n_legs = np.ones(n, np.int64)
        self._p_total = np.zeros(n)
        self._w_cell = np.zeros(n, np.int64)  # random walk
        self._w_state = np.zeros((n, 5))  # cell x, y, heading; speed; turn rate
        # Touchdown: time, dx, dy, uav x, y, platform x, y, heading.
        self._td_t = np.zeros(n, np.int64)
        self._td = np.zeros((n, 7))
        # Camera frames: a ring of the newest `frame_history` frames per world.
        self._ring = np.zeros((frame_history, n, _NFR))
        self._ring_index = np.full((frame_history, n), -1, np.int64)
        # Platform looks deferred to the end of an advance (rows, times, slot; -1 = td).
        self._deferred: list[tuple[int, int, int]] = []

    # --- set-up ----------------------------------------------------------------------

    def reset(self, i: int, scenario: Scenario, seed: int | None = None) -> None:
        """Start world ``i`` at time 0 of a scenario (as ``World(scenario, seed)``).

        Args:
            i: The world.
            scenario: The scenario.
            seed: Overrides ``scenario.seed`` when given.
        """
        scenario = scenario if seed is None else scenario.with_seed(seed)
        params = WorldParams(
            uav=self.uav_params,
            gimbal=self.gimbal_params,
            platform=scenario.platform,
            wind=scenario.wind,
            max_step_ns=self.max_step_ns,
        )
        rng = WorldRng.from_seed(scenario.seed)
        s0 = initial_world_state(scenario, params, rng)
        self._scenarios[i] = scenario
        self._wind_rng[i] = rng.wind
        self._platform_rng[i] = rng.platform
        self._flight[i] = None
        self._gimbal_cmd[i] = None
        self._gimbal_cmd_ns[i] = 0
        uav, gim, wind = s0.uav, s0.gimbal, s0.wind
        wp = scenario.wind
        row = np.zeros(_NF)
        row[[_X, _Y, _Z, _VX, _VY, _VZ, _YAW, _RATE]] = (
            uav.x, uav.y, uav.z, uav.vx, uav.vy, uav.vz, uav.yaw_deg, uav.yaw_rate_dps,
        )  # fmt: skip
        row[[_PITCH, _GTARGET, _GSPEED]] = (gim.pitch_deg, gim.target_pitch_deg, gim.speed_dps)
        row[[_WMX, _WMY]] = wp.mean_mps
        row[[_G0X, _G0Y, _G1X, _G1Y]] = (*wind.gust0, *wind.gust1)
        row[[_WPX, _WPY]] = (wp.mean_mps[0] + wind.gust0[0], wp.mean_mps[1] + wind.gust0[1])
        row[[_WQX, _WQY]] = (wind.gust1[0] - wind.gust0[0], wind.gust1[1] - wind.gust0[1])
        self._f[i] = row
        self._i[i] = (0, 0, wind.cell_ns, gim.speed_left_ns)
        self._b[i] = False
        self._b[i, _LANDING] = uav.landing
        self._b[i, _GUSTY] = wp.gust_mps > 0.0
        # As hil.sim.wind._ou_next.
        rho = math.exp(-GUST_GRID_NS * 1e-9 / wp.gust_tau_s)
        self._wind_rho[i] = rho
        self._wind_scale[i] = wp.gust_mps * math.sqrt(1.0 - rho * rho)
        self._reset_platform(i, scenario.platform, s0.platform)
        self._td_t[i] = 0
        self._td[i] = 0.0
        self._ring_index[:, i] = -1
        if self.camera_fps is not None:
            # Frame 0 is captured at t = 0, before any step.
            p = s0.platform
            self._ring_index[0, i] = 0
            self._ring[0, i] = (
                uav.x, uav.y, uav.z, uav.yaw_deg, uav.vx, uav.vy, gim.pitch_deg,
                p.x, p.y, p.heading_deg,
            )  # fmt: skip

    def _reset_platform(self, i: int, p: PlatformParams, s0: PlatformState) -> None:
        self._platform_params[i] = p
        self._p_state0[i] = s0
        code = _MOTION_CODE[p.motion]
        self._motion[i] = code
        self._p_speed[i] = p.speed_mps
        self._p_head[i] = _wrap(p.heading_deg)
        h = math.radians(p.heading_deg)
        self._p_cos[i] = math.cos(h)
        self._p_sin[i] = math.sin(h)
        self._p_r[i] = p.radius_m
        self._p_h0[i] = h
        self._p_w[i] = p.speed_mps / p.radius_m
        self._p_sinh0[i] = math.sin(h)
        self._p_cosh0[i] = math.cos(h)
        self._p_rate[i] = math.degrees(p.speed_mps / p.radius_m)
        self._p_init[i] = (s0.heading_deg, s0.speed_mps, s0.vx, s0.vy, s0.turn_rate_dps)
        if code == _WAYPOINTS:
            self._set_legs(i, p)
        self._w_cell[i] = s0.cell_ns
        self._w_state[i] = (
            s0.cell_x, s0.cell_y, s0.cell_heading_deg, s0.speed_mps, s0.turn_rate_dps,
        )  # fmt: skip

    def _set_legs(self, i: int, p: PlatformParams) -> None:
        """The waypoint loop's legs, with the trigonometry of their headings."""
        points = [(0.0, 0.0), *((float(x), float(y)) for x, y in p.waypoints_m), (0.0, 0.0)]
        rows = []
        start = 0.0
        for (x0, y0), (x1, y1) in itertools.pairwise(points):
            length = math.hypot(x1 - x0, y1 - y0)
            heading = math.degrees(math.atan2(y1 - y0, x1 - x0))
            h = math.radians(heading)
            # The scalar code keeps (start, length) and tests s < start + length.
            end = start + length
            rows.append((x0, y0, x1, y1, start, end, length, heading, math.cos(h), math.sin(h)))
            start += length
        if len(rows) > self._legs.shape[1]:
            grown = np.zeros((self.n, len(rows), 10))
            grown[:, : self._legs.shape[1]] = self._legs
            self._legs = grown
        self._legs[i] = 0.0
        self._legs[i, : len(rows)] = rows
        self._n_legs[i] = len(rows)
        self._p_total[i] = rows[-1][5]

    # --- commands --------------------------------------------------------------------

    def set_flight_commands(self, rows: list[int], commands: list[FlightControl]) -> None:
        """Receive flight commands now (as `World.set_flight_command`, per world).

        Args:
            rows: The worlds (each at most once).
            commands: One command per world.
        """
        if not rows:
            return
        consts = [self._command_row(c) for c in commands]
        for i, c in zip(rows, commands, strict=True):
            self._flight[i] = c
        idx = np.asarray(rows, np.int64)
        values = np.array([c[0] for c in consts])
        self._f[idx, _CA : _CYAW + 1] = values
        self._b[idx, _C_ANGLE : _C_LAND + 1] = np.array([c[1] for c in consts], np.bool_)
        self._b[idx, _HAS_CMD] = True
        self._i[idx, _CMD_NS] = self._i[idx, _T]

    def _command_row(
        self, c: FlightControl
    ) -> tuple[tuple[float, float, float, float], tuple[bool, bool, bool, bool, bool]]:
        """What the sub-step reads of a command: its clamped, constant parts."""
        p = self.uav_params
        if c.roll_pitch_mode == RollPitchMode.ANGLE:
            lim = p.tilt_limit_deg
            ca = GRAVITY_MPS2 * math.tan(math.radians(_clamp(c.pitch, lim)))  # a_pitch
            cb = GRAVITY_MPS2 * math.tan(math.radians(_clamp(c.roll, lim)))  # a_roll
        else:
            ca = _clamp(c.roll, p.horizontal_limit_mps)
            cb = _clamp(c.pitch, p.horizontal_limit_mps)
        if c.vertical_mode == VerticalMode.VELOCITY:
            cvz = _clamp(c.vertical_throttle, p.vertical_limit_mps)
        else:
            cvz = 0.0 if c.vertical_throttle != c.vertical_throttle else c.vertical_throttle
        if c.yaw_mode == YawMode.ANGULAR_VELOCITY:
            cyaw = -_clamp(c.yaw, p.yaw_rate_limit_dps)
        else:
            cyaw = 90.0 if c.yaw != c.yaw else c.yaw
        flags = (
            c.roll_pitch_mode == RollPitchMode.ANGLE,
            c.coordinate_system == CoordinateSystem.BODY,
            c.vertical_mode == VerticalMode.POSITION,
            c.yaw_mode == YawMode.ANGLE,
            bool(c.land),
        )
        return (ca, cb, cvz, cyaw), flags

    def set_gimbal_commands(self, rows: list[int], commands: list[GimbalCommand]) -> None:
        """Receive gimbal commands now (as `World.set_gimbal_command`, per world).

        Args:
            rows: The worlds.
            commands: One command per world.
        """
        limit = self.gimbal_params.rate_limit_dps
        duration = self.gimbal_params.speed_duration_ns
        for i, c in zip(rows, commands, strict=True):
            self._gimbal_cmd[i] = c
            self._gimbal_cmd_ns[i] = int(self._i[i, _T])
            value = c.pitch
            if not math.isfinite(value):
                continue
            row = self._f[i]
            if c.mode == GimbalMode.ABSOLUTE_ANGLE:
                row[_GTARGET] = _clamp_pitch(value)
            elif c.mode == GimbalMode.RELATIVE_ANGLE:
                row[_GTARGET] = _clamp_pitch(float(row[_GTARGET]) + value)
            else:
                row[_GTARGET] = row[_PITCH]
                row[_GSPEED] = max(-limit, min(limit, value))
                self._i[i, _GLEFT] = duration
                continue
            row[_GSPEED] = 0.0
            self._i[i, _GLEFT] = 0

    # --- reading ---------------------------------------------------------------------

    @property
    def t_ns(self) -> IntArray:
        """Stream time of every world (a read-only view)."""
        view = self._i[:, _T]
        view.flags.writeable = False
        return view

    @property
    def touched_down(self) -> BoolArray:
        """Whether each world's aircraft has touched down (a read-only view)."""
        view = self._b[:, _TOUCHED]
        view.flags.writeable = False
        return view

    def uav_columns(self) -> FloatArray:
        """(n, 8) copy of x, y, z, vx, vy, vz, yaw_deg, yaw_rate_dps of every aircraft."""
        return self._f[:, _X : _RATE + 1].copy()

    def gimbal_pitch(self) -> FloatArray:
        """(n,) gimbal pitch of every world, degrees."""
        return self._f[:, _PITCH].copy()

    def frames(self, rows: IntArray, indices: IntArray) -> FloatArray:
        """Recorded camera frames (`FRAME_FIELDS` columns).

        Args:
            rows: The worlds.
            indices: Frame index per world; it must be one of the newest
                ``frame_history`` frames of that world.

        Returns:
            (len(rows), 10) array.

        Raises:
            ValueError: A frame is not held (too old, not yet captured, or no camera).
        """
        slots = indices % self.frame_history
        if not np.array_equal(self._ring_index[slots, rows], indices):
            raise ValueError("frames(): a requested frame is not in the history")
        return self._ring[slots, rows]

    def touchdown(self, i: int) -> Touchdown | None:
        """The touchdown record of world ``i``, once it has touched down."""
        if not self._b[i, _TOUCHED]:
            return None
        dx, dy, ux, uy, px, py, ph = self._td[i].tolist()
        return Touchdown(int(self._td_t[i]), dx, dy, ux, uy, px, py, ph)

    def platform_pose(self, rows: IntArray, *, with_velocity: bool = False) -> FloatArray:
        """(len(rows), 3) platform x, y, heading now (at touchdown once touched down).

        With ``with_velocity``, (len(rows), 5): and vx, vy (0 once touched down: only
        relative to the aircraft on its deck is it asked for).
        """
        out = np.zeros((len(rows), 5 if with_velocity else 3))
        touched = self._b[rows, _TOUCHED]
        out[touched, :3] = self._td[rows[touched], 4:7]
        moving = ~touched
        if moving.any():
            sel = rows[moving]
            looks = self._platform_looks(sel, self._i[sel, _T])
            out[moving, :3] = looks[:, :3]
            if with_velocity:
                out[moving, 3:5] = looks[:, 4:6]
        return out

    def _platform_looks(self, rows: IntArray, times: IntArray) -> FloatArray:
        """`_platform_eval`, or per world when there are few (`scalar_below`)."""
        if len(rows) < self.scalar_below:
            return np.array(
                [
                    self._platform_one(i, t)
                    for i, t in zip(rows.tolist(), times.tolist(), strict=True)
                ]
            ).reshape(len(rows), 9)
        return self._platform_eval(rows, times)

    def state(self, i: int) -> WorldState:
        """World ``i`` as the scalar `WorldState` (for tests and diagnostics)."""
        f = self._f[i].tolist()
        t, cmd_ns, wcell, gleft = (int(v) for v in self._i[i])
        b = self._b[i].tolist()
        touched = b[_TOUCHED]
        now = int(self._td_t[i]) if touched else t
        uav = UavState(
            x=f[_X],
            y=f[_Y],
            z=f[_Z],
            vx=f[_VX],
            vy=f[_VY],
            vz=f[_VZ],
            yaw_deg=f[_YAW],
            yaw_rate_dps=f[_RATE],
            landing=b[_LANDING],
            touched_down=touched,
            command_fresh=b[_FRESH],
        )
        gimbal = GimbalState(f[_PITCH], f[_GTARGET], f[_GSPEED], gleft)
        g0, g1 = (f[_G0X], f[_G0Y]), (f[_G1X], f[_G1Y])
        frac = (now - wcell) / GUST_GRID_NS
        wind = WindState(
            t_ns=now,
            x=f[_WMX] + g0[0] + (g1[0] - g0[0]) * frac,
            y=f[_WMY] + g0[1] + (g1[1] - g0[1]) * frac,
            cell_ns=wcell,
            gust0=g0,
            gust1=g1,
        )
        rows = np.array([i], np.int64)
        pe = self._platform_looks(rows, np.array([now], np.int64))[0].tolist()
        ws = self._w_state[i].tolist()
        platform = PlatformState(
            x=pe[0],
            y=pe[1],
            heading_deg=pe[2],
            speed_mps=pe[3],
            vx=pe[4],
            vy=pe[5],
            t_ns=now,
            turn_rate_dps=pe[6],
            leg=int(pe[7]),
            lap=int(pe[8]),
            cell_ns=int(self._w_cell[i]) if self._motion[i] == _WALK else 0,
            cell_x=ws[0] if self._motion[i] == _WALK else 0.0,
            cell_y=ws[1] if self._motion[i] == _WALK else 0.0,
            cell_heading_deg=ws[2] if self._motion[i] == _WALK else 0.0,
        )
        return WorldState(
            t_ns=t,
            uav=uav,
            gimbal=gimbal,
            platform=platform,
            wind=wind,
            flight_command=self._flight[i],
            flight_command_ns=cmd_ns,
            gimbal_command=self._gimbal_cmd[i],
            gimbal_command_ns=self._gimbal_cmd_ns[i],
            touchdown=self.touchdown(i),
        )

    # --- the platform ----------------------------------------------------------------

    def _platform_eval(self, rows: IntArray, times: IntArray) -> FloatArray:
        """Platform of each world at a time, not before its last look.

        Returns:
            (len(rows), 9): x, y, heading, speed, vx, vy, turn rate, leg, lap.
        """
        m = len(rows)
        out = np.zeros((m, 9))
        codes = self._motion[rows]
        t = times * 1e-9
        for code in np.unique(codes).tolist():
            sel = codes == code
            r, ts, tn = rows[sel], t[sel], times[sel]
            if code == _STATIC:
                out[sel, 2] = self._p_head[r]
            elif code == _LINEAR:
                speed = self._p_speed[r]
                d = speed * ts
                cos, sin = self._p_cos[r], self._p_sin[r]
                block = np.column_stack([d * cos, d * sin, self._p_head[r], speed])
                out[sel, 0:4] = block
                out[sel, 4] = speed * cos
                out[sel, 5] = speed * sin
            elif code == _CIRCLE:
                out[sel] = self._circle(r, ts)
            elif code == _WAYPOINTS:
                out[sel] = self._waypoints(r, tn)
            else:
                out[sel] = self._walk(r, tn)
        # Time 0 is the initial state (its heading is wrapped once, not twice).
        zero = times == 0
        if zero.any():
            r = rows[zero]
            out[zero, 0:2] = 0.0
            out[zero, 2:7] = self._p_init[r]
            out[zero, 7:9] = 0.0
        return out

    def _platform_one(self, i: int, t_ns: int) -> tuple[float, ...]:
        """`_platform_eval` of one world, with the scalar `step_platform` itself."""
        if t_ns == 0:
            heading, speed, vx, vy, rate = self._p_init[i].tolist()
            return (0.0, 0.0, heading, speed, vx, vy, rate, 0.0, 0.0)
        params = self._platform_params[i]
        if self._motion[i] == _WALK:
            rng = self._platform_rng[i]
            assert rng is not None
            cx, cy, ch, speed, rate = self._w_state[i].tolist()
            cell = int(self._w_cell[i])
            # Start a nanosecond before the cell so that even t_ns == cell is stepped.
            start = PlatformState(
                x=cx, y=cy, heading_deg=ch, speed_mps=speed, vx=0.0, vy=0.0, t_ns=cell - 1,
                turn_rate_dps=rate, cell_ns=cell, cell_x=cx, cell_y=cy, cell_heading_deg=ch,
            )  # fmt: skip
            st = step_platform(start, params, t_ns - cell + 1, rng)
            self._w_cell[i] = st.cell_ns
            self._w_state[i] = (
                st.cell_x, st.cell_y, st.cell_heading_deg, st.speed_mps, st.turn_rate_dps,
            )  # fmt: skip
        else:
            st = step_platform(self._p_state0[i], params, t_ns, _NO_RNG)
        return (
            st.x, st.y, st.heading_deg, st.speed_mps, st.vx, st.vy, st.turn_rate_dps,
            float(st.leg), float(st.lap),
        )  # fmt: skip

    def _circle(self, rows: IntArray, t: FloatArray) -> FloatArray:
        r, speed = self._p_r[rows], self._p_speed[rows]
        h = self._p_h0[rows] + self._p_w[rows] * t
        x = r * (np.sin(h) - self._p_sinh0[rows])
        y = r * (self._p_cosh0[rows] - np.cos(h))
        heading = np.degrees(h)
        hh = np.radians(heading)
        z = np.zeros(len(rows))
        return np.column_stack(
            [x, y, _wrap_a(heading), speed, speed * np.cos(hh), speed * np.sin(hh),
             self._p_rate[rows], z, z]
        )  # fmt: skip

    def _waypoints(self, rows: IntArray, times: IntArray) -> FloatArray:
        m = len(rows)
        out = np.zeros((m, 9))
        speed, total = self._p_speed[rows], self._p_total[rows]
        legs, n_legs = self._legs[rows], self._n_legs[rows]
        out[:, 2] = self._p_head[rows]
        go = total > 0.0
        if not go.any():
            return out
        travelled = speed * times * 1e-9
        lap = np.floor_divide(travelled, np.where(go, total, 1.0))
        s = travelled - lap * total
        valid = np.arange(legs.shape[1])[None, :] < n_legs[:, None]
        hit = valid & (s[:, None] < legs[:, :, 5]) & (legs[:, :, 6] > 0.0)
        index = np.where(hit.any(axis=1), hit.argmax(axis=1), n_legs - 1)
        leg = legs[np.arange(m), index]
        x0, y0, x1, y1, start, ln = (leg[:, k] for k in (0, 1, 2, 3, 4, 6))
        pos = ln > 0.0
        frac = np.where(pos, np.minimum(1.0, (s - start) / np.where(pos, ln, 1.0)), 1.0)
        block = np.column_stack(
            [x0 + (x1 - x0) * frac, y0 + (y1 - y0) * frac, _wrap_a(leg[:, 7]), speed,
             speed * leg[:, 8], speed * leg[:, 9], np.zeros(m), index, lap]
        )  # fmt: skip
        out[go] = block[go]
        return out

    def _walk(self, rows: IntArray, times: IntArray) -> FloatArray:
        """Random walk: close the cells up to the times (per world), then the arcs."""
        late = times >= self._w_cell[rows] + WALK_GRID_NS
        for i, t in zip(rows[late].tolist(), times[late].tolist(), strict=True):
            self._close_cells(i, t)
        cell = self._w_cell[rows]
        ws = self._w_state[rows]
        cx, cy, ch, speed, rate = ws[:, 0], ws[:, 1], ws[:, 2], ws[:, 3], ws[:, 4]
        tau = (times - cell) * 1e-9
        # hil.sim.platform._arc, operation by operation.
        half = 0.5 * np.radians(rate) * tau
        small = np.abs(half) < 1e-4
        sinc = np.where(small, 1.0 - half * half / 6.0, np.sin(half) / np.where(small, 1.0, half))
        chord = speed * tau * sinc
        mid = np.radians(ch) + half
        heading = _wrap_a(ch + rate * tau)
        h = np.radians(heading)
        z = np.zeros(len(rows))
        return np.column_stack(
            [cx + chord * np.cos(mid), cy + chord * np.sin(mid), heading, speed,
             speed * np.cos(h), speed * np.sin(h), rate, z, z]
        )  # fmt: skip

    def _close_cells(self, i: int, t_ns: int) -> None:
        """Close world ``i``'s random-walk cells up to ``t_ns`` with the scalar code."""
        cx, cy, ch, speed, rate = self._w_state[i].tolist()
        cell = int(self._w_cell[i])
        rng = self._platform_rng[i]
        assert rng is not None
        start = PlatformState(
            x=cx, y=cy, heading_deg=ch, speed_mps=speed, vx=0.0, vy=0.0, t_ns=cell,
            turn_rate_dps=rate, cell_ns=cell, cell_x=cx, cell_y=cy, cell_heading_deg=ch,
        )  # fmt: skip
        end = step_platform(start, self._platform_params[i], t_ns - cell, rng)
        self._w_cell[i] = end.cell_ns
        self._w_state[i] = (
            end.cell_x, end.cell_y, end.cell_heading_deg, end.speed_mps, end.turn_rate_dps,
        )  # fmt: skip

    # --- integration -----------------------------------------------------------------

    def _step_consts(self, dt_ns: int) -> _StepConsts:
        c = self._consts.get(dt_ns)
        if c is None:
            p = self.uav_params
            dt = dt_ns * 1e-9
            c = _StepConsts(
                dt=dt,
                gain_h=1.0 - math.exp(-dt / p.horizontal_tau_s),
                gain_v=1.0 - math.exp(-dt / p.vertical_tau_s),
                gain_r=1.0 - math.exp(-dt / p.yaw_rate_tau_s),
                max_dv=p.horizontal_accel_mps2 * dt,
                max_dvz=p.vertical_accel_mps2 * dt,
                k_w=p.wind_coupling_per_s * dt,
                half=0.5 * dt,
                gimbal_move=self.gimbal_params.rate_limit_dps * dt_ns * 1e-9,
            )
            self._consts[dt_ns] = c
        return c

    def advance_to(self, targets: IntArray) -> None:
        """Integrate each world up to its own time (as `World.advance_to`, per world).

        Sub-steps end on multiples of ``max_step_ns``, on the target and, with a
        camera, on every frame stamp; frames are recorded as they are passed (the
        newest ``frame_history`` before each target). After touchdown only the clock
        moves.

        Args:
            targets: (n,) times; a world whose target is its current time stays.

        Raises:
            ValueError: A target is before its world's time.
        """
        targets = np.asarray(targets, np.int64)
        t = self._i[:, _T]
        if targets.shape != (self.n,):
            raise ValueError(f"targets has shape {targets.shape}, expected ({self.n},)")
        if np.any(targets < t):
            i = int(np.argmax(targets < t))
            raise ValueError(f"advance_to: world {i} target {targets[i]} is before {t[i]}")
        # A touched-down world is frozen; only its clock moves.
        frozen = self._b[:, _TOUCHED] & (targets > t)
        self._i[frozen, _T] = targets[frozen]
        rows = np.flatnonzero((targets > t) & ~self._b[:, _TOUCHED])
        if rows.size:
            if rows.size < self.scalar_below:
                for i in rows.tolist():
                    self._advance_one(i, int(targets[i]))
            else:
                self._advance_block(rows, targets[rows])
        self._resolve_deferred()

    def _need_from(self, targets: IntArray) -> IntArray:
        """Oldest frame index worth recording before each target."""
        fps = self.camera_fps
        assert fps is not None
        return (fps * (targets + 1) - 1) // _NS - (self.frame_history - 1)

    def _defer(self, rows: list[int], times: list[int], slots: list[int]) -> None:
        """Queue platform looks (in time order per world); slot -1 is a touchdown."""
        self._deferred.extend(zip(rows, times, slots, strict=True))

    def _resolve_deferred(self) -> None:
        """Fill in the platform of recorded frames and touchdowns, in time order."""
        entries = self._deferred
        if not entries:
            return
        self._deferred = []
        if len(entries) < self.scalar_below:
            for i, t, slot in entries:
                pose = self._platform_one(i, t)[:3]
                if slot >= 0:
                    self._ring[slot, i, 7:10] = pose
                else:
                    self._record_touchdown(i, t, pose)
            return
        # Vectorised in rounds: a world's k-th look in round k keeps the time order.
        seen: dict[int, int] = {}
        ranks = []
        for i, _, _ in entries:
            r = seen.get(i, 0)
            seen[i] = r + 1
            ranks.append(r)
        rows = np.array([e[0] for e in entries], np.int64)
        times = np.array([e[1] for e in entries], np.int64)
        slots = np.array([e[2] for e in entries], np.int64)
        rank = np.array(ranks)
        for r in range(max(ranks) + 1):
            sel = rank == r
            rr, tt, ss = rows[sel], times[sel], slots[sel]
            poses = self._platform_eval(rr, tt)[:, :3]
            frame = ss >= 0
            if frame.any():
                self._ring[ss[frame], rr[frame], 7:10] = poses[frame]
            for k in np.flatnonzero(~frame).tolist():
                self._record_touchdown(int(rr[k]), int(tt[k]), poses[k].tolist())

    def _record_touchdown(self, i: int, t_ns: int, pose: Sequence[float]) -> None:
        """As `hil.sim.world.touchdown_of`."""
        px, py, ph = pose
        ux, uy = float(self._f[i, _X]), float(self._f[i, _Y])
        h = math.radians(ph)
        c, s = math.cos(h), math.sin(h)
        rx, ry = ux - px, uy - py
        self._td_t[i] = t_ns
        self._td[i] = (c * rx + s * ry, -s * rx + c * ry, ux, uy, px, py, ph)

    def _advance_block(self, rows: IntArray, targets: IntArray) -> None:
        """Vectorised sub-steps of the worlds in ``rows`` up to their targets."""
        f, ints, b = self._f[rows], self._i[rows], self._b[rows]
        step = self.max_step_ns
        fps = self.camera_fps
        need = self._need_from(targets) if fps is not None else targets
        plan = self._plan(f, ints, b, targets)
        while True:
            t = ints[:, _T]
            end = np.minimum((t // step + 1) * step, targets)
            if fps is not None:
                nxt = (fps * (t + 1) - 1) // _NS + 1
                stamp = (nxt * _NS) // fps
                end = np.minimum(end, stamp)
            self._substep(rows, f, ints, b, end, plan)
            touched = b[:, _TOUCHED]
            if fps is not None:
                hit = (end == stamp) & (nxt >= need) & ~touched
                if hit.any():
                    self._record_frames(rows[hit], nxt[hit], end[hit], f[hit])
            if touched.any():
                down = rows[touched].tolist()
                self._defer(down, end[touched].tolist(), [-1] * len(down))
            done = touched | (end >= targets)
            if done.any():
                self._f[rows[done]] = f[done]
                self._i[rows[done]] = ints[done]
                self._b[rows[done]] = b[done]
                # After touchdown only the clock moves, to the target.
                self._i[rows[touched], _T] = targets[touched]
                keep = ~done
                if not keep.any():
                    return
                rows, targets, need = rows[keep], targets[keep], need[keep]
                f, ints, b = f[keep], ints[keep], b[keep]
                if plan is not None:
                    plan = (plan[0][keep], plan[1][keep])
                if rows.size < self.scalar_below:
                    self._f[rows], self._i[rows], self._b[rows] = f, ints, b
                    for i, target in zip(rows.tolist(), targets.tolist(), strict=True):
                        self._advance_one(i, target)
                    return

    def _plan(
        self, f: FloatArray, ints: IntArray, b: BoolArray, targets: IntArray
    ) -> tuple[FloatArray, FloatArray] | None:
        """The common case's constants: every world follows a fresh VELOCITY/BODY command.

        Then freshness, the land flag and the vertical and yaw-rate targets hold for
        the whole advance; returns those targets (None: not the common case).
        """
        cmd = ints[:, _CMD_NS]
        simple = (
            b[:, _HAS_CMD].all()
            and b[:, _C_BODY].all()
            and not b[:, _C_ANGLE].any()
            and not b[:, _C_VPOS].any()
            and not b[:, _C_YHEAD].any()
            and (ints[:, _T] >= cmd).all()
            and (targets - cmd <= self.uav_params.command_timeout_ns).all()
        )
        if not simple:
            return None
        landing = b[:, _LANDING] | b[:, _C_LAND]
        b[:, _LANDING] = landing
        b[:, _FRESH] = True
        vzc = np.where(landing, -self.uav_params.landing_speed_mps, f[:, _CVZ])
        return vzc, f[:, _CYAW].copy()

    def _record_frames(self, rows: IntArray, index: IntArray, t: IntArray, f: FloatArray) -> None:
        slots = index % self.frame_history
        self._ring_index[slots, rows] = index
        self._ring[slots, rows, 0:7] = f[:, [_X, _Y, _Z, _YAW, _VX, _VY, _PITCH]]
        self._defer(rows.tolist(), t.tolist(), slots.tolist())

    def _gains(self, dt_ns: IntArray) -> tuple[FloatArray | float, ...]:
        """Per-row gains and limits of `_StepConsts` (from `math`, by sub-step length)."""
        first = int(dt_ns[0])
        if bool(np.all(dt_ns == first)):
            c = self._step_consts(first)
            return c.gain_h, c.gain_v, c.gain_r, c.gimbal_move
        uniq, inv = np.unique(dt_ns, return_inverse=True)
        table = np.array(
            [
                (c.gain_h, c.gain_v, c.gain_r, c.gimbal_move)
                for c in (self._step_consts(v) for v in uniq.tolist())
            ]
        )[inv]
        return table[:, 0], table[:, 1], table[:, 2], table[:, 3]

    def _substep(
        self,
        rows: IntArray,
        f: FloatArray,
        ints: IntArray,
        b: BoolArray,
        end: IntArray,
        plan: tuple[FloatArray, FloatArray] | None,
    ) -> None:
        """One sub-step of a block of worlds, in place (`hil.sim.world.step_world`)."""
        t = ints[:, _T]
        dt_ns = end - t
        dt = (dt_ns * 1e-9).astype(np.float64, copy=False)
        gain_h, gain_v, gain_r, gimbal_move = self._gains(dt_ns)
        if plan is not None:
            self._substep_simple(f, b, dt, gain_h, gain_v, gain_r, _frac_of(t, ints), plan)
        else:
            self._substep_general(f, ints, b, t, dt, gain_h, gain_v, gain_r)
        self._step_gimbal(f, ints, dt_ns, gimbal_move)
        # --- wind (hil.sim.wind.step_wind): close the cells the step ended in ----------
        ints[:, _T] = end
        crossed = end >= ints[:, _WCELL] + GUST_GRID_NS
        if crossed.any():
            self._cross_wind(rows, f, ints, b, crossed)

    def _substep_simple(
        self,
        f: FloatArray,
        b: BoolArray,
        dt: FloatArray,
        gain_h: FloatArray | float,
        gain_v: FloatArray | float,
        gain_r: FloatArray | float,
        frac: FloatArray,
        plan: tuple[FloatArray, FloatArray],
    ) -> None:
        """`_substep_general` for fresh VELOCITY/BODY commands (`_plan`), fewer calls."""
        p = self.uav_params
        vzc, rate_cmd = plan
        psi = np.radians(f[:, _YAW])
        cos_psi, sin_psi = np.cos(psi), np.sin(psi)
        wx = f[:, _WPX] + f[:, _WQX] * frac
        wy = f[:, _WPY] + f[:, _WQY] * frac
        vx, vy, vz = f[:, _VX], f[:, _VY], f[:, _VZ]
        ca, cb = f[:, _CA], f[:, _CB]
        dvx = (ca * cos_psi + cb * sin_psi - vx) * gain_h
        dvy = (ca * sin_psi - cb * cos_psi - vy) * gain_h
        self._limit_accel(dvx, dvy, p.horizontal_accel_mps2 * dt)
        k_w = p.wind_coupling_per_s * dt
        new_vx = vx + dvx + k_w * wx
        new_vy = vy + dvy + k_w * wy
        max_dvz = p.vertical_accel_mps2 * dt
        dvz = np.minimum(np.maximum((vzc - vz) * gain_v, -max_dvz), max_dvz)
        new_vz = vz + dvz
        rate = f[:, _RATE]
        new_rate = rate + (rate_cmd - rate) * gain_r
        self._integrate(f, b, dt, new_vx, new_vy, new_vz, new_rate)

    def _limit_accel(self, dvx: FloatArray, dvy: FloatArray, max_dv: FloatArray) -> None:
        """The horizontal acceleration limit, in place, with `math.hypot` as the scalar."""
        big = dvx * dvx + dvy * dvy > max_dv * max_dv * (1.0 - 1e-9)
        if big.any():
            for k in np.flatnonzero(big).tolist():
                x, y, lim = float(dvx[k]), float(dvy[k]), float(max_dv[k])
                dv = math.hypot(x, y)
                if dv > lim:
                    scale = lim / dv
                    dvx[k], dvy[k] = x * scale, y * scale

    def _integrate(
        self,
        f: FloatArray,
        b: BoolArray,
        dt: FloatArray,
        new_vx: FloatArray,
        new_vy: FloatArray,
        new_vz: FloatArray,
        new_rate: FloatArray,
    ) -> None:
        """Trapezoid positions and yaw; the touchdown stop (`step_uav`'s end)."""
        half = 0.5 * dt
        f[:, _X] += (f[:, _VX] + new_vx) * half
        f[:, _Y] += (f[:, _VY] + new_vy) * half
        z = f[:, _Z] + (f[:, _VZ] + new_vz) * half
        f[:, _YAW] = _wrap_a(f[:, _YAW] + (f[:, _RATE] + new_rate) * half)
        f[:, _Z] = z
        f[:, _VX], f[:, _VY], f[:, _VZ], f[:, _RATE] = new_vx, new_vy, new_vz, new_rate
        down = z <= 0.0
        if down.any():
            f[down, _Z] = 0.0
            f[down, _VX] = 0.0
            f[down, _VY] = 0.0
            f[down, _VZ] = 0.0
            f[down, _RATE] = 0.0
            b[down, _TOUCHED] = True

    def _substep_general(
        self,
        f: FloatArray,
        ints: IntArray,
        b: BoolArray,
        t: IntArray,
        dt: FloatArray,
        gain_h: FloatArray | float,
        gain_v: FloatArray | float,
        gain_r: FloatArray | float,
    ) -> None:
        """The aircraft's sub-step in every mode (`hil.sim.uav.step_uav`)."""
        p = self.uav_params

        # --- aircraft (hil.sim.uav.step_uav) -------------------------------------------
        age = t - ints[:, _CMD_NS]
        fresh = b[:, _HAS_CMD] & (age >= 0) & (age <= p.command_timeout_ns)
        landing = b[:, _LANDING] | (fresh & b[:, _C_LAND])
        psi = np.radians(f[:, _YAW])
        cos_psi, sin_psi = np.cos(psi), np.sin(psi)
        # Wind of the step's start (its cells are closed up to t).
        frac = _frac_of(t, ints)
        wx = f[:, _WPX] + f[:, _WQX] * frac
        wy = f[:, _WPY] + f[:, _WQY] * frac
        vx, vy, vz = f[:, _VX], f[:, _VY], f[:, _VZ]
        ca, cb = f[:, _CA], f[:, _CB]
        body = b[:, _C_BODY]

        vcx = ca * cos_psi + cb * sin_psi
        vcy = ca * sin_psi - cb * cos_psi
        if not body.all():
            vcx = np.where(body, vcx, cb)
            vcy = np.where(body, vcy, ca)
        vcx = np.where(fresh, vcx, 0.0)
        vcy = np.where(fresh, vcy, 0.0)
        dvx = (vcx - vx) * gain_h
        dvy = (vcy - vy) * gain_h
        self._limit_accel(dvx, dvy, p.horizontal_accel_mps2 * dt)
        k_w = p.wind_coupling_per_s * dt
        new_vx = vx + dvx + k_w * wx
        new_vy = vy + dvy + k_w * wy
        angle = fresh & b[:, _C_ANGLE]
        if angle.any():
            # ANGLE mode: CA, CB hold g·tan(pitch), g·tan(roll).
            a_fwd, a_right = -ca, cb
            ax = np.where(body, a_fwd * cos_psi + a_right * sin_psi, cb)
            ay = np.where(body, a_fwd * sin_psi - a_right * cos_psi, -ca)
            ax = ax + p.angle_drag_per_s * (wx - vx)
            ay = ay + p.angle_drag_per_s * (wy - vy)
            new_vx = np.where(angle, vx + ax * dt, new_vx)
            new_vy = np.where(angle, vy + ay * dt, new_vy)

        vzc = f[:, _CVZ]
        vpos = fresh & b[:, _C_VPOS]
        if vpos.any():
            lim = p.vertical_limit_mps
            climb = (f[:, _CVZ] - f[:, _Z]) / p.altitude_tau_s
            climb = np.where(np.isnan(climb), 0.0, np.clip(climb, -lim, lim))
            vzc = np.where(vpos, climb, vzc)
        vzc = np.where(fresh, vzc, 0.0)
        vzc = np.where(landing, -p.landing_speed_mps, vzc)
        max_dvz = p.vertical_accel_mps2 * dt
        dvz = (vzc - vz) * gain_v
        dvz = np.where(np.isnan(dvz), 0.0, np.clip(dvz, -max_dvz, max_dvz))
        new_vz = vz + dvz

        rate_cmd = f[:, _CYAW]
        yhead = fresh & b[:, _C_YHEAD]
        if yhead.any():
            lim = p.yaw_rate_limit_dps
            error = _wrap_a(90.0 - f[:, _CYAW] - f[:, _YAW])
            turn = error / p.heading_tau_s
            turn = np.where(np.isnan(turn), 0.0, np.clip(turn, -lim, lim))
            rate_cmd = np.where(yhead, turn, rate_cmd)
        rate_cmd = np.where(fresh, rate_cmd, 0.0)
        rate = f[:, _RATE]
        new_rate = rate + (rate_cmd - rate) * gain_r

        b[:, _LANDING] = landing
        b[:, _FRESH] = fresh
        self._integrate(f, b, dt, new_vx, new_vy, new_vz, new_rate)

    def _step_gimbal(
        self, f: FloatArray, ints: IntArray, dt_ns: IntArray, gimbal_move: FloatArray | float
    ) -> None:
        """`hil.sim.gimbal.step_gimbal` over a block, in place."""
        left = ints[:, _GLEFT]
        spinning = left > 0
        if spinning.any():
            run = np.minimum(dt_ns, left)
            pitch = np.clip(f[:, _PITCH] + f[:, _GSPEED] * run * 1e-9, PITCH_MIN_DEG, PITCH_MAX_DEG)
            rest = left - run
            f[spinning, _PITCH] = pitch[spinning]
            f[spinning, _GTARGET] = pitch[spinning]
            stop = spinning & (rest <= 0)
            f[stop, _GSPEED] = 0.0
            ints[spinning, _GLEFT] = rest[spinning]
        error = f[:, _GTARGET] - f[:, _PITCH]
        moving = ~spinning & (error != 0.0)
        if moving.any():
            pitch, target = f[:, _PITCH], f[:, _GTARGET]
            stepped = np.where(
                error > gimbal_move,
                pitch + gimbal_move,
                np.where(error < -np.asarray(gimbal_move), pitch - gimbal_move, target),
            )
            f[moving, _PITCH] = stepped[moving]

    def _cross_wind(
        self, rows: IntArray, f: FloatArray, ints: IntArray, b: BoolArray, crossed: BoolArray
    ) -> None:
        """New gust grid points: two normals each, per world; none without gusts."""
        calm = crossed & ~b[:, _GUSTY]
        if calm.any():
            cells = (ints[calm, _T] - ints[calm, _WCELL]) // GUST_GRID_NS
            ints[calm, _WCELL] += cells * GUST_GRID_NS
        gusty = np.flatnonzero(crossed & b[:, _GUSTY])
        if not gusty.size:
            return
        for k in gusty.tolist():
            i = int(rows[k])
            rng = self._wind_rng[i]
            assert rng is not None
            rho, scale = self._wind_rho[i], self._wind_scale[i]
            end = int(ints[k, _T])
            cell = int(ints[k, _WCELL])
            g1x, g1y = float(f[k, _G1X]), float(f[k, _G1Y])
            g0x, g0y = g1x, g1y
            while end >= cell + GUST_GRID_NS:
                cell += GUST_GRID_NS
                nx = float(rng.standard_normal())
                ny = float(rng.standard_normal())
                g0x, g0y = g1x, g1y
                g1x, g1y = rho * g1x + scale * nx, rho * g1y + scale * ny
            f[k, _G0X], f[k, _G0Y], f[k, _G1X], f[k, _G1Y] = g0x, g0y, g1x, g1y
            row = f[k]
            row[_WPX], row[_WPY] = row[_WMX] + g0x, row[_WMY] + g0y
            row[_WQX], row[_WQY] = g1x - g0x, g1y - g0y
            ints[k, _WCELL] = cell

    def _advance_one(self, i: int, target: int) -> None:
        """Advance one world with plain floats: the same equations as `_substep`."""
        p = self.uav_params
        f = self._f[i].tolist()
        t, cmd_ns, wcell, gleft = (int(v) for v in self._i[i])
        b = self._b[i].tolist()
        step = self.max_step_ns
        fps = self.camera_fps
        need = 0
        if fps is not None:
            need = (fps * (target + 1) - 1) // _NS - (self.frame_history - 1)
        rng = self._wind_rng[i]
        rho, scale = self._wind_rho[i], self._wind_scale[i]
        has, c_angle, c_body, c_vpos, c_yhead, c_land, gusty = (
            b[_HAS_CMD], b[_C_ANGLE], b[_C_BODY], b[_C_VPOS], b[_C_YHEAD], b[_C_LAND], b[_GUSTY],
        )  # fmt: skip
        ca, cb, cvz, cyaw = f[_CA], f[_CB], f[_CVZ], f[_CYAW]
        x, y, z, vx, vy, vz, yaw, rate = f[_X : _RATE + 1]
        pitch, gtarget, gspeed = f[_PITCH], f[_GTARGET], f[_GSPEED]
        wmx, wmy, g0x, g0y, g1x, g1y = f[_WMX : _G1Y + 1]
        wpx, wpy, wqx, wqy = f[_WPX : _WQY + 1]
        landing, fresh, touched = b[_LANDING], b[_FRESH], False
        timeout = p.command_timeout_ns
        drag, landing_vz = p.angle_drag_per_s, -p.landing_speed_mps
        alt_tau, vlim = p.altitude_tau_s, p.vertical_limit_mps
        heading_tau, ylim = p.heading_tau_s, p.yaw_rate_limit_dps
        consts = self._consts
        radians, cos, sin, hypot = math.radians, math.cos, math.sin, math.hypot
        frames: list[tuple[int, int, list[float]]] = []
        while t < target:
            end = (t // step + 1) * step
            if end > target:
                end = target
            stamp = nxt = -1
            if fps is not None:
                nxt = (fps * (t + 1) - 1) // _NS + 1
                stamp = (nxt * _NS) // fps
                if stamp < end:
                    end = stamp
            dt_ns = end - t
            c = consts.get(dt_ns)
            if c is None:
                c = self._step_consts(dt_ns)
            dt = c.dt
            # --- aircraft ----------------------------------------------------------------
            age = t - cmd_ns
            fresh = has and 0 <= age <= timeout
            landing = landing or (fresh and c_land)
            psi = radians(yaw)
            cos_psi, sin_psi = cos(psi), sin(psi)
            frac = (t - wcell) / GUST_GRID_NS
            wx = wpx + wqx * frac
            wy = wpy + wqy * frac
            if fresh and c_angle:
                if c_body:
                    a_fwd, a_right = -ca, cb
                    ax = a_fwd * cos_psi + a_right * sin_psi
                    ay = a_fwd * sin_psi - a_right * cos_psi
                else:
                    ax, ay = cb, -ca
                ax += drag * (wx - vx)
                ay += drag * (wy - vy)
                new_vx = vx + ax * dt
                new_vy = vy + ay * dt
            else:
                if fresh:
                    if c_body:
                        vcx = ca * cos_psi + cb * sin_psi
                        vcy = ca * sin_psi - cb * cos_psi
                    else:
                        vcx, vcy = cb, ca
                else:
                    vcx = vcy = 0.0
                dvx = (vcx - vx) * c.gain_h
                dvy = (vcy - vy) * c.gain_h
                max_dv = c.max_dv
                dv = hypot(dvx, dvy)
                if dv > max_dv:
                    s = max_dv / dv
                    dvx *= s
                    dvy *= s
                k_w = c.k_w
                new_vx = vx + dvx + k_w * wx
                new_vy = vy + dvy + k_w * wy
            if landing:
                vzc = landing_vz
            elif fresh and c_vpos:
                vzc = _clamp((cvz - z) / alt_tau, vlim)
            elif fresh:
                vzc = cvz
            else:
                vzc = 0.0
            new_vz = vz + _clamp((vzc - vz) * c.gain_v, c.max_dvz)
            if fresh:
                if c_yhead:
                    error = _wrap(90.0 - cyaw - yaw)
                    rate_cmd = _clamp(error / heading_tau, ylim)
                else:
                    rate_cmd = cyaw
            else:
                rate_cmd = 0.0
            new_rate = rate + (rate_cmd - rate) * c.gain_r
            half = c.half
            x = x + (vx + new_vx) * half
            y = y + (vy + new_vy) * half
            z = z + (vz + new_vz) * half
            yaw = (yaw + (rate + new_rate) * half + 180.0) % 360.0 - 180.0  # _wrap
            vx, vy, vz, rate = new_vx, new_vy, new_vz, new_rate
            if z <= 0.0:
                z = vx = vy = vz = rate = 0.0
                touched = True
            # --- gimbal ------------------------------------------------------------------
            if gleft > 0:
                run = dt_ns if dt_ns < gleft else gleft
                pitch = gtarget = _clamp_pitch(pitch + gspeed * run * 1e-9)
                gleft -= run
                if gleft <= 0:
                    gspeed = 0.0
                    gleft = 0
            else:
                error = gtarget - pitch
                if error != 0.0:
                    move = c.gimbal_move
                    if error > move:
                        pitch = pitch + move
                    elif error < -move:
                        pitch = pitch - move
                    else:
                        pitch = gtarget
            # --- wind --------------------------------------------------------------------
            t = end
            if t >= wcell + GUST_GRID_NS:
                if gusty:
                    assert rng is not None
                    while t >= wcell + GUST_GRID_NS:
                        wcell += GUST_GRID_NS
                        nx = float(rng.standard_normal())
                        ny = float(rng.standard_normal())
                        g0x, g0y = g1x, g1y
                        g1x, g1y = rho * g1x + scale * nx, rho * g1y + scale * ny
                    wpx, wpy, wqx, wqy = wmx + g0x, wmy + g0y, g1x - g0x, g1y - g0y
                else:
                    wcell += (t - wcell) // GUST_GRID_NS * GUST_GRID_NS
            if touched:
                break
            if end == stamp and nxt >= need:
                frames.append((nxt, t, [x, y, z, yaw, vx, vy, pitch]))
        f[_X : _RATE + 1] = [x, y, z, vx, vy, vz, yaw, rate]
        f[_PITCH], f[_GTARGET], f[_GSPEED] = pitch, gtarget, gspeed
        f[_G0X], f[_G0Y], f[_G1X], f[_G1Y] = g0x, g0y, g1x, g1y
        f[_WPX], f[_WPY], f[_WQX], f[_WQY] = wpx, wpy, wqx, wqy
        self._f[i] = f
        self._i[i] = (t, cmd_ns, wcell, gleft)
        self._b[i, _LANDING], self._b[i, _FRESH], self._b[i, _TOUCHED] = landing, fresh, touched
        for index, stamp_t, values in frames:
            slot = index % self.frame_history
            self._ring_index[slot, i] = index
            self._ring[slot, i, 0:7] = values
            self._deferred.append((i, stamp_t, slot))
        if touched:
            self._deferred.append((i, t, -1))
            if t < target:
                self._i[i, _T] = target
