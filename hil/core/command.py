"""Drone commands in DJI virtual-stick terms, and the policy's discrete actions.

DJI's ``FlightControlData(pitch, roll, yaw, verticalThrottle)`` is interpreted by
four mode enums. In roll/pitch VELOCITY mode DJI swaps the axes: **roll is the
forward velocity and pitch the rightward velocity** (BODY frame), or north and east
velocity in the GROUND frame. Yaw in ANGULAR_VELOCITY mode is degrees per second,
positive clockwise seen from above (a right turn). Vertical VELOCITY is m/s up.

The policy's output is four discrete branches, each 0 (none), 1 or 2, numbered as the
paper's published network numbers them: yaw (1 right, 2 left), altitude (1 up,
2 down), forward (1 forward, 2 back), side (1 right, 2 left).
`action_to_flight_control` maps them to fixed velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "ALTITUDE_LIMIT_M",
    "HORIZONTAL_LIMIT_MPS",
    "HORIZONTAL_ROUNDING",
    "VERTICAL_LIMIT_MPS",
    "YAW_RATE_LIMIT_DPS",
    "Action",
    "ActionMapping",
    "CoordinateSystem",
    "FlightControl",
    "GimbalCommand",
    "GimbalMode",
    "RollPitchMode",
    "VerticalMode",
    "YawMode",
    "action_to_flight_control",
    "dji_heading",
    "horizontal_within",
    "hover_command",
    "limit_horizontal",
    "wrap_deg",
]

#: DJI virtual-stick limits (docs/architecture.md §6).
HORIZONTAL_LIMIT_MPS = 15.0
VERTICAL_LIMIT_MPS = 4.0
YAW_RATE_LIMIT_DPS = 100.0
#: DJI's altitude limit, m above the take-off point.
ALTITUDE_LIMIT_M = 500.0
#: The horizontal limit holds to rounding: a vector scaled down to the limit (the
#: controller's `hil.core.controller` does) can measure the limit and an ulp.
HORIZONTAL_ROUNDING = 1e-9


def horizontal_within(roll: float, pitch: float, limit: float = HORIZONTAL_LIMIT_MPS) -> bool:
    """Whether a roll/pitch speed pair is within the horizontal limit: DJI's one rule.

    The limit is on the speed vector over the ground (``hypot(roll, pitch)``), not on
    each axis, to `HORIZONTAL_ROUNDING`. The bridge's gate refuses a command outside
    it (`hil.bus.command_gate`); the simulated aircraft scales one down to it
    (`limit_horizontal`).
    """
    return math.hypot(roll, pitch) <= limit * (1.0 + HORIZONTAL_ROUNDING)


def limit_horizontal(
    roll: float, pitch: float, limit: float = HORIZONTAL_LIMIT_MPS
) -> tuple[float, float]:
    """The pair as given when `horizontal_within`, else scaled down to ``limit``.

    Its direction is kept. Both values must be finite (the simulator clamps each
    axis to ``limit`` first, so that an infinite one has a direction).
    """
    if horizontal_within(roll, pitch, limit):
        return roll, pitch
    norm = math.hypot(roll, pitch)
    if math.isinf(norm):  # both near the float's top: the norm overflows, not the pair
        big = max(abs(roll), abs(pitch))
        roll, pitch = roll / big, pitch / big
        norm = math.hypot(roll, pitch)
    scale = limit / norm
    return roll * scale, pitch * scale


class RollPitchMode(IntEnum):
    """DJI ``VirtualStickRollPitchControlMode``."""

    ANGLE = 0
    VELOCITY = 1


class YawMode(IntEnum):
    """DJI ``VirtualStickYawControlMode``."""

    ANGLE = 0
    ANGULAR_VELOCITY = 1


class VerticalMode(IntEnum):
    """DJI ``VirtualStickVerticalControlMode``."""

    VELOCITY = 0
    POSITION = 1


class CoordinateSystem(IntEnum):
    """DJI ``VirtualStickFlightCoordinateSystem``."""

    GROUND = 0
    BODY = 1


class GimbalMode(IntEnum):
    """DJI ``RotationMode``."""

    RELATIVE_ANGLE = 0
    ABSOLUTE_ANGLE = 1
    SPEED = 2


@dataclass(frozen=True, slots=True)
class FlightControl:
    """One virtual-stick command, with its four modes.

    Attributes:
        pitch: In VELOCITY/BODY mode, rightward velocity m/s (DJI axis swap).
        roll: In VELOCITY/BODY mode, forward velocity m/s (DJI axis swap).
        yaw: In ANGULAR_VELOCITY mode, deg/s, positive clockwise (right turn).
        vertical_throttle: In VELOCITY mode, m/s, positive up.
        roll_pitch_mode: Interpretation of roll and pitch.
        yaw_mode: Interpretation of yaw.
        vertical_mode: Interpretation of vertical_throttle.
        coordinate_system: GROUND (north/east) or BODY (forward/right).
        land: The controller asks the aircraft to finish the landing (the land flag
            of the published code); the bridge descends to touchdown and stops.
    """

    pitch: float = 0.0
    roll: float = 0.0
    yaw: float = 0.0
    vertical_throttle: float = 0.0
    roll_pitch_mode: RollPitchMode = RollPitchMode.VELOCITY
    yaw_mode: YawMode = YawMode.ANGULAR_VELOCITY
    vertical_mode: VerticalMode = VerticalMode.VELOCITY
    coordinate_system: CoordinateSystem = CoordinateSystem.BODY
    land: bool = False


@dataclass(frozen=True, slots=True)
class GimbalCommand:
    """One gimbal rotation command (DJI ``Rotation``), pitch axis only.

    Attributes:
        mode: ABSOLUTE_ANGLE (pitch in degrees, 0 level, -90 down), RELATIVE_ANGLE
            (degrees added to the current pitch) or SPEED (deg/s).
        pitch: Degrees or deg/s depending on the mode.
    """

    mode: GimbalMode = GimbalMode.ABSOLUTE_ANGLE
    pitch: float = -90.0


@dataclass(frozen=True, slots=True)
class Action:
    """The policy's four discrete branches, each 0 (none), 1 or 2.

    Attributes:
        yaw: 1 turn right (clockwise from above), 2 turn left.
        altitude: 1 up, 2 down.
        forward: 1 forward, 2 back.
        side: 1 right, 2 left.
    """

    yaw: int = 0
    altitude: int = 0
    forward: int = 0
    side: int = 0

    def __post_init__(self) -> None:
        for name in ("yaw", "altitude", "forward", "side"):
            if getattr(self, name) not in (0, 1, 2):
                raise ValueError(
                    f"action branch {name}={getattr(self, name)!r}, expected 0, 1 or 2"
                )

    def as_tuple(self) -> tuple[int, int, int, int]:
        """Return ``(yaw, altitude, forward, side)``."""
        return (self.yaw, self.altitude, self.forward, self.side)


@dataclass(frozen=True, slots=True)
class ActionMapping:
    """Fixed velocities of the discrete branches (the paper evaluated 0.4 m/s).

    Attributes:
        horizontal_mps: Speed of the forward and side branches.
        vertical_mps: Speed of the altitude branch.
        yaw_rate_dps: Rate of the yaw branch.
    """

    horizontal_mps: float = 0.4
    vertical_mps: float = 0.4
    yaw_rate_dps: float = 20.0


def _branch(value: int, positive: int) -> float:
    """Return +1 for the branch's positive choice, -1 for the other, 0 for none."""
    if value == 0:
        return 0.0
    return 1.0 if value == positive else -1.0


def action_to_flight_control(action: Action, mapping: ActionMapping) -> FlightControl:
    """Map a discrete action to a BODY-frame velocity command (DJI axis swap).

    Args:
        action: The policy's branches.
        mapping: Fixed velocities.

    Returns:
        The virtual-stick command.
    """
    return FlightControl(
        roll=mapping.horizontal_mps * _branch(action.forward, 1),
        pitch=mapping.horizontal_mps * _branch(action.side, 1),
        yaw=mapping.yaw_rate_dps * _branch(action.yaw, 1),
        vertical_throttle=mapping.vertical_mps * _branch(action.altitude, 1),
    )


def wrap_deg(angle: float) -> float:
    """Wrap an angle in degrees to [-180, 180)."""
    return (angle + 180.0) % 360.0 - 180.0


def dji_heading(yaw_deg: float) -> float:
    """DJI heading (degrees clockwise from north, yaw ANGLE mode) of a yaw CCW from east."""
    return wrap_deg(90.0 - yaw_deg)


def hover_command() -> FlightControl:
    """Return the zero-velocity command: hold position."""
    return FlightControl()
