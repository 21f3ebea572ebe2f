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

Commands are clamped to the DJI limits (±15 m/s per horizontal axis, ±4 m/s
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
)

__all__ = [
    "GRAVITY_MPS2",
    "TILT_LIMIT_DEG",
    "UavParams",
    "UavState",
    "initial_uav_state",
    "step_uav",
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
        horizontal_limit_mps: DJI limit per horizontal axis (15 m/s).
        vertical_limit_mps: DJI vertical limit (4 m/s).
        yaw_rate_limit_dps: DJI yaw-rate limit (100 °/s).
        tilt_limit_deg: DJI tilt limit in ANGLE mode (30°).
        wind_coupling_per_s: k_w, the fraction of the wind per second that the
            velocity loop does not reject (0.25 /s: drift k_w·τ·w ≈ 0.09·w).
        angle_drag_per_s: c_d, linear air drag in ANGLE mode (0.4 /s).
        command_timeout_s: A command older than this is ignored and the aircraft
            hovers (0.5 s: commands must arrive at 5-25 Hz, DESIGN §6, so this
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


def initial_uav_state(position: tuple[float, float, float], yaw_deg: float) -> UavState:
    """Return the aircraft at rest at a position and heading.

    Args:
        position: World (x, y, z) in metres, z > 0.
        yaw_deg: Heading, degrees CCW from +x.

    Returns:
        The state.
    """
    x, y, z = position
    return UavState(x=float(x), y=float(y), z=float(z), yaw_deg=wrap_deg(float(yaw_deg)))


def wrap_deg(angle: float) -> float:
    """Wrap an angle in degrees to [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


def _clamp(value: float, limit: float) -> float:
    """Clamp to [-limit, limit]; NaN (a broken command) counts as 0."""
    if value != value:  # NaN
        return 0.0
    return -limit if value < -limit else (limit if value > limit else value)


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
    dt = dt_ns * 1e-9
    fresh = command is not None and 0 <= command_age_ns <= params.command_timeout_ns
    landing = state.landing or (fresh and command is not None and command.land)
    psi = math.radians(state.yaw_deg)
    cos_psi = math.cos(psi)
    sin_psi = math.sin(psi)
    wx, wy = wind_mps
    vx, vy, vz = state.vx, state.vy, state.vz

    # --- horizontal -------------------------------------------------------------
    if fresh and command is not None and command.roll_pitch_mode == RollPitchMode.ANGLE:
        limit = params.tilt_limit_deg
        a_pitch = GRAVITY_MPS2 * math.tan(math.radians(_clamp(command.pitch, limit)))
        a_roll = GRAVITY_MPS2 * math.tan(math.radians(_clamp(command.roll, limit)))
        if command.coordinate_system == CoordinateSystem.BODY:
            # Nose up (positive pitch) accelerates backwards; positive roll right.
            a_fwd, a_right = -a_pitch, a_roll
            ax = a_fwd * cos_psi + a_right * sin_psi
            ay = a_fwd * sin_psi - a_right * cos_psi
        else:
            # DJI GROUND: positive pitch moves south, positive roll east.
            ax, ay = a_roll, -a_pitch
        drag = params.angle_drag_per_s
        ax += drag * (wx - vx)
        ay += drag * (wy - vy)
        new_vx = vx + ax * dt
        new_vy = vy + ay * dt
    else:
        if fresh and command is not None:
            limit = params.horizontal_limit_mps
            roll = _clamp(command.roll, limit)
            pitch = _clamp(command.pitch, limit)
            if command.coordinate_system == CoordinateSystem.BODY:
                # DJI axis swap: roll is forward, pitch is rightward.
                vcx = roll * cos_psi + pitch * sin_psi
                vcy = roll * sin_psi - pitch * cos_psi
            else:
                # GROUND: roll is north (+y), pitch is east (+x).
                vcx, vcy = pitch, roll
        else:
            vcx = vcy = 0.0
        gain = 1.0 - math.exp(-dt / params.horizontal_tau_s)
        dvx = (vcx - vx) * gain
        dvy = (vcy - vy) * gain
        max_dv = params.horizontal_accel_mps2 * dt
        dv = math.hypot(dvx, dvy)
        if dv > max_dv:
            scale = max_dv / dv
            dvx *= scale
            dvy *= scale
        k_w = params.wind_coupling_per_s * dt
        new_vx = vx + dvx + k_w * wx
        new_vy = vy + dvy + k_w * wy

    # --- vertical ---------------------------------------------------------------
    if landing:
        vzc = -params.landing_speed_mps
    elif fresh and command is not None:
        if command.vertical_mode == VerticalMode.VELOCITY:
            vzc = _clamp(command.vertical_throttle, params.vertical_limit_mps)
        else:
            target = command.vertical_throttle
            target = 0.0 if target != target else target
            vzc = _clamp((target - state.z) / params.altitude_tau_s, params.vertical_limit_mps)
    else:
        vzc = 0.0
    dvz = _clamp(
        (vzc - vz) * (1.0 - math.exp(-dt / params.vertical_tau_s)),
        params.vertical_accel_mps2 * dt,
    )
    new_vz = vz + dvz

    # --- yaw --------------------------------------------------------------------
    if fresh and command is not None:
        if command.yaw_mode == YawMode.ANGULAR_VELOCITY:
            # DJI yaw rate is clockwise-positive; ours is CCW.
            rate_cmd = -_clamp(command.yaw, params.yaw_rate_limit_dps)
        else:
            heading = command.yaw
            heading = 90.0 if heading != heading else heading
            error = wrap_deg(90.0 - heading - state.yaw_deg)
            rate_cmd = _clamp(error / params.heading_tau_s, params.yaw_rate_limit_dps)
    else:
        rate_cmd = 0.0
    rate = state.yaw_rate_dps
    new_rate = rate + (rate_cmd - rate) * (1.0 - math.exp(-dt / params.yaw_rate_tau_s))

    # --- integrate positions (trapezoid over the step) ----------------------------
    half = 0.5 * dt
    x = state.x + (vx + new_vx) * half
    y = state.y + (vy + new_vy) * half
    z = state.z + (vz + new_vz) * half
    yaw = wrap_deg(state.yaw_deg + (rate + new_rate) * half)
    if z <= 0.0:
        # Touchdown: the aircraft stops on whatever it reached (ground or platform).
        return UavState(
            x=x,
            y=y,
            z=0.0,
            yaw_deg=yaw,
            landing=landing,
            touched_down=True,
            command_fresh=fresh,
        )
    return UavState(
        x=x,
        y=y,
        z=z,
        vx=new_vx,
        vy=new_vy,
        vz=new_vz,
        yaw_deg=yaw,
        yaw_rate_dps=new_rate,
        landing=landing,
        touched_down=False,
        command_fresh=fresh,
    )
