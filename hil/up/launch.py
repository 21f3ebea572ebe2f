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
    stall_s = 0.5                     # any node: its heartbeat's longest silence (live runs)
    # virtual_camera: jpeg_quality (0 raw, 1-100 JPEG), source ("render" | "log:PATH" |
    #   "video:PATH", paths as given, relative to the working directory), rate (playback)
    # jetson_runner: fps (8), policy ("baseline"), geometry ("linear" | "exact"),
    #   detector ("hsv" | a plugin "pkg.mod:factory" or entry-point name |
    #   "PATH.onnx", relative to the working directory),
    #   device ("auto" | "cpu" | "cuda": the detector's and the policy network's)

Every number has a range (`LAUNCH_BOUNDS`, shown in docs/nodes.md); an unknown
section or key, a value of the wrong type or out of its range, is a one-line error.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.tomlfile import parse_toml, read_toml_bytes
from hil.tomltable import (
    SEED,
    BadValueError,
    Bound,
    Checker,
    check_value,
    read_table,
    sub_table,
    text,
)
from hil.up.errors import LaunchError

__all__ = [
    "LAUNCH_BOUNDS",
    "NODE_NAMES",
    "Launch",
    "NodeLaunch",
    "load_launch",
    "parse_launch",
    "with_runner_options",
]

#: The nodes ``hil up`` starts, by ROS 2 node name, with their ``hil node`` names.
NODE_NAMES: dict[str, str] = {
    "dji_bridge": "dji-bridge",
    "virtual_camera": "virtual-camera",
    "jetson_runner": "jetson-runner",
}

#: The range of every number of a launch file, by the key its messages name; the
#: nodes' own options hold the same ranges (docs/nodes.md shows this table).
LAUNCH_BOUNDS: dict[str, Bound] = {
    "[run] seed": SEED,
    "[run] timeout_s": Bound(1.0, 3600.0, "s", "an hour of wall clock"),
    "[run] ready_timeout_s": Bound(1.0, 600.0, "s", ""),
    "[run] grace_s": Bound(0.1, 60.0, "s", ""),
    "[nodes.dji_bridge] state_hz": Bound(1, 1000, "Hz", "the bridge's --state-hz", integer=True),
    "[nodes.dji_bridge] command_timeout_s": Bound(0.0, 60.0, "s", "DJI's is 0.5 s"),
    "[nodes.dji_bridge] resend_hz": Bound(0.0, 25.0, "Hz", "0 off, else DJI's 5-25 Hz"),
    "[nodes.virtual_camera] jpeg_quality": Bound(0, 100, "", "0: raw frames", integer=True),
    "[nodes.virtual_camera] rate": Bound(0.0, 100.0, "x real time", "", lo_open=True),
    "[nodes.jetson_runner] fps": Bound(1, 1000, "Hz", "the runner's --fps", integer=True),
    **{
        f"[nodes.{node}] stall_s": Bound(0.05, 60.0, "s", "heartbeat silence; default 0.5 s")
        for node in NODE_NAMES
    },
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
        "detector": ("--detector", str),
        "device": ("--device", str),
    },
}


@dataclass(frozen=True)
class NodeLaunch:
    """How one node is started.

    Attributes:
        listen: Its listen endpoints (empty: a free loopback port).
        connect: Extra endpoints to connect to.
        options: Extra command-line options, in order.
        stall_s: The node's stall limit (None: `hil.up.supervisor.STALL_LIMITS_S`).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    options: tuple[str, ...] = ()
    stall_s: float | None = None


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
        zenoh_config: A Zenoh configuration file for every session of the run (the
            nodes' and the launcher's; `hil.bus.config.ZenohConfig.file`).
        connect: Endpoints every session of the run connects to as well (an
            existing router, e.g. rmw_zenoh's ``tcp/localhost:7447``).
        secure: A ``hil certs`` directory: every link is mutual TLS, no plain TCP.
    """

    scenario: str | None = None
    seed: int | None = None
    timeout_s: float | None = None
    ready_timeout_s: float = 30.0
    grace_s: float = 5.0
    nodes: Mapping[str, NodeLaunch] = field(default_factory=dict)
    zenoh_config: str | None = None
    connect: tuple[str, ...] = ()
    secure: str | None = None

    @property
    def stall_limits_s(self) -> dict[str, float]:
        """Each node's stall limit: its ``stall_s``, else the default."""
        from hil.up.supervisor import STALL_LIMITS_S

        limits = dict(STALL_LIMITS_S)
        for name, node in self.nodes.items():
            if node.stall_s is not None:
                limits[name] = node.stall_s
        return limits


def _endpoints(value: Any) -> tuple[str, ...]:
    from hil.bus.config import validate_endpoint
    from hil.bus.errors import EndpointError

    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise BadValueError("a list of endpoint strings")
    try:
        return tuple(validate_endpoint(v) for v in value)
    except EndpointError as exc:
        raise BadValueError("valid Zenoh endpoints", found_text=str(exc)) from None


def _resend(value: Any) -> float:
    # The bridge's rule: 0 turns the resend off, otherwise DJI's 5-25 Hz.
    hz: float = LAUNCH_BOUNDS["[nodes.dji_bridge] resend_hz"].check(value)
    if hz != 0 and hz < 5:
        raise BadValueError("0 (off) or a number in [5, 25] Hz")
    return hz


def _unchecked(value: Any) -> Any:
    return value


#: The keys of [run], in the order the unknown-key message lists them, and their checks.
_RUN_FIELDS: dict[str, Checker[Any]] = {
    "scenario": text(nonempty=True, strip=False, expected="a scenario name or path"),
    "seed": LAUNCH_BOUNDS["[run] seed"].check,
    "timeout_s": LAUNCH_BOUNDS["[run] timeout_s"].check,
    "ready_timeout_s": LAUNCH_BOUNDS["[run] ready_timeout_s"].check,
    "grace_s": LAUNCH_BOUNDS["[run] grace_s"].check,
}


def _option_check(node: str, key: str) -> Checker[Any]:
    """A node option's check: its bound, or a string."""
    if key == "resend_hz":
        return _resend
    bound = LAUNCH_BOUNDS.get(f"[nodes.{node}] {key}")
    if bound is None:
        return text()
    return bound.check


def _node(source: str, nodes: dict[str, Any], name: str) -> NodeLaunch:
    where = f"nodes.{name}"
    table = sub_table(source, nodes, name, LaunchError, section=where)
    allowed = _NODE_OPTIONS[name]
    stall = LAUNCH_BOUNDS[f"[nodes.{name}] stall_s"].check
    fields = {"listen": _endpoints, "connect": _endpoints, "stall_s": stall} | {
        key: _option_check(name, key) for key in allowed
    }
    known = "one of the keys " + ", ".join(fields)
    values = read_table(
        source, where, table, fields, LaunchError, known=known, unknown_at=f"[{where}]"
    )
    options: list[str] = []
    for key, value in values.items():
        if key in allowed:
            option, kind = allowed[key]
            shown = value if kind is str else str(int(value)) if kind is int else repr(value)
            options += [option, shown]
    return NodeLaunch(
        values.get("listen", ()), values.get("connect", ()), tuple(options), values.get("stall_s")
    )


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
    for section in doc:
        if section == "run":
            table = sub_table(source, doc, "run", LaunchError)
            known = "one of the keys " + ", ".join(_RUN_FIELDS)
            # Only the keys here: the values are checked once [nodes] is read too,
            # whose errors come first.
            fields = dict.fromkeys(_RUN_FIELDS, _unchecked)
            run = read_table(
                source, "run", table, fields, LaunchError, known=known, unknown_at="[run]"
            )
        elif section == "nodes":
            table = sub_table(source, doc, "nodes", LaunchError, expected="a table of node tables")
            for name in table:
                if name not in _NODE_OPTIONS:
                    raise LaunchError(
                        source,
                        "[nodes]",
                        "one of " + ", ".join(_NODE_OPTIONS),
                        name,
                        found_text=f"unknown node {name!r}",
                    )
                nodes[name] = _node(source, table, name)
        else:
            raise LaunchError(
                source,
                "",
                "the sections [run] and [nodes.*]",
                section,
                found_text=f"unknown section {section!r}",
            )
    run = {
        key: check_value(source, f"[run] {key}", run[key], checker, LaunchError)
        for key, checker in _RUN_FIELDS.items()
        if key in run
    }
    scenario = run.get("scenario")
    if scenario is not None:
        base = Path(source).parent
        if ("/" in scenario or scenario.endswith(".toml")) and source != "<string>":
            scenario = str(base / scenario) if not Path(scenario).is_absolute() else scenario
    return Launch(
        scenario=scenario,
        seed=run.get("seed"),
        timeout_s=run.get("timeout_s"),
        ready_timeout_s=run.get("ready_timeout_s", 30.0),
        grace_s=run.get("grace_s", 5.0),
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
        text = read_toml_bytes(path, LaunchError).decode("utf-8")
    except FileNotFoundError:
        raise LaunchError(source, "", "an existing file", None, found_text="no such file") from None
    except UnicodeDecodeError:
        raise LaunchError(source, "", "UTF-8 text", None, found_text="binary data") from None
    return parse_launch(text, source)


def with_runner_options(
    launch: Launch, *, detector: str | None = None, device: str | None = None
) -> Launch:
    """The launch with the command line's ``--detector`` / ``--device`` for the runner.

    They come after the launch file's own runner options, so they win (argparse
    keeps an option's last value).

    Args:
        launch: The launch settings.
        detector: A detector spec, or None to leave the launch file's.
        device: ``auto``, ``cpu`` or ``cuda``, or None.

    Returns:
        The launch settings.
    """
    extra = [
        *(("--detector", detector) if detector else ()),
        *(("--device", device) if device else ()),
    ]
    if not extra:
        return launch
    from dataclasses import replace

    runner = launch.nodes.get("jetson_runner", NodeLaunch())
    nodes = {**launch.nodes, "jetson_runner": replace(runner, options=(*runner.options, *extra))}
    return replace(launch, nodes=nodes)
