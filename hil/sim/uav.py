"""The UAV under DJI virtual-stick semantics (a DJI Mavic Air seen by its SDK).

A pure step function, `step_uav`, over frozen dataclasses (Gymnasium's functional
style). Frames and units follow ``docs/conventions.md``: world ENU metres, yaw in
degrees counter-clockwise from +x, time in int nanoseconds.

Model (one horizontal vector loop, one vertical loop, one yaw-rate loop):

* **Velocity loop** (roll/pitch VELOCITY mode). DJI's flight controller tracks a
  ground-velocity target ``v_cmd`` like a first-order lag with time constant τ and
  an acceleration limit, and rejects most of the wind::

      dv/dt = sat_a((v_cmd - v) / τ) + k_w · w

  ``sat_a`` limits the magnitude of the horizontal acceleration vector to
  `UavParams.horizontal_accel_mps2`. ``k_w · w`` is the part of the wind force the
  loop does not reject; the loop compensates the aircraft's own drag, so in still
  air the steady state is exactly ``v_cmd``, and in a steady wind the aircraft drifts
  by ``k_w · τ · w`` (0.35 m/s in a 4 m/s wind with the defaults), which the
  landing controller must fight. The lag is integrated exactly (``1 - exp(-dt/τ)``)
  and then the per-step change is limited to ``a_max · dt``, so the model is
  stable for any step and never exceeds the acceleration limit in still air.
* **Attitude mode** (roll/pitch ANGLE mode). The attitude loop is much faster than
  the velocity loop, so a tilt θ is taken as reached at once; it accelerates the
  aircraft by ``g · tan θ`` along its axis, against linear air drag::

      dv/dt = g · tan θ + c_d · (w - v)

  With ``c_d`` = 0.4 /s a 30° tilt flies at about 14 m/s in still air. As in DJI's
  documentation (no axis swap in ANGLE mode): in BODY coordinates a positive pitch
  (nose up) accelerates backwards and a positive roll to the right; in GROUND
  coordinates a positive pitch accelerates south, a positive roll east.
* **Vertical loop**: first-order lag τ_v with an acceleration limit towards a
  vertical-speed target (VELOCITY mode: ``vertical_throttle`` m/s up; POSITION mode:
  ``(altitude - z) / altitude_tau_s``, clamped to the vertical limit).
* **Yaw loop**: first-order lag τ_r towards a yaw-rate target. ANGULAR_VELOCITY
  mode: ``yaw`` deg/s positive clockwise, so our CCW yaw rate is ``-yaw``. ANGLE
  mode: ``yaw`` is a DJI heading (degrees clockwise from north, absolute in either
  coordinate system), i.e. our CCW yaw ``90 - yaw``; the rate target is
  ``wrap(90 - yaw - yaw_deg) / heading_tau_s``, clamped to the yaw-rate limit.

Commands are clamped to the DJI limits (15 m/s on the horizontal speed vector, ±4 m/s
vertical, ±100 °/s yaw rate, ±30° tilt); a non-finite value counts as 0. A command
older than `UavParams.command_timeout_s` (or no command at all) means hover: zero
velocity and yaw-rate targets. The land flag latches: once a fresh command carries
``land=True`` the aircraft descends at `UavParams.landing_speed_mps` until
touchdown, still following the horizontal and yaw parts of fresh commands (DJI's
auto-landing cannot be cancelled by a later stick command, so neither can ours).
z never goes below 0: the step that reaches z = 0 is the touchdown, after which the
state no longer changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil.core.command import (
    HORIZONTAL_LIMIT_MPS,
    VERTICAL_LIMIT_MPS,
    YAW_RATE_LIMIT_DPS,
    CoordinateSystem,
    FlightControl,
    RollPitchMode,
    VerticalMode,
    YawMode,
    limit_horizontal,
    wrap_deg,
)

__all__ = [
    "GAINS_CACHE_MAX",
    "GRAVITY_MPS2",
    "TILT_LIMIT_DEG",
    "Kinematics",
    "StepGains",
    "UavCommand",
    "UavParams",
    "UavState",
    "initial_uav_state",
    "reduce_command",
    "step_gains",
    "step_uav",
    "uav_state_of",
    "uav_substep",
    "wrap_deg",
]

#: Standard gravity, m/s².
GRAVITY_MPS2 = 9.80665

#: DJI ``VirtualStickRollPitchControlMaxAngle``: ±30° in ANGLE mode.
TILT_LIMIT_DEG = 30.0


@dataclass(frozen=True, slots=True)
class UavParams:
    """Dynamics of the simulated Mavic Air and its virtual-stick limits.

    The defaults are chosen to look like a small quadrotor under DJI's velocity
    loop: it reaches a new velocity in about a second, accelerates at most ~0.4 g,
    and a 4 m/s wind leaves a few tenths of a m/s of drift.

    Attributes:
        horizontal_tau_s: Time constant of the horizontal velocity loop (0.35 s).
        horizontal_accel_mps2: Limit of the horizontal acceleration vector (4 m/s²).
        vertical_tau_s: Time constant of the vertical velocity loop (0.3 s).
        vertical_accel_mps2: Limit of the vertical acceleration (3 m/s²).
        yaw_rate_tau_s: Time constant of the yaw-rate loop (0.15 s).
        heading_tau_s: Yaw ANGLE mode: heading error / this = yaw-rate target (0.5 s).
        altitude_tau_s: Vertical POSITION mode: altitude error / this = climb-rate
            target (1.0 s).
        horizontal_limit_mps: DJI limit of the horizontal speed vector (15 m/s).
        vertical_limit_mps: DJI vertical limit (4 m/s).
        yaw_rate_limit_dps: DJI yaw-rate limit (100 °/s).
        tilt_limit_deg: DJI tilt limit in ANGLE mode (30°).
        wind_coupling_per_s: k_w, the fraction of the wind per second that the
            velocity loop does not reject (0.25 /s: drift k_w·τ·w ≈ 0.09·w).
        angle_drag_per_s: c_d, linear air drag in ANGLE mode (0.4 /s).
        command_timeout_s: A command older than this is ignored and the aircraft
            hovers (0.5 s: commands must arrive at 5-25 Hz, docs/architecture.md §6, so this
            tolerates two missed commands at the slowest rate).
        landing_speed_mps: Descent speed once the land flag is set (0.5 m/s, a
            gentle auto-landing from the 0.6 m where the controller sets it).
        command_timeout_ns: `command_timeout_s` in int ns (derived).
    """

    horizontal_tau_s: float = 0.35
    horizontal_accel_mps2: float = 4.0
    vertical_tau_s: float = 0.3
    vertical_accel_mps2: float = 3.0
    yaw_rate_tau_s: float = 0.15
    heading_tau_s: float = 0.5
    altitude_tau_s: float = 1.0
    horizontal_limit_mps: float = HORIZONTAL_LIMIT_MPS
    vertical_limit_mps: float = VERTICAL_LIMIT_MPS
    yaw_rate_limit_dps: float = YAW_RATE_LIMIT_DPS
    tilt_limit_deg: float = TILT_LIMIT_DEG
    wind_coupling_per_s: float = 0.25
    angle_drag_per_s: float = 0.4
    command_timeout_s: float = 0.5
    landing_speed_mps: float = 0.5
    command_timeout_ns: int = field(init=False, repr=False)
    # Gains by sub-step length (`step_gains`); a cache, not part of the value.
    _gains: dict[int, StepGains] = field(
        init=False, repr=False, compare=False, hash=False, default_factory=dict
    )

    def __post_init__(self) -> None:
        for name in (
            "horizontal_tau_s",
            "horizontal_accel_mps2",
            "vertical_tau_s",
            "vertical_accel_mps2",
            "yaw_rate_tau_s",
            "heading_tau_s",
            "altitude_tau_s",
            "landing_speed_mps",
        ):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"UavParams.{name}={value!r}, expected a number > 0")
        if not self.command_timeout_s >= 0:
            raise ValueError(
                f"UavParams.command_timeout_s={self.command_timeout_s!r}, expected >= 0"
            )
        # Cached so the hot path compares ints (time is int ns everywhere).
        object.__setattr__(self, "command_timeout_ns", round(self.command_timeout_s * 1e9))


@dataclass(frozen=True, slots=True)
class UavState:
    """The aircraft's state in the world frame.

    Attributes:
        x: East position, m.
        y: North position, m.
        z: Height above the ground (and the platform top), m; never below 0.
        vx: East velocity, m/s.
        vy: North velocity, m/s.
        vz: Up velocity, m/s.
        yaw_deg: Heading, degrees CCW from +x (east), in [-180, 180).
        yaw_rate_dps: CCW yaw rate, deg/s.
        landing: The land flag was received; descending to touchdown.
        touched_down: z reached 0; the state no longer changes.
        command_fresh: The last step followed a command (False: it hovered because
            there was no command or it was older than the timeout).
    """

    x: float
    y: float
    z: float
    vx: float = 0.0
    vy: float = 0.0
    vz: float = 0.0
    yaw_deg: float = 0.0
    yaw_rate_dps: float = 0.0
    landing: bool = False
    touched_down: bool = False
    command_fresh: bool = False


def initial_uav_state(
    position: tuple[float, float, float],
    yaw_deg: float,
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> UavState:
    """Return the aircraft at a position and heading, at rest unless a velocity is given.

    Args:
        position: World (x, y, z) in metres, z > 0.
        yaw_deg: Heading, degrees CCW from +x.
        velocity: World (east, north, up) velocity, m/s.

    Returns:
        The state.
    """
    x, y, z = position
    vx, vy, vz = velocity
    return UavState(
        x=float(x),
        y=float(y),
        z=float(z),
        vx=float(vx),
        vy=float(vy),
        vz=float(vz),
        yaw_deg=wrap_deg(float(yaw_deg)),
    )


def _clamp(value: float, limit: float) -> float:
    """Clamp to [-limit, limit]; NaN (a broken command) counts as 0."""
    if value != value:  # NaN
        return 0.0
    return -limit if value < -limit else (limit if value > limit else value)


@dataclass(frozen=True, slots=True)
class UavCommand:
    """What the step reads of a `FlightControl`: its clamped, constant parts.

    Reduced once when a command is taken (`reduce_command`), so that the sub-step
    does no clamping, no trigonometry of the command and no enum comparisons.

    Attributes:
        a: VELOCITY mode: the roll velocity (forward in BODY, north in GROUND);
            ANGLE mode: ``g·tan(pitch)``.
        b: VELOCITY mode: the pitch velocity (right in BODY, east in GROUND); ANGLE
            mode: ``g·tan(roll)``.
        vertical: VELOCITY: the climb rate target; POSITION: the altitude target.
        yaw: ANGULAR_VELOCITY: our CCW yaw-rate target; ANGLE: the DJI heading.
        angle: Roll/pitch ANGLE mode.
        body: BODY coordinates.
        position: Vertical POSITION mode.
        heading: Yaw ANGLE mode.
        land: The land flag.
    """

    a: float
    b: float
    vertical: float
    yaw: float
    angle: bool
    body: bool
    position: bool
    heading: bool
    land: bool


def reduce_command(command: FlightControl, params: UavParams) -> UavCommand:
    """Clamp a command to the DJI limits and reduce it to what the step reads.

    Args:
        command: The virtual-stick command.
        params: The limits.

    Returns:
        The reduced command (a non-finite value counts as 0; a NaN heading as north).
    """
    angle = command.roll_pitch_mode == RollPitchMode.ANGLE
    if angle:
        lim = params.tilt_limit_deg
        a = GRAVITY_MPS2 * math.tan(math.radians(_clamp(command.pitch, lim)))
        b = GRAVITY_MPS2 * math.tan(math.radians(_clamp(command.roll, lim)))
    else:
        # The limit is on the speed vector (the gate's rule, one function); only an
        # infinite axis is clamped on its own first, so that the pair has a direction.
        lim = params.horizontal_limit_mps
        roll, pitch = command.roll, command.pitch
        if math.isinf(roll) or math.isinf(pitch):
            roll, pitch = _clamp(roll, lim), _clamp(pitch, lim)
        a, b = limit_horizontal(_clamp(roll, math.inf), _clamp(pitch, math.inf), lim)
    position = command.vertical_mode == VerticalMode.POSITION
    if position:
        vertical = command.vertical_throttle
        vertical = 0.0 if vertical != vertical else vertical
    else:
        vertical = _clamp(command.vertical_throttle, params.vertical_limit_mps)
    heading = command.yaw_mode == YawMode.ANGLE
    if heading:
        yaw = 90.0 if command.yaw != command.yaw else command.yaw
    else:
        # DJI yaw rate is clockwise-positive; ours is CCW.
        yaw = -_clamp(command.yaw, params.yaw_rate_limit_dps)
    return UavCommand(
        a=a,
        b=b,
        vertical=vertical,
        yaw=yaw,
        angle=angle,
        body=command.coordinate_system == CoordinateSystem.BODY,
        position=position,
        heading=heading,
        land=bool(command.land),
    )


@dataclass(frozen=True, slots=True)
class StepGains:
    """What one sub-step length gives the loops, computed once per length.

    Attributes:
        dt: The step in seconds.
        horizontal: ``1 - exp(-dt/τ)`` of the horizontal loop.
        vertical: The same of the vertical loop.
        yaw_rate: The same of the yaw-rate loop.
        max_dv: The horizontal acceleration limit times dt.
        max_dvz: The vertical acceleration limit times dt.
        wind: ``k_w · dt``.
        half: ``dt / 2`` (the trapezoid).
    """

    dt: float
    horizontal: float
    vertical: float
    yaw_rate: float
    max_dv: float
    max_dvz: float
    wind: float
    half: float


#: The most sub-step lengths `step_gains` keeps. A lockstep or in-process world uses
#: a handful (the step, the frame-aligned remainders); a live bridge advances to each
#: command's arrival, a new length almost every time, so the cache starts over when
#: full instead of growing for the whole run (it did, about 0.6 MB/min).
GAINS_CACHE_MAX = 256


def step_gains(params: UavParams, dt_ns: int) -> StepGains:
    """The gains of a sub-step of ``dt_ns`` (cached on the params, `GAINS_CACHE_MAX`)."""
    cached = params._gains.get(dt_ns)
    if cached is not None:
        return cached
    if len(params._gains) >= GAINS_CACHE_MAX:
        params._gains.clear()  # the lengths in use come back at once
    dt = dt_ns * 1e-9
    gains = params._gains[dt_ns] = StepGains(
        dt=dt,
        horizontal=1.0 - math.exp(-dt / params.horizontal_tau_s),
        vertical=1.0 - math.exp(-dt / params.vertical_tau_s),
        yaw_rate=1.0 - math.exp(-dt / params.yaw_rate_tau_s),
        max_dv=params.horizontal_accel_mps2 * dt,
        max_dvz=params.vertical_accel_mps2 * dt,
        wind=params.wind_coupling_per_s * dt,
        half=0.5 * dt,
    )
    return gains


#: The aircraft as the sub-step sees it: x, y, z, vx, vy, vz, yaw_deg, yaw_rate_dps.
Kinematics = tuple[float, float, float, float, float, float, float, float]


def uav_substep(
    s: Kinematics,
    landing: bool,
    command: UavCommand | None,
    wind_x: float,
    wind_y: float,
    params: UavParams,
    g: StepGains,
) -> tuple[Kinematics, bool, bool]:
    """The aircraft's equations over one sub-step, on plain floats (module docstring).

    This is the one implementation of the aircraft's dynamics: `step_uav` and the
    world's integrator (`hil.sim.world.advance_world`) both call it.

    Args:
        s: The kinematics at the start of the step.
        landing: The land flag has latched.
        command: The command followed during the step, or None (no command, or one
            older than the timeout: hover).
        wind_x: Wind east at the step's start, m/s.
        wind_y: Wind north, m/s.
        params: Dynamics and limits.
        g: The gains of the step's length (`step_gains`).

    Returns:
        ``(kinematics, landing, touched_down)`` at the end of the step; at touchdown
        z and every velocity are 0.
    """
    x, y, z, vx, vy, vz, yaw, rate = s
    if command is not None and command.land:
        landing = True
    psi = math.radians(yaw)
    cos_psi = math.cos(psi)
    sin_psi = math.sin(psi)

    # --- horizontal -------------------------------------------------------------
    if command is not None and command.angle:
        if command.body:
            # Nose up (positive pitch) accelerates backwards; positive roll right.
            a_fwd, a_right = -command.a, command.b
            ax = a_fwd * cos_psi + a_right * sin_psi
            ay = a_fwd * sin_psi - a_right * cos_psi
        else:
            # DJI GROUND: positive pitch moves south, positive roll east.
            ax, ay = command.b, -command.a
        drag = params.angle_drag_per_s
        ax += drag * (wind_x - vx)
        ay += drag * (wind_y - vy)
        new_vx = vx + ax * g.dt
        new_vy = vy + ay * g.dt
    else:
        if command is not None:
            if command.body:
                # DJI axis swap: roll is forward, pitch is rightward.
                vcx = command.a * cos_psi + command.b * sin_psi
                vcy = command.a * sin_psi - command.b * cos_psi
            else:
                # GROUND: roll is north (+y), pitch is east (+x).
                vcx, vcy = command.b, command.a
        else:
            vcx = vcy = 0.0
        dvx = (vcx - vx) * g.horizontal
        dvy = (vcy - vy) * g.horizontal
        max_dv = g.max_dv
        dv = math.hypot(dvx, dvy)
        if dv > max_dv:
            scale = max_dv / dv
            dvx *= scale
            dvy *= scale
        new_vx = vx + dvx + g.wind * wind_x
        new_vy = vy + dvy + g.wind * wind_y

    # --- vertical ---------------------------------------------------------------
    if landing:
        vzc = -params.landing_speed_mps
    elif command is not None:
        if command.position:
            vzc = _clamp((command.vertical - z) / params.altitude_tau_s, params.vertical_limit_mps)
        else:
            vzc = command.vertical
    else:
        vzc = 0.0
    new_vz = vz + _clamp((vzc - vz) * g.vertical, g.max_dvz)

    # --- yaw --------------------------------------------------------------------
    if command is not None:
        if command.heading:
            error = wrap_deg(90.0 - command.yaw - yaw)
            rate_cmd = _clamp(error / params.heading_tau_s, params.yaw_rate_limit_dps)
        else:
            rate_cmd = command.yaw
    else:
        rate_cmd = 0.0
    new_rate = rate + (rate_cmd - rate) * g.yaw_rate

    # --- integrate positions (trapezoid over the step) ----------------------------
    half = g.half
    x = x + (vx + new_vx) * half
    y = y + (vy + new_vy) * half
    z = z + (vz + new_vz) * half
    yaw = wrap_deg(yaw + (rate + new_rate) * half)
    if z <= 0.0:
        # Touchdown: the aircraft stops on whatever it reached (ground or platform).
        return (x, y, 0.0, 0.0, 0.0, 0.0, yaw, 0.0), landing, True
    return (x, y, z, new_vx, new_vy, new_vz, yaw, new_rate), landing, False


def step_uav(
    state: UavState,
    command: FlightControl | None,
    command_age_ns: int,
    wind_mps: tuple[float, float],
    params: UavParams,
    dt_ns: int,
) -> UavState:
    """Advance the aircraft by one step under a virtual-stick command.

    Args:
        state: The state at the start of the step.
        command: The last command received, or None when none has arrived yet.
        command_age_ns: How long ago ``command`` arrived, at the start of the step;
            a command is followed while ``0 <= age <= command_timeout_ns``.
        wind_mps: Wind (east, north) in m/s during the step.
        params: Dynamics and limits.
        dt_ns: Step length in ns (the world uses at most 10 ms).

    Returns:
        The state at the end of the step.
    """
    if state.touched_down or dt_ns <= 0:
        return state
    fresh = command is not None and 0 <= command_age_ns <= params.command_timeout_ns
    reduced = reduce_command(command, params) if fresh and command is not None else None
    s = (state.x, state.y, state.z, state.vx, state.vy, state.vz, state.yaw_deg, state.yaw_rate_dps)
    s, landing, touched = uav_substep(
        s, state.landing, reduced, wind_mps[0], wind_mps[1], params, step_gains(params, dt_ns)
    )
    return uav_state_of(s, landing, touched, fresh)


def uav_state_of(s: Kinematics, landing: bool, touched_down: bool, fresh: bool) -> UavState:
    """The `UavState` of a sub-step's kinematics and flags."""
    x, y, z, vx, vy, vz, yaw, rate = s
    return UavState(x, y, z, vx, vy, vz, yaw, rate, landing, touched_down, fresh)
