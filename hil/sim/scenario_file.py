"""Scenario files: the TOML of one landing to simulate, read and checked.

This module reads a file's text into checked values (`check_scenario_text`), from
which `hil.sim.scenario` builds the frozen `Scenario`. Every section and key is
optional; the defaults are those of the model's dataclasses. A complete file::

    name = "circle"                    # default: the file's stem
    description = "Platform on a 6 m circle at 0.3 m/s"

    [uav]
    start_m = [-5.0, 0.0, 6.0]         # relative to the platform's start
    yaw_deg = 0.0                      # CCW from east (+x)
    speed_mps = 1.0                    # the controller's horizontal speed
    gimbal_pitch_deg = -60.0           # initial
    start_jitter_m = 1.0               # seeded: start moved up to this far horizontally
    yaw_jitter_deg = 10.0              # seeded: start yaw turned up to this much
    start_velocity_mps = [0.0, 0.0, 0.0]   # (east, north, up) at time 0: at rest

    [platform]
    motion = "circle"                  # static | linear | circle | waypoints | random_walk | path
    speed_mps = 0.3
    heading_deg = 90.0                 # initial heading, CCW from east
    radius_m = 6.0                     # circle
    waypoints_m = [[4.0, 0.0], [4.0, 4.0]]   # waypoints, relative to the start
    turn_rate_dps = 20.0               # random walk turn-rate bound
    dwell_s = 0.0                      # waypoints: stop this long at each point
    path_m = [[0.0, 0.0, 0.0], [10.0, 3.0, 0.5]]   # path: [t_s, x, y] points (world
                                       # metres at scenario times; hil.sim.platform)

    [wind]
    mean_mps = [0.0, 0.0]              # (east, north)
    gust_mps = 0.0                     # std of the gusts per axis
    gust_tau_s = 3.0                   # gust correlation time

    [camera]
    profile = "mavic-air-live"         # a name of hil.core.camera.PROFILES

    [render]                           # hil.sim.render_options.RenderOptions
    brightness = 1.0                   # [0.3, 2.0]
    noise_std = 0.0                    # [0, 50] 8-bit levels
    blur_sigma = 0.0                   # [0, 10] pixels
    jpeg_quality = 85                  # integer [0, 100]; 0 = lossless PNG
    ground = "grass"                   # grass | asphalt | sand | red-clay
    warm_cast = 0.0                    # [0, 1]: a low sun's colour, 1 = sunset

    [[render.distractor]]              # a red thing that is not the target (any number)
    kind = "tarp"                      # car | tarp | patch (hil.sim.scene_objects)
    at_m = [4.0, 2.5]                  # centre, relative to the platform's start (east, north)
    heading_deg = 30.0                 # its length's direction, CCW from east
    size_m = [3.0, 2.0]                # length, width (default: the kind's)

    [[render.shadow]]                  # darkens what is under it, platform included
    polygon_m = [[1, 0], [3, 0], [3, 5], [1, 5]]   # convex, relative to the platform's start
    factor = 0.5                       # the share of the light left

    [run]
    seed = 0                           # integer
    timeout_s = 60.0

Every number has a physical range, in `SCENARIO_BOUNDS` (the DJI Mavic Air's limits
for altitude and speeds, a few km for positions, an hour for times, 64 bits for the
seed; the table is in README.md, "Scenarios"). Any problem (TOML syntax or limits,
unknown section or key, wrong type, value out of range, missing file, unknown
built-in name) raises one `ScenarioError` whose one-line message names the file, the
key, the range and the value, e.g. ``scenario x.toml: [platform] speed_mps: expected
a number in [0, 15] m/s, found 'fast'``; a key of the n-th (from 0) table of an
array names it: ``[render.distractor[1]] heading_deg``.

The platform starts at the world origin, so the scene objects' coordinates
(relative to the platform's start) are world coordinates: a moving platform drives
away from them. Built-in scenarios (``hil/sim/scenarios/*.toml``) are files like any.
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass
from typing import Any, cast

from hil.core.camera import MAVIC_AIR_LIVE, PROFILES
from hil.core.command import ALTITUDE_LIMIT_M, HORIZONTAL_LIMIT_MPS, VERTICAL_LIMIT_MPS
from hil.sim.errors import ScenarioError
from hil.sim.pipeline_params import PIPELINE_BOUNDS, PIPELINE_KEYS, PipelineParams
from hil.sim.platform import MOTIONS, PlatformMotion, PlatformParams
from hil.sim.render_options import RenderOptions
from hil.sim.scene_objects import (
    DISTRACTOR_KINDS,
    DISTRACTOR_SIZES_M,
    MAX_POLYGON_VERTICES,
    Distractor,
    SceneObject,
    Shadow,
    is_convex,
)
from hil.sim.wind import WindParams
from hil.tomlfile import parse_toml
from hil.tomltable import (
    SEED,
    BadValueError,
    Bound,
    Checker,
    choice,
    read_table,
    sub_table,
    text,
)

__all__ = [
    "DEFAULT_START_TIME",
    "DEFAULT_START_TIME_NS",
    "GROUNDS",
    "SCENARIO_BOUNDS",
    "SECTIONS",
    "START_TIME_RANGE",
    "ScenarioFields",
    "check_bound",
    "check_scenario_text",
    "epoch_ns",
]

#: Ground textures the renderer knows.
GROUNDS = ("grass", "asphalt", "sand", "red-clay")


#: ``[run] start_time`` when a scenario sets none: a fixed instant, so that recordings
#: stay the same run after run (and Foxglove's timeline shows a date, not 1970).
DEFAULT_START_TIME = datetime.datetime(2025, 1, 1, 12, 0, tzinfo=datetime.UTC)
#: The range of ``[run] start_time``: a recording's stamps are int64 nanoseconds.
START_TIME_RANGE = (
    datetime.datetime(1970, 1, 1, tzinfo=datetime.UTC),
    datetime.datetime(2200, 1, 1, tzinfo=datetime.UTC),
)


def epoch_ns(instant: datetime.datetime) -> int:
    """An aware date-time as integer nanoseconds since the Unix epoch (exact)."""
    delta = instant - START_TIME_RANGE[0]
    return (delta.days * 86_400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


DEFAULT_START_TIME_NS = epoch_ns(DEFAULT_START_TIME)

# --- keys ----------------------------------------------------------------------------

#: Positions and distances stay within this of the platform's start, m: a few km, far
#: beyond what the camera can see of a 1 m platform.
_REACH_M = 2000.0
#: The longest time of a scenario, s.
_HOUR_S = 3600.0
_DJI_SPEED = f"DJI horizontal limit {HORIZONTAL_LIMIT_MPS:g} m/s"
#: The most distractors (and, apart, shadows) a scenario may place.
_MAX_OBJECTS = 64

#: The range of every number of a scenario file, by the key its messages name (a
#: vector's components as ``key x, y``). README.md ("Scenarios") shows this table.
SCENARIO_BOUNDS: dict[str, Bound] = {
    "[uav] start_m x, y": Bound(-_REACH_M, _REACH_M, "m", "a few km"),
    "[uav] start_m z": Bound(0.1, ALTITUDE_LIMIT_M, "m", "DJI max altitude 500 m"),
    "[uav] yaw_deg": Bound(-360.0, 360.0, "deg", "one turn either way"),
    "[uav] speed_mps": Bound(0.05, HORIZONTAL_LIMIT_MPS, "m/s", _DJI_SPEED),
    "[uav] gimbal_pitch_deg": Bound(-90.0, 0.0, "deg", "Mavic Air gimbal"),
    "[uav] start_jitter_m": Bound(0.0, 10.0, "m", ""),
    "[uav] yaw_jitter_deg": Bound(0.0, 180.0, "deg", ""),
    "[uav] start_velocity_mps east, north": Bound(
        -HORIZONTAL_LIMIT_MPS, HORIZONTAL_LIMIT_MPS, "m/s", _DJI_SPEED
    ),
    "[uav] start_velocity_mps up": Bound(
        -VERTICAL_LIMIT_MPS,
        VERTICAL_LIMIT_MPS,
        "m/s",
        f"DJI vertical limit {VERTICAL_LIMIT_MPS:g} m/s",
    ),
    "[platform] speed_mps": Bound(
        0.0, HORIZONTAL_LIMIT_MPS, "m/s", "the aircraft's limit: faster is never caught"
    ),
    "[platform] heading_deg": Bound(-360.0, 360.0, "deg", "one turn either way"),
    "[platform] radius_m": Bound(0.5, _REACH_M, "m", "half the plate .. a few km"),
    "[platform] waypoints_m x, y": Bound(-_REACH_M, _REACH_M, "m", "a few km"),
    "[platform] waypoints_m count": Bound(0, 1000, "points", "", integer=True),
    "[platform] turn_rate_dps": Bound(0.0, 360.0, "deg/s", "a turn a second"),
    "[platform] dwell_s": Bound(0.0, _HOUR_S, "s", "an hour"),
    "[platform] path_m t": Bound(0.0, _HOUR_S, "s", "an hour"),
    "[platform] path_m x, y": Bound(-_REACH_M, _REACH_M, "m", "a few km"),
    "[platform] path_m count": Bound(
        2, 10000, "points", "a 20 min track at 8 Hz; a file stays under 1 MiB", integer=True
    ),
    "[wind] mean_mps east, north": Bound(-20.0, 20.0, "m/s", "as the gusts"),
    "[wind] gust_mps": Bound(0.0, 20.0, "m/s", ""),
    "[wind] gust_tau_s": Bound(0.1, 600.0, "s", ""),
    "[render] brightness": Bound(0.3, 2.0, "", "dusk .. glare"),
    "[render] noise_std": Bound(0.0, 50.0, "8-bit levels", ""),
    "[render] blur_sigma": Bound(0.0, 10.0, "px", ""),
    "[render] jpeg_quality": Bound(0, 100, "", "0: raw frames", integer=True),
    "[render] warm_cast": Bound(0.0, 1.0, "", "0: none .. 1: sunset"),
    "[render] distractor count": Bound(0, _MAX_OBJECTS, "tables", "", integer=True),
    "[render.distractor] at_m east, north": Bound(-_REACH_M, _REACH_M, "m", "a few km"),
    "[render.distractor] heading_deg": Bound(-360.0, 360.0, "deg", "one turn either way"),
    "[render.distractor] size_m length, width": Bound(0.1, 100.0, "m", "a toy .. a field"),
    "[render] shadow count": Bound(0, _MAX_OBJECTS, "tables", "", integer=True),
    "[render.shadow] polygon_m east, north": Bound(-_REACH_M, _REACH_M, "m", "a few km"),
    "[render.shadow] polygon_m count": Bound(
        3, MAX_POLYGON_VERTICES, "points", "a convex polygon", integer=True
    ),
    "[render.shadow] factor": Bound(0.05, 1.0, "", "the share of the light left"),
    **PIPELINE_BOUNDS,
    "[run] seed": SEED,
    "[run] timeout_s": Bound(0.1, _HOUR_S, "s", "an hour"),
}


def check_bound(source: str, key: str, value: Any) -> Any:
    """Check a value given in code (not read from a file) against its bound."""
    bound = SCENARIO_BOUNDS[key]
    if not bound.contains(value):
        raise ScenarioError(source, key, bound.expected, value)
    return value


def _bounded(key: str) -> Checker[Any]:
    return SCENARIO_BOUNDS[key].check


def _vector(bounds: tuple[Bound, ...], words: str) -> Checker[tuple[float, ...]]:
    """A list of numbers, each within its component's bound."""

    def check(value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != len(bounds):
            raise BadValueError(words)
        if not all(bound.contains(v) for bound, v in zip(bounds, value, strict=True)):
            raise BadValueError(words)
        return tuple(float(v) for v in value)

    return check


def _pair(key: str, names: str) -> Checker[tuple[float, ...]]:
    """Two components with one bound: ``a list of 2 numbers [x, y] in [-2000, 2000] m``."""
    bound = SCENARIO_BOUNDS[f"{key} {names}"]
    return _vector(
        (bound, bound), f"a list of 2 numbers [{names}] in {bound.interval} {bound.unit}"
    )


_XY = SCENARIO_BOUNDS["[uav] start_m x, y"]
_Z = SCENARIO_BOUNDS["[uav] start_m z"]
_start = _vector(
    (_XY, _XY, _Z),
    f"a list of 3 numbers [x, y, z]: x, y in {_XY.interval} {_XY.unit}, "
    f"z in {_Z.interval} {_Z.unit}",
)
_VH = SCENARIO_BOUNDS["[uav] start_velocity_mps east, north"]
_VZ = SCENARIO_BOUNDS["[uav] start_velocity_mps up"]
_start_velocity = _vector(
    (_VH, _VH, _VZ),
    f"a list of 3 numbers [east, north, up]: east, north in {_VH.interval} {_VH.unit}, "
    f"up in {_VZ.interval} {_VZ.unit}",
)
_point = _pair("[platform] waypoints_m", "x, y")
_WAYPOINTS = SCENARIO_BOUNDS["[platform] waypoints_m count"]
_WAYPOINTS_WORDS = (
    f"a list of at most {int(_WAYPOINTS.hi)} [x, y] points (numbers in "
    f"{SCENARIO_BOUNDS['[platform] waypoints_m x, y'].interval} m)"
)


def _waypoints(value: Any) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or not _WAYPOINTS.contains(len(value)):
        raise BadValueError(_WAYPOINTS_WORDS)
    try:
        return tuple(_point(v) for v in value)
    except BadValueError:
        raise BadValueError(_WAYPOINTS_WORDS) from None


_PATH = SCENARIO_BOUNDS["[platform] path_m count"]
_PATH_T = SCENARIO_BOUNDS["[platform] path_m t"]
_PATH_XY = SCENARIO_BOUNDS["[platform] path_m x, y"]
_PATH_WORDS = (
    f"a list of {int(_PATH.lo)} to {int(_PATH.hi)} [t_s, x, y] points, t in "
    f"{_PATH_T.interval} s strictly increasing, x, y in {_PATH_XY.interval} m"
)
_path_point = _vector((_PATH_T, _PATH_XY, _PATH_XY), _PATH_WORDS)


def _path(value: Any) -> tuple[tuple[float, ...], ...]:
    if not isinstance(value, list) or not _PATH.contains(len(value)):
        found = f"{len(value)} points" if isinstance(value, list) else None
        raise BadValueError(_PATH_WORDS, found)
    points = []
    for i, v in enumerate(value):
        try:
            points.append(_path_point(v))
        except BadValueError:
            raise BadValueError(_PATH_WORDS, f"point {i}: {v!r}") from None
        if i and points[-1][0] <= points[-2][0]:
            raise BadValueError(
                _PATH_WORDS, f"point {i} at t = {points[-1][0]!r} s, not after {points[-2][0]!r} s"
            )
    return tuple(points)


_UAV_KEYS: dict[str, Checker[Any]] = {
    "start_m": _start,
    "yaw_deg": _bounded("[uav] yaw_deg"),
    "speed_mps": _bounded("[uav] speed_mps"),
    "gimbal_pitch_deg": _bounded("[uav] gimbal_pitch_deg"),
    "start_jitter_m": _bounded("[uav] start_jitter_m"),
    "yaw_jitter_deg": _bounded("[uav] yaw_jitter_deg"),
    "start_velocity_mps": _start_velocity,
}
_PLATFORM_KEYS: dict[str, Checker[Any]] = {
    "motion": choice(MOTIONS),
    "speed_mps": _bounded("[platform] speed_mps"),
    "heading_deg": _bounded("[platform] heading_deg"),
    "radius_m": _bounded("[platform] radius_m"),
    "waypoints_m": _waypoints,
    "turn_rate_dps": _bounded("[platform] turn_rate_dps"),
    "dwell_s": _bounded("[platform] dwell_s"),
    "path_m": _path,
}
_WIND_KEYS: dict[str, Checker[Any]] = {
    "mean_mps": _pair("[wind] mean_mps", "east, north"),
    "gust_mps": _bounded("[wind] gust_mps"),
    "gust_tau_s": _bounded("[wind] gust_tau_s"),
}
_CAMERA_KEYS: dict[str, Checker[Any]] = {"profile": choice(sorted(PROFILES))}


def _tables(name: str) -> Checker[tuple[dict[str, Any], ...]]:
    """An array of tables ``[[render.<name>]]``, each read later (`_scene_objects`)."""
    bound = SCENARIO_BOUNDS[f"[render] {name} count"]
    words = f"an array of at most {int(bound.hi)} tables [[render.{name}]]"

    def check(value: Any) -> tuple[dict[str, Any], ...]:
        if not isinstance(value, list) or not bound.contains(len(value)):
            raise BadValueError(words)
        if not all(isinstance(item, dict) for item in value):
            raise BadValueError(words)
        return tuple(value)

    return check


_POLYGON = SCENARIO_BOUNDS["[render.shadow] polygon_m count"]
_POLYGON_XY = SCENARIO_BOUNDS["[render.shadow] polygon_m east, north"]
_POLYGON_WORDS = (
    f"a convex polygon of {int(_POLYGON.lo)} to {int(_POLYGON.hi)} [east, north] points "
    f"(numbers in {_POLYGON_XY.interval} {_POLYGON_XY.unit})"
)
_polygon_point = _pair("[render.shadow] polygon_m", "east, north")


def _polygon(value: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(value, list) or not _POLYGON.contains(len(value)):
        raise BadValueError(_POLYGON_WORDS)
    try:
        points = tuple((p[0], p[1]) for p in (_polygon_point(v) for v in value))
    except BadValueError:
        raise BadValueError(_POLYGON_WORDS) from None
    if not is_convex(points):
        raise BadValueError(_POLYGON_WORDS)
    return points


_DISTRACTOR_KEYS: dict[str, Checker[Any]] = {
    "kind": choice(DISTRACTOR_KINDS),
    "at_m": _pair("[render.distractor] at_m", "east, north"),
    "heading_deg": _bounded("[render.distractor] heading_deg"),
    "size_m": _pair("[render.distractor] size_m", "length, width"),
}
_SHADOW_KEYS: dict[str, Checker[Any]] = {
    "polygon_m": _polygon,
    "factor": _bounded("[render.shadow] factor"),
}
#: Keys each table of an array must have, with what the message expects.
_REQUIRED: dict[str, dict[str, str]] = {
    "distractor": {
        "kind": "one of " + ", ".join(repr(k) for k in DISTRACTOR_KINDS),
        "at_m": (
            f"a list of 2 numbers [east, north] in {_XY.interval} {_XY.unit}, "
            "relative to the platform's start"
        ),
    },
    "shadow": {"polygon_m": _POLYGON_WORDS},
}
_RENDER_KEYS: dict[str, Checker[Any]] = {
    "brightness": _bounded("[render] brightness"),
    "noise_std": _bounded("[render] noise_std"),
    "blur_sigma": _bounded("[render] blur_sigma"),
    "jpeg_quality": _bounded("[render] jpeg_quality"),
    "ground": choice(GROUNDS),
    "warm_cast": _bounded("[render] warm_cast"),
    "distractor": _tables("distractor"),
    "shadow": _tables("shadow"),
}
_START_TIME_WORDS = (
    "a TOML date-time with its offset, e.g. 2025-01-01T12:00:00Z, from 1970-01-01 to 2200-01-01"
)


def _start_time(value: Any) -> int:
    """``[run] start_time``: an offset date-time (a local one would depend on the host)."""
    if isinstance(value, datetime.date | datetime.time):
        found = value.isoformat()  # as the file wrote it, not datetime.datetime(...)
        if isinstance(value, datetime.datetime) and value.utcoffset() is None:
            found += " (no offset)"
        if not isinstance(value, datetime.datetime) or value.utcoffset() is None:
            raise BadValueError(_START_TIME_WORDS, found)
        if not START_TIME_RANGE[0] <= value < START_TIME_RANGE[1]:
            raise BadValueError(_START_TIME_WORDS, found)
        return epoch_ns(value)
    raise BadValueError(_START_TIME_WORDS)


_RUN_KEYS: dict[str, Checker[Any]] = {
    "seed": _bounded("[run] seed"),
    "timeout_s": _bounded("[run] timeout_s"),
    "start_time": _start_time,
}
_TOP_KEYS: dict[str, Checker[Any]] = {"name": text(nonempty=True), "description": text()}
#: Each section's keys and their checkers.
SECTIONS: dict[str, dict[str, Checker[Any]]] = {
    "uav": _UAV_KEYS,
    "platform": _PLATFORM_KEYS,
    "wind": _WIND_KEYS,
    "camera": _CAMERA_KEYS,
    "render": _RENDER_KEYS,
    "pipeline": PIPELINE_KEYS,
    "run": _RUN_KEYS,
}
_TOP_KNOWN = (
    "one of the sections "
    + ", ".join(f"[{s}]" for s in sorted(SECTIONS))
    + " or the keys name, description"
)


@dataclass(frozen=True, slots=True)
class ScenarioFields:
    """A scenario file's checked values, from which `hil.sim.scenario` builds its model.

    Attributes:
        name: The file's ``name``, or None when it sets none.
        description: Its ``description``.
        uav: The ``[uav]`` keys it sets, checked (`hil.sim.scenario.UavStart`'s fields).
        platform: The platform's motion.
        wind: The wind field.
        camera_profile: A name of `hil.core.camera.PROFILES`.
        render: The virtual camera's options, scene objects included.
        pipeline: The loop's latencies, rate and drops (``[pipeline]``).
        seed: ``[run] seed``.
        timeout_s: ``[run] timeout_s``.
        start_time_ns: ``[run] start_time`` in ns since the Unix epoch.
    """

    name: str | None
    description: str
    uav: dict[str, Any]
    platform: PlatformParams
    wind: WindParams
    camera_profile: str
    render: RenderOptions
    pipeline: PipelineParams
    seed: int
    timeout_s: float
    start_time_ns: int


def check_scenario_text(text: str, source: str = "<string>") -> ScenarioFields:
    """Read and check the TOML text of a scenario.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.

    Returns:
        Its checked values.

    Raises:
        ScenarioError: The text is not valid TOML or not a valid scenario.
    """
    doc = parse_toml(text, source, ScenarioError)

    top = read_table(
        source,
        None,
        doc,
        _TOP_KEYS,
        ScenarioError,
        known=_TOP_KNOWN,
        skip=SECTIONS,
        unknown_tables=True,
    )
    sections = {
        name: read_table(
            source, name, sub_table(source, doc, name, ScenarioError), keys, ScenarioError
        )
        for name, keys in SECTIONS.items()
    }
    platform = _platform(source, sections["platform"])
    wind = WindParams(**sections["wind"])
    render_keys = dict(sections["render"])
    objects = _scene_objects(
        source, render_keys.pop("distractor", ()), render_keys.pop("shadow", ())
    )
    render = RenderOptions(**render_keys, objects=objects)
    run = sections["run"]
    return ScenarioFields(
        name=top.get("name"),
        description=top.get("description", ""),
        uav=sections["uav"],
        platform=platform,
        wind=wind,
        camera_profile=sections["camera"].get("profile", MAVIC_AIR_LIVE.name),
        render=render,
        pipeline=PipelineParams(**sections["pipeline"]),
        seed=run.get("seed", 0),
        timeout_s=run.get("timeout_s", 60.0),
        start_time_ns=run.get("start_time", DEFAULT_START_TIME_NS),
    )


def _platform(source: str, plat: dict[str, Any]) -> PlatformParams:
    """The ``[platform]`` keys, with the points its motion needs."""
    motion = cast(PlatformMotion, plat.get("motion", "static"))
    if motion == "waypoints" and not plat.get("waypoints_m"):
        raise ScenarioError(
            source,
            "[platform] waypoints_m",
            "at least one [x, y] point when motion = 'waypoints'",
            plat.get("waypoints_m", []),
            found_text=None if "waypoints_m" in plat else "no waypoints_m",
        )
    if motion == "path" and "path_m" not in plat:
        raise ScenarioError(
            source,
            "[platform] path_m",
            _PATH_WORDS + " when motion = 'path'",
            None,
            found_text="no path_m",
        )
    return PlatformParams(**plat)


def _scene_objects(
    source: str, distractors: tuple[dict[str, Any], ...], shadows: tuple[dict[str, Any], ...]
) -> tuple[SceneObject, ...]:
    """The ``[[render.distractor]]`` and ``[[render.shadow]]`` tables as scene objects."""
    objects: list[SceneObject] = []
    for name, tables, keys in (
        ("distractor", distractors, _DISTRACTOR_KEYS),
        ("shadow", shadows, _SHADOW_KEYS),
    ):
        for i, table in enumerate(tables):
            section = f"render.{name}[{i}]"
            values = read_table(source, section, table, keys, ScenarioError)
            for key, expected in _REQUIRED[name].items():
                if key not in values:
                    raise ScenarioError(
                        source, f"[{section}] {key}", expected, None, found_text=f"no {key}"
                    )
            if name == "shadow":
                objects.append(Shadow(values["polygon_m"], values.get("factor", 0.5)))
                continue
            kind = values["kind"]
            length, width = values.get("size_m", DISTRACTOR_SIZES_M[kind])
            east, north = values["at_m"]
            objects.append(
                Distractor(kind, east, north, values.get("heading_deg", 0.0), length, width)
            )
    return tuple(objects)
