"""The launch file of ``hil up``: `Launch`, `NodeLaunch`, `parse_launch`, `load_launch`.

A launch file (TOML, every key optional)::

    [run]
    scenario = "linear"        # built-in name or path (relative to the launch file)
    seed = 1
    timeout_s = 120.0          # wall-clock limit (default: scenario timeout + 30 s)
    ready_timeout_s = 30.0     # how long the nodes may take to appear
    grace_s = 5.0              # SIGTERM to SIGKILL
    join_timeout_s = 30.0      # how long an external node may take to join

    [nodes.dji_bridge]         # also nodes.virtual_camera, nodes.jetson_runner
    listen = ["tcp/127.0.0.1:7447"]   # default: a free loopback port
    connect = []                      # extra endpoints (the nodes always join each other)
    state_hz = 30                     # bridge: state rate
    command_timeout_s = 0.5           # bridge: hover after this
    resend_hz = 10                    # bridge: resend of the last command (5-25, 0 off)
    stall_s = 0.5                     # any node: its heartbeat's longest silence (live runs)
    external = false                  # any node: not started; joined (hil up --external)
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

from hil.derived import derived
from hil.node_specs import LaunchOption, NodeSpec, launch_names, launched_nodes, node_spec
from hil.tomlfile import parse_toml, read_toml_bytes
from hil.tomltable import (
    SEED,
    BadValueError,
    Bound,
    Checker,
    boolean,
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
    "with_externals",
    "with_node_values",
    "with_runner_options",
]

#: The nodes ``hil up`` starts, by ROS 2 node name, with their ``hil node`` names
#: (`hil.node_specs.launch_names`, in start order).
NODE_NAMES: Mapping[str, str] = derived(launch_names)

#: The ranges of [run].
_RUN_BOUNDS: dict[str, Bound] = {
    "[run] seed": SEED,
    "[run] timeout_s": Bound(1.0, 3600.0, "s", "an hour of wall clock"),
    "[run] ready_timeout_s": Bound(1.0, 600.0, "s", ""),
    "[run] grace_s": Bound(0.1, 60.0, "s", ""),
    "[run] join_timeout_s": Bound(1.0, 600.0, "s", "an external node's join; default 30 s"),
}


def _stall_bound(spec: NodeSpec) -> Bound:
    return Bound(0.05, 60.0, "s", f"heartbeat silence; default {spec.stall_s:g} s")


def _launch_bounds() -> dict[str, Bound]:
    """[run]'s ranges, then each started node's options', then the stall limits."""
    nodes = launched_nodes()
    return {
        **_RUN_BOUNDS,
        **{
            f"[nodes.{spec.name}] {option.key}": option.bound
            for spec in nodes
            for option in spec.options
            if option.bound is not None
        },
        **{f"[nodes.{spec.name}] stall_s": _stall_bound(spec) for spec in nodes},
    }


#: The range of every number of a launch file, by the key its messages name; the
#: nodes' own options hold the same ranges (docs/nodes.md shows this table). The
#: nodes' rows are the catalog's (`hil.node_specs.LaunchOption.bound`).
LAUNCH_BOUNDS: Mapping[str, Bound] = derived(_launch_bounds)


@dataclass(frozen=True)
class NodeLaunch:
    """How one node is started.

    Attributes:
        listen: Its listen endpoints (empty: a free loopback port).
        connect: Extra endpoints to connect to.
        values: Its launch options (`hil.node_specs.LaunchOption`): key -> typed value,
            checked; the node's command line is built from them (`node_options`).
        stall_s: The node's stall limit (None: `hil.up.supervisor.STALL_LIMITS_S`).
        external: Not started by ``hil up``: the user starts it, and the run waits
            for it to join (`hil.up.external`).
    """

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    values: Mapping[str, object] = field(default_factory=dict)
    stall_s: float | None = None
    external: bool = False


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
        join_timeout_s: How long an external node may take to join (`hil.up.external`).
        join_file: Where to write the external nodes' join file (None: the run's
            work folder's ``join.json``).
        ros1: Start the ROS 1 ``dji_sdk`` bridge (``hil up --ros1``, `hil.up.ros1`).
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
    join_timeout_s: float = 30.0
    join_file: str | None = None
    ros1: bool = False

    @property
    def externals(self) -> tuple[str, ...]:
        """The nodes the user starts (``external = true``), in the catalog's start order."""
        return tuple(
            spec.name
            for spec in launched_nodes()
            if self.nodes.get(spec.name, NodeLaunch()).external
        )

    @property
    def stall_limits_s(self) -> dict[str, float]:
        """Each node's stall limit: its ``stall_s``, else the default."""
        from hil.up.supervisor import STALL_LIMITS_S

        limits = dict(STALL_LIMITS_S)
        for name, node in self.nodes.items():
            if node.stall_s is not None:
                limits[name] = node.stall_s
        return limits

    def node_options(self, name: str) -> list[str]:
        """Node ``name``'s launch options on its command line (the one place they cross).

        Its values over the catalog's defaults (`hil.node_specs.NodeSpec.argv`).
        """
        return node_spec(name).argv(self.nodes.get(name, NodeLaunch()).values)


def _endpoints(value: Any) -> tuple[str, ...]:
    from hil.bus.config import validate_endpoint
    from hil.bus.errors import EndpointError

    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise BadValueError("a list of endpoint strings")
    try:
        return tuple(validate_endpoint(v) for v in value)
    except EndpointError as exc:
        raise BadValueError("valid Zenoh endpoints", found_text=str(exc)) from None


def _unchecked(value: Any) -> Any:
    return value


#: The keys of [run], in the order the unknown-key message lists them, and their checks.
_RUN_FIELDS: dict[str, Checker[Any]] = {
    "scenario": text(nonempty=True, strip=False, expected="a scenario name or path"),
    "seed": _RUN_BOUNDS["[run] seed"].check,
    "timeout_s": _RUN_BOUNDS["[run] timeout_s"].check,
    "ready_timeout_s": _RUN_BOUNDS["[run] ready_timeout_s"].check,
    "grace_s": _RUN_BOUNDS["[run] grace_s"].check,
    "join_timeout_s": _RUN_BOUNDS["[run] join_timeout_s"].check,
}


def _option_check(option: LaunchOption) -> Checker[Any]:
    """A node option's check: its rule, its bound, or a string."""
    if option.rule is not None:
        return option.rule
    if option.bound is None:
        return text()
    return option.bound.check


def _node(source: str, nodes: dict[str, Any], spec: NodeSpec) -> NodeLaunch:
    where = f"nodes.{spec.name}"
    table = sub_table(source, nodes, spec.name, LaunchError, section=where)
    stall = _stall_bound(spec).check
    fields = {
        "listen": _endpoints,
        "connect": _endpoints,
        "stall_s": stall,
        "external": boolean,
    } | {option.key: _option_check(option) for option in spec.options}
    known = "one of the keys " + ", ".join(fields)
    values = read_table(
        source, where, table, fields, LaunchError, known=known, unknown_at=f"[{where}]"
    )
    options = {option.key for option in spec.options}
    return NodeLaunch(
        values.get("listen", ()),
        values.get("connect", ()),
        {key: value for key, value in values.items() if key in options},
        values.get("stall_s"),
        bool(values.get("external", False)),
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
    started = {spec.name: spec for spec in launched_nodes()}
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
                if name not in started:
                    raise LaunchError(
                        source,
                        "[nodes]",
                        "one of " + ", ".join(started),
                        name,
                        found_text=f"unknown node {name!r}",
                    )
                nodes[name] = _node(source, table, started[name])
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
        join_timeout_s=run.get("join_timeout_s", 30.0),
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


def with_node_values(launch: Launch, name: str, values: Mapping[str, object]) -> Launch:
    """The launch with node ``name``'s launch options ``values`` over its own.

    Args:
        launch: The launch settings.
        name: The node (ROS 2 node name).
        values: Launch key -> typed value; a None value leaves the launch file's.

    Returns:
        The launch settings (``launch`` itself when nothing changes).
    """
    given = {key: value for key, value in values.items() if value is not None}
    if not given:
        return launch
    from dataclasses import replace

    node = launch.nodes.get(name, NodeLaunch())
    nodes = {**launch.nodes, name: replace(node, values={**node.values, **given})}
    return replace(launch, nodes=nodes)


def with_runner_options(
    launch: Launch, *, detector: str | None = None, device: str | None = None
) -> Launch:
    """The launch with the command line's ``--detector`` / ``--device`` for the runner.

    They win over the launch file's.

    Args:
        launch: The launch settings.
        detector: A detector spec, or None to leave the launch file's.
        device: ``auto``, ``cpu`` or ``cuda``, or None.

    Returns:
        The launch settings.
    """
    return with_node_values(launch, "jetson_runner", {"detector": detector, "device": device})


def with_externals(launch: Launch, names: tuple[str, ...]) -> Launch:
    """The launch with nodes ``names`` (ROS 2 node names) external too (``--external``)."""
    if not names:
        return launch
    from dataclasses import replace

    nodes = dict(launch.nodes)
    for name in names:
        nodes[name] = replace(nodes.get(name, NodeLaunch()), external=True)
    return replace(launch, nodes=nodes)
