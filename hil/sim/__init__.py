"""The simulated world: DJI UAV, gimbal, moving platform, wind, renderer, scenarios.

Each model is a pure ``step(state, inputs, params, dt_ns[, rng])`` over frozen
dataclasses; `World` is the thin mutable wrapper that holds the state and the
seeded random streams. `Renderer` draws the virtual camera's frames from a pose,
with the scene objects (`Distractor`, `Shadow`: `hil.sim.scene_objects`) on the
ground.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hil.lazy import lazy_attribute

if TYPE_CHECKING:
    from hil.sim.errors import ScenarioError, SimError
    from hil.sim.platform import PLATFORM_SIZE_M, TARGET_SIZE_M
    from hil.sim.render import PlatformPose, Renderer
    from hil.sim.render_options import RenderOptions
    from hil.sim.scenario import Scenario, builtin_scenarios, load_scenario
    from hil.sim.scene_objects import Distractor, Shadow
    from hil.sim.world import Touchdown, World

#: Where each name lives. Imported on first use: a process that needs the world but
#: not the renderer (the bridge node) never loads OpenCV (a fast start, issue 35).
_HOMES = {
    "ScenarioError": "errors",
    "SimError": "errors",
    "PLATFORM_SIZE_M": "platform",
    "TARGET_SIZE_M": "platform",
    "PlatformPose": "render",
    "Renderer": "render",
    "RenderOptions": "render_options",
    "Scenario": "scenario",
    "builtin_scenarios": "scenario",
    "load_scenario": "scenario",
    "Distractor": "scene_objects",
    "Shadow": "scene_objects",
    "Touchdown": "world",
    "World": "world",
}


def __getattr__(name: str) -> Any:
    """A name of `__all__`, from its module (imported now, once)."""
    return lazy_attribute(__name__, _HOMES, name)


__all__ = [
    "PLATFORM_SIZE_M",
    "TARGET_SIZE_M",
    "Distractor",
    "PlatformPose",
    "RenderOptions",
    "Renderer",
    "Scenario",
    "ScenarioError",
    "Shadow",
    "SimError",
    "Touchdown",
    "World",
    "builtin_scenarios",
    "load_scenario",
]
