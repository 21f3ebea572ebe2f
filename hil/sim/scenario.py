"""Scenario files: TOML descriptions of one landing to simulate.

Every section and key is optional; the defaults are those of the dataclasses below.
A complete file::

    name = "circle"                    # default: the file's stem
    description = "Platform on a 6 m circle at 0.3 m/s"

    [uav]
    start_m = [-5.0, 0.0, 6.0]         # relative to the platform's start; z > 0
    yaw_deg = 0.0                      # CCW from east (+x)
    speed_mps = 1.0                    # the controller's horizontal speed, (0, 15]
    gimbal_pitch_deg = -60.0           # initial, [-90, 0]
    start_jitter_m = 1.0               # seeded: start moved up to this far horizontally
    yaw_jitter_deg = 10.0              # seeded: start yaw turned up to this much

    [platform]
    motion = "circle"                  # static | linear | circle | waypoints | random_walk
    speed_mps = 0.3                    # >= 0
    heading_deg = 90.0                 # initial heading, CCW from east
    radius_m = 6.0                     # circle, > 0
    waypoints_m = [[4.0, 0.0], [4.0, 4.0]]   # waypoints, relative to the start
    turn_rate_dps = 20.0               # random walk turn-rate bound, >= 0
    dwell_s = 0.0                      # waypoints: stop this long at each point, >= 0

    [wind]
    mean_mps = [0.0, 0.0]              # (east, north)
    gust_mps = 0.0                     # std of the gusts per axis, >= 0
    gust_tau_s = 3.0                   # gust correlation time, > 0

    [camera]
    profile = "mavic-air-live"         # a name of hil.core.camera.PROFILES

    [render]                           # hil.sim.render_options.RenderOptions
    brightness = 1.0                   # [0.3, 2.0]
    noise_std = 0.0                    # [0, 50] 8-bit levels
    blur_sigma = 0.0                   # [0, 10] pixels
    jpeg_quality = 85                  # integer [0, 100]; 0 = lossless PNG
    ground = "grass"                   # grass | asphalt | sand

    [run]
    seed = 0                           # integer >= 0
    timeout_s = 60.0                   # > 0

Any problem (TOML syntax, unknown section or key, wrong type, value out of range,
missing file, unknown built-in name) raises one `ScenarioError` whose one-line
message names the file and the key, e.g. ``scenario x.toml: [platform] speed_mps:
expected a number >= 0, found 'fast'``.

Built-in scenarios live in ``hil/sim/scenarios/*.toml`` and are loaded by name.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, cast

from hil.core.camera import MAVIC_AIR_LIVE, PROFILES
from hil.sim.errors import ScenarioError
from hil.sim.platform import MOTIONS, PlatformMotion, PlatformParams
from hil.sim.render_options import RenderOptions
from hil.sim.wind import WindParams
from hil.tomlfile import parse_toml
from hil.tomltable import (
    BadValueError,
    Checker,
    choice,
    integer,
    list_of,
    number,
    read_table,
    sub_table,
    text,
)

__all__ = [
    "GROUNDS",
    "Scenario",
    "UavStart",
    "builtin_scenario_path",
    "builtin_scenarios",
    "load_scenario",
    "parse_scenario",
]

#: Ground textures the renderer knows.
GROUNDS = ("grass", "asphalt", "sand")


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
    """

    start_m: tuple[float, float, float] = (-5.0, 0.0, 6.0)
    yaw_deg: float = 0.0
    speed_mps: float = 1.0
    gimbal_pitch_deg: float = -60.0
    start_jitter_m: float = 1.0
    yaw_jitter_deg: float = 10.0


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
        seed: Seed of every random stream of the run.
        timeout_s: The landing fails if it has not touched down after this long.
    """

    name: str
    source: str = "<string>"
    description: str = ""
    uav: UavStart = field(default_factory=UavStart)
    platform: PlatformParams = field(default_factory=PlatformParams)
    wind: WindParams = field(default_factory=WindParams)
    camera_profile: str = MAVIC_AIR_LIVE.name
    render: RenderOptions = field(default_factory=RenderOptions)
    seed: int = 0
    timeout_s: float = 60.0

    @property
    def timeout_ns(self) -> int:
        """`timeout_s` in int nanoseconds."""
        return round(self.timeout_s * 1e9)

    def with_seed(self, seed: int) -> Scenario:
        """Return the same scenario with another seed.

        Args:
            seed: An integer >= 0.

        Returns:
            The new scenario.

        Raises:
            ScenarioError: The seed is not an integer >= 0.
        """
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ScenarioError(self.source, "[run] seed", "an integer >= 0", seed)
        return dataclasses.replace(self, seed=seed)


# --- keys ----------------------------------------------------------------------------


def _vector(size: int, names: str, extra: str = "") -> Checker[tuple[float, ...]]:
    return list_of(
        number(), min_len=size, max_len=size, expected=f"a list of {size} numbers [{names}]{extra}"
    )


def _start(value: Any) -> tuple[float, float, float]:
    start = cast(tuple[float, float, float], _vector(3, "x, y, z", " with z > 0")(value))
    if not start[2] > 0:
        raise BadValueError("a list of 3 numbers [x, y, z] with z > 0")
    return start


_UAV_KEYS: dict[str, Checker[Any]] = {
    "start_m": _start,
    "yaw_deg": number(),
    "speed_mps": number(0.0, 15.0, lo_open=True),
    "gimbal_pitch_deg": number(-90.0, 0.0),
    "start_jitter_m": number(0.0, 10.0),
    "yaw_jitter_deg": number(0.0, 180.0),
}
_PLATFORM_KEYS: dict[str, Checker[Any]] = {
    "motion": choice(MOTIONS),
    "speed_mps": number(0.0),
    "heading_deg": number(),
    "radius_m": number(0.0, lo_open=True),
    "waypoints_m": list_of(_vector(2, "x, y"), expected="a list of [x, y] points (numbers, m)"),
    "turn_rate_dps": number(0.0, 360.0),
    "dwell_s": number(0.0, 3600.0),
}
_WIND_KEYS: dict[str, Checker[Any]] = {
    "mean_mps": _vector(2, "east, north"),
    "gust_mps": number(0.0, 20.0),
    "gust_tau_s": number(0.0, lo_open=True),
}
_CAMERA_KEYS: dict[str, Checker[Any]] = {"profile": choice(sorted(PROFILES))}
_RENDER_KEYS: dict[str, Checker[Any]] = {
    "brightness": number(0.3, 2.0),
    "noise_std": number(0.0, 50.0),
    "blur_sigma": number(0.0, 10.0),
    "jpeg_quality": integer(0, 100),
    "ground": choice(GROUNDS),
}
_RUN_KEYS: dict[str, Checker[Any]] = {
    "seed": integer(0),
    "timeout_s": number(0.0, lo_open=True),
}
_TOP_KEYS: dict[str, Checker[Any]] = {"name": text(nonempty=True), "description": text()}
_SECTIONS: dict[str, dict[str, Checker[Any]]] = {
    "uav": _UAV_KEYS,
    "platform": _PLATFORM_KEYS,
    "wind": _WIND_KEYS,
    "camera": _CAMERA_KEYS,
    "render": _RENDER_KEYS,
    "run": _RUN_KEYS,
}
_TOP_KNOWN = (
    "one of the sections "
    + ", ".join(f"[{s}]" for s in sorted(_SECTIONS))
    + " or the keys name, description"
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
    doc = parse_toml(text, source, ScenarioError)

    top = read_table(
        source,
        None,
        doc,
        _TOP_KEYS,
        ScenarioError,
        known=_TOP_KNOWN,
        skip=_SECTIONS,
        unknown_tables=True,
    )
    sections = {
        name: read_table(
            source, name, sub_table(source, doc, name, ScenarioError), keys, ScenarioError
        )
        for name, keys in _SECTIONS.items()
    }

    uav = UavStart(**sections["uav"])
    plat = sections["platform"]
    motion = cast(PlatformMotion, plat.get("motion", "static"))
    if motion == "waypoints" and not plat.get("waypoints_m"):
        raise ScenarioError(
            source,
            "[platform] waypoints_m",
            "at least one [x, y] point when motion = 'waypoints'",
            plat.get("waypoints_m", []),
            found_text=None if "waypoints_m" in plat else "no waypoints_m",
        )
    platform = PlatformParams(**plat)
    wind = WindParams(**sections["wind"])
    render = RenderOptions(**sections["render"])
    run = sections["run"]
    return Scenario(
        name=top.get("name", default_name),
        source=source,
        description=top.get("description", ""),
        uav=uav,
        platform=platform,
        wind=wind,
        camera_profile=sections["camera"].get("profile", MAVIC_AIR_LIVE.name),
        render=render,
        seed=run.get("seed", 0),
        timeout_s=run.get("timeout_s", 60.0),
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
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_scenario(text, source, path.stem)
