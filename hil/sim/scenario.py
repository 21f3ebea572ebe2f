"""Scenarios: one landing to simulate, as a frozen value, and the built-in ones.

`Scenario` and its parts (`UavStart` here; the platform's, wind's and render's
parameters in their modules) are the model; `hil.sim.scenario_file` reads and
checks a scenario file's TOML (its format, the bounds of every number and the
one-line `ScenarioError` of a bad value) and `parse_scenario` and `load_scenario`
build the model from it. `scenario_toml` writes a scenario back as a file.

Built-in scenarios live in ``hil/sim/scenarios/*.toml`` and are loaded by name.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from hil.core.camera import MAVIC_AIR_LIVE
from hil.sim.errors import ScenarioError
from hil.sim.pipeline_params import LatencyDist, PipelineParams, pipeline_table
from hil.sim.platform import PlatformParams
from hil.sim.render_options import RenderOptions
from hil.sim.scenario_file import (
    DEFAULT_START_TIME,
    DEFAULT_START_TIME_NS,
    GROUNDS,
    SCENARIO_BOUNDS,
    SECTIONS,
    START_TIME_RANGE,
    check_bound,
    check_scenario_text,
    epoch_ns,
)
from hil.sim.scene_objects import Distractor
from hil.sim.wind import WindParams
from hil.tomlfile import read_toml_bytes
from hil.tomltable import Bound

__all__ = [
    "DEFAULT_START_TIME",
    "DEFAULT_START_TIME_NS",
    "GROUNDS",
    "SCENARIO_BOUNDS",
    "SWEEP_KEYS",
    "Scenario",
    "UavStart",
    "builtin_scenario_path",
    "builtin_scenarios",
    "epoch_ns",
    "load_scenario",
    "override_scenario",
    "parse_scenario",
    "refuse_pipeline_knobs",
    "scenario_toml",
]


@dataclass(frozen=True, slots=True)
class UavStart:
    """Where the aircraft starts and how fast the controller flies it.

    Attributes:
        start_m: (x, y, z) relative to the platform's start, m; z > 0.
        yaw_deg: Initial heading, degrees CCW from east.
        speed_mps: The controller's commanded horizontal speed, m/s.
        gimbal_pitch_deg: Initial gimbal pitch, degrees in [-90, 0].
        start_jitter_m: Radius of the seeded random horizontal shift of the start
            (uniform over the disc), so that seeds differ; 0 disables it.
        yaw_jitter_deg: Bound of the seeded random turn of the start yaw (uniform).
        start_velocity_mps: (east, north, up) velocity at time 0, m/s: at rest by
            default (``hil resim`` starts a re-flight mid-flight).
    """

    start_m: tuple[float, float, float] = (-5.0, 0.0, 6.0)
    yaw_deg: float = 0.0
    speed_mps: float = 1.0
    gimbal_pitch_deg: float = -60.0
    start_jitter_m: float = 1.0
    yaw_jitter_deg: float = 10.0
    start_velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Scenario:
    """One landing to simulate.

    Attributes:
        name: Short name (the file's stem unless the file sets ``name``).
        source: Where it was loaded from (a path, or ``<string>``).
        description: Free text.
        uav: Start pose and controller speed.
        platform: Platform motion.
        wind: Wind field.
        camera_profile: A name of `hil.core.camera.PROFILES`.
        render: Image degradations of the virtual camera.
        pipeline: The loop's latencies, processing rate and frame drops
            (``[pipeline]``, `hil.sim.pipeline_params`); the default has none.
        seed: Seed of every random stream of the run.
        timeout_s: The landing fails if it has not touched down after this long.
        start_time_ns: The wall-clock instant (ns since the Unix epoch) that stream
            time 0 stands for in a recording's log and publish times (``[run]
            start_time``); fixed, so that a recording does not depend on when it ran.
    """

    name: str
    source: str = "<string>"
    description: str = ""
    uav: UavStart = field(default_factory=UavStart)
    platform: PlatformParams = field(default_factory=PlatformParams)
    wind: WindParams = field(default_factory=WindParams)
    camera_profile: str = MAVIC_AIR_LIVE.name
    render: RenderOptions = field(default_factory=RenderOptions)
    pipeline: PipelineParams = field(default_factory=PipelineParams)
    seed: int = 0
    timeout_s: float = 60.0
    start_time_ns: int = DEFAULT_START_TIME_NS

    @property
    def timeout_ns(self) -> int:
        """`timeout_s` in int nanoseconds.

        Raises:
            ScenarioError: `timeout_s` is outside its bound (a scenario built in code
                rather than loaded: the loader refuses it first).
        """
        check_bound(self.source, "[run] timeout_s", self.timeout_s)
        return round(self.timeout_s * 1e9)

    def with_seed(self, seed: int) -> Scenario:
        """Return the same scenario with another seed.

        Args:
            seed: An integer in [0, 2**64).

        Returns:
            The new scenario.

        Raises:
            ScenarioError: The seed is not an integer in [0, 2**64).
        """
        check_bound(self.source, "[run] seed", seed)
        return dataclasses.replace(self, seed=seed)

    def with_process_latency(self, latency: LatencyDist) -> Scenario:
        """The same scenario with another ``[pipeline] process_latency_ms``.

        ``hil land --latency-profile`` sets a recording's stage timings this way
        (`hil.budget.latency_profile`); the other knobs stay as the file set them.
        """
        return dataclasses.replace(
            self, pipeline=dataclasses.replace(self.pipeline, process_latency_ms=latency)
        )


#: The components of a scenario's vectors that a sweep may set one at a time, each
#: with the key of its bound.
VECTOR_COMPONENTS: dict[str, tuple[tuple[str, str], ...]] = {
    "[uav] start_m": (
        ("x", "[uav] start_m x, y"),
        ("y", "[uav] start_m x, y"),
        ("z", "[uav] start_m z"),
    ),
    "[wind] mean_mps": (
        ("east", "[wind] mean_mps east, north"),
        ("north", "[wind] mean_mps east, north"),
    ),
}


def _sweep_keys() -> dict[str, Bound]:
    keys: dict[str, Bound] = {}
    for section, fields in SECTIONS.items():
        for name in fields:
            key = f"[{section}] {name}"
            if key in SCENARIO_BOUNDS and key != "[run] seed":  # the seed is the run's
                keys[key] = SCENARIO_BOUNDS[key]
            if section == "pipeline" and name.endswith("_latency_ms"):  # as a constant
                keys[key] = SCENARIO_BOUNDS["[pipeline] latency_ms mean, sd, samples"]
            for component, bound_key in VECTOR_COMPONENTS.get(key, ()):
                keys[f"{key} {component}"] = SCENARIO_BOUNDS[bound_key]
    return keys


#: The scenario numbers a grid (``hil envelope``) may sweep, by the key messages name,
#: with their bounds: every number of a scenario file but the seed, and each component
#: of the UAV's start and of the mean wind (``[uav] start_m z``).
SWEEP_KEYS: dict[str, Bound] = _sweep_keys()


def override_scenario(scenario: Scenario, key: str, value: float) -> Scenario:
    """The scenario with one number of `SWEEP_KEYS` set, as its file would set it.

    Args:
        scenario: The scenario.
        key: A key of `SWEEP_KEYS`, e.g. ``[platform] speed_mps``.
        value: The new value.

    Returns:
        The new scenario.

    Raises:
        ScenarioError: The key is not a sweep key, or the value is outside its bound.
    """
    bound = SWEEP_KEYS.get(key)
    if bound is None:
        raise ScenarioError(
            scenario.source, key, "a scenario number (" + ", ".join(SWEEP_KEYS) + ")", key
        )
    if not bound.contains(value):
        raise ScenarioError(scenario.source, key, bound.expected, value)
    number = bound.check(value)
    section, _, rest = key[1:].partition("] ")
    name, _, component = rest.partition(" ")
    if section == "run":
        return dataclasses.replace(scenario, **{name: number})
    part = getattr(scenario, section)
    if section == "pipeline" and name.endswith("_latency_ms"):
        number = LatencyDist(mean_ms=number)  # a sweep sets a constant latency
    if component:
        vector = list(getattr(part, name))
        names = [c for c, _ in VECTOR_COMPONENTS[f"[{section}] {name}"]]
        vector[names.index(component)] = number
        number = tuple(vector)
    return dataclasses.replace(scenario, **{section: dataclasses.replace(part, **{name: number})})


def refuse_pipeline_knobs(scenario: Scenario, where: str) -> None:
    """Refuse a scenario's ``[pipeline]`` knobs where the loop does not model them.

    The knobs are modelled wherever the loop runs on simulated time (`hil land`,
    suites, ``hil up --lockstep``, the training env: `hil.sim.pipeline_timing`); a
    live ``hil up`` has its own, real latencies.

    Raises:
        ScenarioError: The scenario sets a ``[pipeline]`` knob.
    """
    pipe = scenario.pipeline
    if not pipe.is_default:
        default = PipelineParams()
        found = ", ".join(
            f.name
            for f in dataclasses.fields(pipe)
            if getattr(pipe, f.name) != getattr(default, f.name)
        )
        raise ScenarioError(
            scenario.source,
            "[pipeline]",
            f"no [pipeline] knobs in {where} (they are modelled in hil land, suites, "
            "hil up --lockstep and training)",
            None,
            found_text=found,
        )


def parse_scenario(text: str, source: str = "<string>", default_name: str = "scenario") -> Scenario:
    """Parse the TOML text of a scenario.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.
        default_name: The name when the text sets none (the file's stem).

    Returns:
        The scenario.

    Raises:
        ScenarioError: The text is not valid TOML or not a valid scenario.
    """
    checked = check_scenario_text(text, source)
    return Scenario(
        name=default_name if checked.name is None else checked.name,
        source=source,
        description=checked.description,
        uav=UavStart(**checked.uav),
        platform=checked.platform,
        wind=checked.wind,
        camera_profile=checked.camera_profile,
        render=checked.render,
        pipeline=checked.pipeline,
        seed=checked.seed,
        timeout_s=checked.timeout_s,
        start_time_ns=checked.start_time_ns,
    )


# --- files ---------------------------------------------------------------------------


def _builtin_dir() -> Path:
    return Path(str(resources.files("hil.sim") / "scenarios"))


def builtin_scenarios() -> list[str]:
    """Return the names of the built-in scenarios, sorted."""
    return sorted(p.stem for p in _builtin_dir().glob("*.toml"))


def _unknown(source: str, found: object, found_text: str | None = None) -> ScenarioError:
    names = ", ".join(builtin_scenarios())
    return ScenarioError(
        source,
        "",
        f"a built-in scenario ({names}) or the path of a .toml file",
        found,
        found_text=found_text,
    )


def builtin_scenario_path(name: str) -> Path:
    """Return the file of a built-in scenario.

    Args:
        name: One of `builtin_scenarios`.

    Returns:
        Its path inside the installed package.

    Raises:
        ScenarioError: No built-in scenario has that name.
    """
    if name not in builtin_scenarios():
        raise _unknown(name, name)
    return _builtin_dir() / f"{name}.toml"


def _is_bare_name(text: str) -> bool:
    """A string without a directory part or .toml suffix names a built-in."""
    return not text.endswith(".toml") and "/" not in text and os.sep not in text


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a built-in scenario by name, or a scenario file by path.

    A string with no directory part and no ``.toml`` suffix is a built-in name
    (write ``./static`` for a file called ``static``); anything else is a path.

    Args:
        name_or_path: A name of `builtin_scenarios` or a path to a ``.toml`` file.

    Returns:
        The scenario.

    Raises:
        ScenarioError: Unknown name, missing file, bad TOML or a bad value.
    """
    if isinstance(name_or_path, str) and _is_bare_name(name_or_path):
        path = builtin_scenario_path(name_or_path)
    else:
        path = Path(name_or_path)
    source = str(path)
    if not path.exists():
        raise _unknown(source, str(name_or_path), "no such file")
    if not path.is_file():
        raise _unknown(source, str(name_or_path), "not a file")
    data = read_toml_bytes(path, ScenarioError)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_scenario(text, source, path.stem)


# --- writing -------------------------------------------------------------------------


def _toml_value(value: Any) -> str:
    """One TOML value: floats as ``repr`` (exact round trip), strings JSON-quoted."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        text = repr(value)
        return text if ("." in text or "e" in text or "n" in text) else text + ".0"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML form for {value!r}")


def scenario_toml(scenario: Scenario) -> str:
    """The TOML text of a scenario: `parse_scenario` reads it back as the same value.

    Every key is written (the defaults too), so the file says all it means.

    Args:
        scenario: The scenario.

    Returns:
        The file's text.
    """
    lines = [f"name = {_toml_value(scenario.name)}"]
    if scenario.description:
        lines.append(f"description = {_toml_value(scenario.description)}")

    def section(name: str, values: dict[str, Any]) -> None:
        lines.append(f"\n[{name}]")
        lines.extend(f"{key} = {_toml_value(value)}" for key, value in values.items())

    uav = scenario.uav
    section("uav", {f.name: getattr(uav, f.name) for f in dataclasses.fields(uav)})
    plat = scenario.platform
    values = {
        f.name: getattr(plat, f.name)
        for f in dataclasses.fields(plat)
        if f.init and f.name not in ("waypoints_m", "path_m")
    }
    if plat.waypoints_m:
        values["waypoints_m"] = plat.waypoints_m
    section("platform", values)
    if plat.path_m:
        # One point a line: a long track stays readable and diffable.
        lines.append("path_m = [")
        lines.extend(f"  {_toml_value(p)}," for p in plat.path_m)
        lines.append("]")
    wind = scenario.wind
    section("wind", {f.name: getattr(wind, f.name) for f in dataclasses.fields(wind)})
    section("camera", {"profile": scenario.camera_profile})
    render = scenario.render
    section(
        "render",
        {
            f.name: getattr(render, f.name)
            for f in dataclasses.fields(render)
            if f.name != "objects"
        },
    )
    for obj in render.objects:
        if isinstance(obj, Distractor):
            lines.append("\n[[render.distractor]]")
            lines.append(f"kind = {_toml_value(obj.kind)}")
            lines.append(f"at_m = {_toml_value((obj.x, obj.y))}")
            lines.append(f"heading_deg = {_toml_value(obj.heading_deg)}")
            lines.append(f"size_m = {_toml_value((obj.length_m, obj.width_m))}")
        else:
            lines.append("\n[[render.shadow]]")
            lines.append(f"polygon_m = {_toml_value(obj.polygon)}")
            lines.append(f"factor = {_toml_value(obj.factor)}")
    if not scenario.pipeline.is_default:
        section("pipeline", pipeline_table(scenario.pipeline))
    start = START_TIME_RANGE[0] + datetime.timedelta(microseconds=scenario.start_time_ns // 1000)
    run = {"seed": scenario.seed, "timeout_s": scenario.timeout_s}
    section("run", run)
    lines.append("start_time = " + start.isoformat().replace("+00:00", "Z"))
    return "\n".join(lines) + "\n"
