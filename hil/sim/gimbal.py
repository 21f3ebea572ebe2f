"""The gimbal's pitch axis under DJI rotation commands.

Pitch follows the DJI convention (``docs/conventions.md``): degrees, 0 level, -90
straight down, clamped to [-90, 0]. The gimbal yaw follows the body, so only pitch
is modelled.

Commands (`hil.core.command.GimbalCommand`) are applied once, when they arrive, by
`apply_gimbal_command`; `step_gimbal` then moves the pitch:

* ABSOLUTE_ANGLE: the target becomes ``pitch`` (clamped).
* RELATIVE_ANGLE: ``pitch`` is added to the current *target* (so two quick relative
  commands add up even while the gimbal is still moving), then clamped.
* SPEED: the gimbal turns at ``pitch`` deg/s (clamped to the rate limit) for
  `GimbalParams.speed_duration_s` or until the next command, then holds where it is.
  DJI's speed rotations are short-lived in the same way; a controller that wants a
  continuous turn resends the command.

Between commands the pitch moves towards the target at no more than
`GimbalParams.rate_limit_dps` (default 120 °/s: the Mavic Air sweeps its full
90° range in under a second).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hil.core.command import GimbalCommand, GimbalMode

__all__ = [
    "PITCH_MAX_DEG",
    "PITCH_MIN_DEG",
    "GimbalAxis",
    "GimbalParams",
    "GimbalState",
    "apply_gimbal_command",
    "gimbal_substep",
    "initial_gimbal_state",
    "step_gimbal",
]

#: Straight down.
PITCH_MIN_DEG = -90.0
#: Level.
PITCH_MAX_DEG = 0.0


@dataclass(frozen=True, slots=True)
class GimbalParams:
    """Gimbal limits.

    Attributes:
        rate_limit_dps: Largest pitch rate, deg/s (120).
        speed_duration_s: How long one SPEED command turns the gimbal (0.5 s, as the
            flight command timeout).
        speed_duration_ns: `speed_duration_s` in int ns (derived).
    """

    rate_limit_dps: float = 120.0
    speed_duration_s: float = 0.5
    speed_duration_ns: int = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_limit_dps) and self.rate_limit_dps > 0):
            raise ValueError(f"GimbalParams.rate_limit_dps={self.rate_limit_dps!r}, expected > 0")
        if not (math.isfinite(self.speed_duration_s) and self.speed_duration_s >= 0):
            raise ValueError(
                f"GimbalParams.speed_duration_s={self.speed_duration_s!r}, expected >= 0"
            )
        object.__setattr__(self, "speed_duration_ns", round(self.speed_duration_s * 1e9))


@dataclass(frozen=True, slots=True)
class GimbalState:
    """The gimbal's pitch axis.

    Attributes:
        pitch_deg: Current pitch, degrees in [-90, 0].
        target_pitch_deg: Where an angle command asked it to go.
        speed_dps: SPEED mode rate, deg/s (used while ``speed_left_ns > 0``).
        speed_left_ns: Time left of the current SPEED command.
    """

    pitch_deg: float
    target_pitch_deg: float
    speed_dps: float = 0.0
    speed_left_ns: int = 0


def _clamp_pitch(value: float) -> float:
    return PITCH_MIN_DEG if value < PITCH_MIN_DEG else min(value, PITCH_MAX_DEG)


def initial_gimbal_state(pitch_deg: float) -> GimbalState:
    """Return the gimbal at rest at a pitch (clamped to [-90, 0]).

    Args:
        pitch_deg: Initial pitch, degrees.

    Returns:
        The state.
    """
    pitch = _clamp_pitch(float(pitch_deg))
    return GimbalState(pitch_deg=pitch, target_pitch_deg=pitch)


def apply_gimbal_command(
    state: GimbalState, command: GimbalCommand, params: GimbalParams
) -> GimbalState:
    """Apply a rotation command at the moment it arrives.

    Args:
        state: The gimbal now.
        command: The command; a non-finite ``pitch`` is ignored.
        params: Limits.

    Returns:
        The gimbal with its new target (or speed).
    """
    value = command.pitch
    if not math.isfinite(value):
        return state
    if command.mode == GimbalMode.ABSOLUTE_ANGLE:
        return GimbalState(pitch_deg=state.pitch_deg, target_pitch_deg=_clamp_pitch(value))
    if command.mode == GimbalMode.RELATIVE_ANGLE:
        return GimbalState(
            pitch_deg=state.pitch_deg,
            target_pitch_deg=_clamp_pitch(state.target_pitch_deg + value),
        )
    limit = params.rate_limit_dps
    speed = max(-limit, min(limit, value))
    return GimbalState(
        pitch_deg=state.pitch_deg,
        target_pitch_deg=state.pitch_deg,
        speed_dps=speed,
        speed_left_ns=params.speed_duration_ns,
    )


#: The gimbal as the sub-step sees it: pitch, target pitch, SPEED rate, SPEED time left.
GimbalAxis = tuple[float, float, float, int]


def gimbal_substep(g: GimbalAxis, params: GimbalParams, dt_ns: int) -> GimbalAxis:
    """The pitch axis over one step, on plain values (the one implementation).

    Args:
        g: ``(pitch_deg, target_pitch_deg, speed_dps, speed_left_ns)`` at the start.
        params: Limits.
        dt_ns: Step length in ns (> 0).

    Returns:
        The same at the end of the step.
    """
    pitch, target, speed, left = g
    if left > 0:
        run_ns = min(dt_ns, left)
        pitch = _clamp_pitch(pitch + speed * run_ns * 1e-9)
        left -= run_ns
        if left > 0:
            return (pitch, pitch, speed, left)
        return (pitch, pitch, 0.0, 0)
    error = target - pitch
    if error == 0.0:
        return g
    max_move = params.rate_limit_dps * dt_ns * 1e-9
    if error > max_move:
        pitch = pitch + max_move
    elif error < -max_move:
        pitch = pitch - max_move
    else:
        pitch = target
    return (pitch, target, 0.0, 0)


def step_gimbal(state: GimbalState, params: GimbalParams, dt_ns: int) -> GimbalState:
    """Move the pitch for one step.

    Args:
        state: The gimbal at the start of the step.
        params: Limits.
        dt_ns: Step length in ns.

    Returns:
        The gimbal at the end of the step.
    """
    if dt_ns <= 0:
        return state
    g = (state.pitch_deg, state.target_pitch_deg, state.speed_dps, state.speed_left_ns)
    out = gimbal_substep(g, params, dt_ns)
    return state if out is g else GimbalState(*out)
