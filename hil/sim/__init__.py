"""The simulated world: DJI UAV, gimbal, moving platform, wind, renderer, scenarios.

Each model is a pure ``step(state, inputs, params, dt_ns[, rng])`` over frozen
dataclasses; `World` is the thin mutable wrapper that holds the state and the
seeded random streams. `Renderer` draws the virtual camera's frames from a pose.
"""

from __future__ import annotations

from hil.sim.errors import ScenarioError, SimError
from hil.sim.platform import PLATFORM_SIZE_M, TARGET_SIZE_M
from hil.sim.render import PlatformPose, Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import Scenario, builtin_scenarios, load_scenario
from hil.sim.world import Touchdown, World

__all__ = [
    "PLATFORM_SIZE_M",
    "TARGET_SIZE_M",
    "PlatformPose",
    "RenderOptions",
    "Renderer",
    "Scenario",
    "ScenarioError",
    "SimError",
    "Touchdown",
    "World",
    "builtin_scenarios",
    "load_scenario",
]
