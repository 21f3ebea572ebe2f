"""The pure core: camera model, geometry, observations, controller, command mapping.

Nothing here does I/O, reads a clock, keeps global state or draws unseeded random
numbers (docs/architecture.md §2, §4).
"""

from __future__ import annotations

from hil.core.camera import MAVIC_AIR_LIVE, CameraProfile, profile_by_name
from hil.core.command import Action, ActionMapping, FlightControl, GimbalCommand
from hil.core.controller import ControllerParams, Phase, Telemetry, controller_step
from hil.core.errors import BBoxError, CameraProfileError, CoreError
from hil.core.geometry import BBox, TargetEstimate, estimate_exact, estimate_linear
from hil.core.observation import observation

__all__ = [
    "MAVIC_AIR_LIVE",
    "Action",
    "ActionMapping",
    "BBox",
    "BBoxError",
    "CameraProfile",
    "CameraProfileError",
    "ControllerParams",
    "CoreError",
    "FlightControl",
    "GimbalCommand",
    "Phase",
    "TargetEstimate",
    "Telemetry",
    "controller_step",
    "estimate_exact",
    "estimate_linear",
    "observation",
    "profile_by_name",
]
