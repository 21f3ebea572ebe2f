"""The launch file of ``hil up``: `Launch`, `NodeLaunch`, `parse_launch`, `load_launch`.

A launch file (TOML, every key optional)::

    [run]
    scenario = "linear"        # built-in name or path (relative to the launch file)
    seed = 1
    timeout_s = 120.0          # wall-clock limit (default: scenario timeout + 30 s)
    ready_timeout_s = 30.0     # how long the nodes may take to appear
    grace_s = 5.0              # SIGTERM to SIGKILL

    [nodes.dji_bridge]         # also nodes.virtual_camera, nodes.jetson_runner
    listen = ["tcp/127.0.0.1:7447"]   # default: a free loopback port
    connect = []                      # extra endpoints (the nodes always join each other)
    state_hz = 30                     # bridge: state rate
    command_timeout_s = 0.5           # bridge: hover after this
    resend_hz = 10                    # bridge: resend of the last command (5-25, 0 off)
    # virtual_camera: jpeg_quality (0 raw, 1-100 JPEG), source ("render" | "log:PATH" |
    #   "video:PATH", paths as given, relative to the working directory), rate (playback)
    # jetson_runner: fps (8), policy ("baseline"), geometry ("linear" | "exact")

An unknown section or key, or a value of the wrong type, is a one-line error.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.tomlfile import parse_toml
from hil.up.errors import LaunchError

__all__ = ["NODE_NAMES", "Launch", "NodeLaunch", "load_launch", "parse_launch"]

#: The nodes ``hil up`` starts, by ROS 2 node name, with their ``hil node`` names.
NODE_NAMES: dict[str, str] = {
    "dji_bridge": "dji-bridge",
    "virtual_camera": "virtual-camera",
    "jetson_runner": "jetson-runner",
}

#: Per-node launch keys: TOML key -> (command-line option, Python type).
_NODE_OPTIONS: dict[str, dict[str, tuple[str, type]]] = {
    "dji_bridge": {
        "state_hz": ("--state-hz", int),
        "command_timeout_s": ("--command-timeout", float),
        "resend_hz": ("--resend-hz", float),
    },
    "virtual_camera": {
        "jpeg_quality": ("--jpeg-quality", int),
        "source": ("--source", str),
        "rate": ("--rate", float),
    },
    "jetson_runner": {
        "fps": ("--fps", int),
        "policy": ("--policy", str),
        "geometry": ("--geometry", str),
    },
}
_RUN_KEYS = ("scenario", "seed", "timeout_s", "ready_timeout_s", "grace_s")


@dataclass(frozen=True)
class NodeLaunch:
    """How one node is started.

    Attributes:
        listen: Its listen endpoints (empty: a free loopback port).
        connect: Extra endpoints to connect to.
        options: Extra command-line options, in order.
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    options: tuple[str, ...] = ()


@dataclass(frozen=True)
class Launch:
    """What a launch file (and the command line) says.

    Attributes:
        scenario: Scenario name or path (None: none given yet).
        seed: Overrides the scenario's seed.
        timeout_s: Wall-clock limit (None: scenario timeout + 30 s).
        ready_timeout_s: How long the nodes may take to appear.
        grace_s: Time between SIGTERM and SIGKILL at the stop.
        nodes: Per-node settings, by node name.
    """

    scenario: str | None = None
    seed: int | None = None
    timeout_s: float | None = None
    ready_timeout_s: float = 30.0
    grace_s: float = 5.0
    nodes: Mapping[str, NodeLaunch] = field(default_factory=dict)


def _number(source: str, key: str, value: object, *, integer: bool = False) -> float:
    ok = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not ok or not math.isfinite(float(value)):  # type: ignore[arg-type]
        raise LaunchError(source, key, "an integer" if integer else "a number", value)
    return float(value)  # type: ignore[arg-type]


def _endpoints(source: str, key: str, value: object) -> tuple[str, ...]:
    from hil.bus.config import validate_endpoint
    from hil.bus.errors import EndpointError

    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise LaunchError(source, key, "a list of endpoint strings", value)
    try:
        return tuple(validate_endpoint(v) for v in value)
    except EndpointError as exc:
        raise LaunchError(
            source, key, "valid Zenoh endpoints", value, found_text=str(exc)
        ) from None


def _node(source: str, name: str, table: object) -> NodeLaunch:
    where = f"[nodes.{name}]"
    if not isinstance(table, dict):
        raise LaunchError(source, where, "a table", table)
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    options: list[str] = []
    allowed = _NODE_OPTIONS[name]
    for key, value in table.items():
        if key == "listen":
            listen = _endpoints(source, f"{where} listen", value)
        elif key == "connect":
            connect = _endpoints(source, f"{where} connect", value)
        elif key in allowed:
            option, kind = allowed[key]
            if kind is str:
                if not isinstance(value, str):
                    raise LaunchError(source, f"{where} {key}", "a string", value)
                text = value
            elif kind is int:
                text = str(int(_number(source, f"{where} {key}", value, integer=True)))
            else:
                text = repr(_number(source, f"{where} {key}", value))
            options += [option, text]
        else:
            known = ", ".join(["listen", "connect", *allowed])
            raise LaunchError(
                source, where, f"one of the keys {known}", key, found_text=f"unknown key {key!r}"
            )
    return NodeLaunch(listen, connect, tuple(options))


def parse_launch(text: str, source: str = "<string>") -> Launch:
    """Parse a launch file.

    Args:
        text: The TOML text.
        source: Where it came from (for messages; a relative scenario path is taken
            relative to its folder).

    Returns:
        The launch settings.

    Raises:
        LaunchError: Bad TOML, an unknown section or key, a value of the wrong type.
    """
    doc = parse_toml(text, source, LaunchError)
    run: dict[str, Any] = {}
    nodes: dict[str, NodeLaunch] = {}
    for section, table in doc.items():
        if section == "run":
            if not isinstance(table, dict):
                raise LaunchError(source, "[run]", "a table", table)
            for key, value in table.items():
                if key not in _RUN_KEYS:
                    raise LaunchError(
                        source,
                        "[run]",
                        "one of the keys " + ", ".join(_RUN_KEYS),
                        key,
                        found_text=f"unknown key {key!r}",
                    )
                run[key] = value
        elif section == "nodes":
            if not isinstance(table, dict):
                raise LaunchError(source, "[nodes]", "a table of node tables", table)
            for name, node in table.items():
                if name not in _NODE_OPTIONS:
                    raise LaunchError(
                        source,
                        "[nodes]",
                        "one of " + ", ".join(_NODE_OPTIONS),
                        name,
                        found_text=f"unknown node {name!r}",
                    )
                nodes[name] = _node(source, name, node)
        else:
            raise LaunchError(
                source,
                "",
                "the sections [run] and [nodes.*]",
                section,
                found_text=f"unknown section {section!r}",
            )
    scenario = run.get("scenario")
    if scenario is not None:
        if not isinstance(scenario, str) or not scenario:
            raise LaunchError(source, "[run] scenario", "a scenario name or path", scenario)
        base = Path(source).parent
        if ("/" in scenario or scenario.endswith(".toml")) and source != "<string>":
            scenario = str(base / scenario) if not Path(scenario).is_absolute() else scenario
    seed = run.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise LaunchError(source, "[run] seed", "an integer >= 0", seed)
    timeouts: dict[str, float] = {}
    for key in ("timeout_s", "ready_timeout_s", "grace_s"):
        if key in run:
            value = _number(source, f"[run] {key}", run[key])
            if value <= 0:
                raise LaunchError(source, f"[run] {key}", "a number > 0", run[key])
            timeouts[key] = value
    return Launch(
        scenario=scenario,
        seed=seed,
        timeout_s=timeouts.get("timeout_s"),
        ready_timeout_s=timeouts.get("ready_timeout_s", 30.0),
        grace_s=timeouts.get("grace_s", 5.0),
        nodes=nodes,
    )


def load_launch(path: str | os.PathLike[str]) -> Launch:
    """Read and parse a launch file.

    Args:
        path: The file.

    Returns:
        The launch settings.

    Raises:
        LaunchError: The file is missing or malformed.
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise LaunchError(source, "", "an existing file", None, found_text="no such file") from None
    except UnicodeDecodeError:
        raise LaunchError(source, "", "UTF-8 text", None, found_text="binary data") from None
    return parse_launch(text, source)
