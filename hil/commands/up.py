"""Run the three nodes as processes over Zenoh and land.

Each node of the catalog is started as a process of its own, with the launch
file's settings and the command line's over them. The summary has the fields and
JSON keys of hil land, with the nodes' device, transport latency and lost frames.
"""

from __future__ import annotations

import argparse
import contextlib
import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.argtypes import in_bound
from hil.commands.options import (
    add_detector_argument,
    add_device_argument,
    add_json_argument,
    add_quiet_argument,
    add_zenoh_config_argument,
)
from hil.live import add_foxglove_arguments, check_foxglove_options
from hil.node_specs import launch_names
from hil.tomltable import SEED

if TYPE_CHECKING:
    from hil.results import LandingResult
    from hil.up.launch import Launch

__all__ = ["add_arguments", "json_fields", "passed", "run"]


def _launch_timeout(text: str) -> float:
    """``--timeout``: the launch file's ``[run] timeout_s`` range."""
    from hil.up.launch import LAUNCH_BOUNDS  # at parse time: hil.up is heavy to import

    seconds: float = in_bound(LAUNCH_BOUNDS["[run] timeout_s"])(text)
    return seconds


def _join_timeout(text: str) -> float:
    """``--join-timeout``: the launch file's ``[run] join_timeout_s`` range."""
    from hil.up.launch import LAUNCH_BOUNDS

    seconds: float = in_bound(LAUNCH_BOUNDS["[run] join_timeout_s"])(text)
    return seconds


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil up``'s options."""
    parser.add_argument("launch", nargs="?", help="LAUNCH.toml (optional)")
    parser.add_argument("--scenario", help="built-in name or path (overrides the launch file)")
    parser.add_argument(
        "--seed", type=in_bound(SEED), help="overrides the scenario's and launch file's seed"
    )
    parser.add_argument("--timeout", type=_launch_timeout, metavar="S", help="wall-clock limit, s")
    add_json_argument(parser)
    add_foxglove_arguments(parser)
    add_quiet_argument(parser)
    parser.add_argument("--record", metavar="PATH.mcap", help="record every topic of the run")
    # None: the launch file's, else the catalog's default (hil.defaults).
    add_detector_argument(parser, default=None)
    add_device_argument(parser)
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="advance on the lockstep clock (hil.bus.clock): the digest of hil land",
    )
    add_zenoh_config_argument(parser)
    parser.add_argument(
        "--secure",
        metavar="DIR",
        help="mutual TLS on every link with the certificates of hil certs DIR",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="also join this endpoint, e.g. an existing router (tcp/localhost:7447)",
    )
    parser.add_argument(
        "--external",
        action="append",
        default=[],
        metavar="NODE",
        help="don't start NODE (e.g. jetson-runner; repeatable or a comma list): wait for "
        "yours to join (docs/external.md)",
    )
    parser.add_argument(
        "--ros1",
        action="store_true",
        help="present the aircraft as the DJI dji_sdk ROS 1 wrapper (roscore, the ros1-bridge); "
        "with --external jetson-runner your ROS controller flies it (docs/ros1.md)",
    )
    parser.add_argument(
        "--join-timeout",
        type=_join_timeout,
        metavar="S",
        help="how long an external node may take to join (30)",
    )
    parser.add_argument(
        "--join-file",
        metavar="PATH.json",
        help="write the external nodes' identity and endpoints here (default: printed)",
    )


def _summary(result: LandingResult, extras: dict[str, Any]) -> str:
    r = result
    transport = extras.get("transport") or {}
    p50, p99 = transport.get("p50_ms"), transport.get("p99_ms")
    latency = "n/a" if p50 is None else f"p50 {p50:.2f} ms, p99 {p99:.2f} ms"
    lines = [
        f"hil up: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}"
        f", detector {r.detector}",
        f"  nodes    {', '.join(launch_names())} over Zenoh "
        f"(runner device {extras.get('device', 'cpu')}, "
        f"detector on {extras.get('detector_device', 'cpu')})",
        f"  links    {_links(extras.get('links') or {})}",
        f"  result   {r.outcome()}",
        f"  time     {r.time_s:.2f} s simulated in {r.wall_s:.2f} s wall "
        f"({extras.get('mode', 'live')})",
        f"  frames   {r.frames_processed} processed at 8 FPS, "
        f"{r.target_lost_frames} with the target lost, "
        f"{extras.get('frames_lost', 0)} lost in transport, "
        f"{extras.get('frames_not_rendered', 0)} not rendered by the camera",
        f"  transport {latency}",
        f"  digest   {r.digest}",
        f"  verdict  {'PASS' if passed(r, extras) else 'FAIL'}",
    ]
    from hil.up.supervisor import stall_span

    for stall in extras.get("stalls") or ():
        lines.insert(-1, f"  stall    {stall['node']} ({stall['topic']}) {stall_span(stall)}")
    if (extras.get("launcher_lag") or {}).get("blind"):  # the launcher itself fell behind
        from hil.up.hearing import lag_line

        lines.insert(-1, f"  lag      {lag_line(extras['launcher_lag'])}")
    for fault in extras.get("faults") or ():
        from hil.up.faults import Fault

        lines.insert(-1, f"  fault    {Fault(**fault).describe()}")
    hover = extras.get("hover") or {}
    if extras.get("faults") and hover.get("still_since_s") is not None:
        lines.insert(
            -1,
            f"  hover    still from {hover['still_since_s']:.2f} s (stream time) to the end, "
            f"at {hover.get('final_altitude_m') or 0.0:.2f} m",
        )
    lines.insert(-1, f"  commands {_commands(extras)}")
    if "recording" in extras:
        lines.insert(-1, f"  recorded {_recorded(extras['recording'])}")
    if extras.get("external"):
        by = extras.get("commanded_by") or "nobody"
        lines[1] += f"; external: {', '.join(extras['external'])}"
        lines.insert(-1, f"  flown by {by}")
    for foreign in extras.get("foreign_publishers") or ():
        lines.insert(-1, f"  foreign  {foreign.get('description')}")
    for denied in extras.get("denied_peers") or ():
        lines.insert(-1, f"  denied   {denied.get('description')}")
    camera = (extras.get("external") or {}).get("virtual_camera") or {}
    if "frames_taken" in camera:  # what the external camera gave hil's runner
        lines.insert(
            -1,
            f"  camera   {camera['frames_taken']} frames taken from virtual_camera (external), "
            f"{camera.get('frames_ignored', 0)} from other publishers ignored",
        )
    ignored = int(extras.get("touchdowns_ignored", 0)) + int(extras.get("states_ignored", 0))
    if ignored:
        lines.insert(
            -1, f"  bus      {ignored} state or touchdown messages from other publishers ignored"
        )
    intrusion = extras.get("intrusion")
    if intrusion:
        lines[2] = f"  result   stopped by an intrusion at {intrusion.get('at_s', 0.0):.2f} s"
        low, high = intrusion.get("hover_altitude_m") or (math.nan, math.nan)
        lines.insert(
            -1,
            f"  intrusion {intrusion.get('description')}; hovered "
            f"{intrusion.get('hover_s', 0.0):.1f} s at {low:.2f}-{high:.2f} m "
            f"(from {intrusion.get('altitude_m', math.nan):.2f} m)",
        )
        lines[-1] += f": intrusion: {intrusion.get('description')}"
    return "\n".join(lines)


def _commands(extras: dict[str, Any]) -> str:
    """``N accepted, M refused (reason n, ...)``: the bridge's gate, every nonzero reason."""
    rejected = {k: int(v) for k, v in (extras.get("commands_rejected") or {}).items() if v}
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items()))
    refused = f"{sum(rejected.values())} refused" + (f" ({reasons})" if reasons else "")
    return f"{int(extras.get('commands_accepted', 0))} accepted by the bridge, {refused}"


def _recorded(recording: dict[str, Any]) -> str:
    """``--record``'s line: what was written, and what the recording lost, said as lost.

    A live camera's frames drop on a recorder's link that cannot take them
    (`hil.node_specs.congestion`), so a recorder that falls behind loses frames
    rather than stalling the camera: they are counted here, never hidden.
    """
    missed = sum(int(v) for v in (recording.get("missed_at_end") or {}).values())
    return (
        f"{recording.get('messages', 0)} messages, {recording.get('frames_lost', 0)} camera "
        f"frames lost by the recording (dropped on its link; the camera went on), "
        f"{recording.get('lost', 0)} other messages lost, {missed} missed at the end"
    )


def _links(links: dict[str, Any]) -> str:
    """The summary's word on the links: TLS or not, and what else was joined."""
    if links.get("tls"):
        words = f"mutual TLS on every link (certificates of {links.get('certs')})"
    else:
        words = "TCP without TLS (no --secure)"
    joined = links.get("connect") or []
    return words + (f", joined {', '.join(joined)}" if joined else "")


def json_fields(result: LandingResult, extras: dict[str, Any]) -> dict[str, Any]:
    """``hil up --json``'s fields: the landing, the run's extras and the verdict with why."""
    from hil.up.faults import verdict_reasons

    out = result.to_json()
    out.update({k: v for k, v in extras.items() if k != "nodes"})
    reasons = verdict_reasons(result, extras)
    out.update(verdict="FAIL" if reasons else "PASS", reasons=reasons)
    return out


def passed(result: LandingResult, extras: dict[str, Any] | None = None) -> bool:
    """The verdict: inside the target, decided by the controller, no stall, fault or intrusion.

    A landing with 0 frames processed was not flown by the controller under test; a
    landing during which a node stalled (`hil.up.supervisor.StallWatch`), died, or
    whose recording could not be written (`hil.up.faults`) was not the loop under
    test either, whatever it gave. `hil.up.faults.verdict_reasons` says why.
    """
    from hil.up.faults import verdict_reasons

    return not verdict_reasons(result, extras)


def _check_runner(launch: Launch, source: str | None, detector_given: bool) -> None:
    """Load the runner's detector and policy here first, from the command line or the file.

    A bad spec (a plugin that does not import, a file that is not a policy) is then
    the one-line error before any node starts, not a child's early exit; one the
    launch file gave names the file and its key.

    Args:
        launch: The launch settings, the command line's over the file's.
        source: The launch file (None: none).
        detector_given: ``--detector`` was given (its error is the flag's own).
    """
    from hil.detect.registry import check_detector
    from hil.errors import HilError
    from hil.node_specs import node_spec
    from hil.policy.registry import load_policy
    from hil.up.errors import LaunchError
    from hil.up.launch import NodeLaunch

    runner = node_spec("jetson_runner")
    from_file = launch.nodes.get(runner.name, NodeLaunch()).values
    values = {option.key: option.default for option in runner.options}
    values.update(from_file)
    device = values.get("device")
    checks = {
        "detector": lambda spec: check_detector(spec, str(device or "auto")),
        "policy": load_policy,
    }
    for key, check in checks.items():
        try:
            check(str(values[key]))
        except HilError as exc:
            if source is None or key not in from_file or (key == "detector" and detector_given):
                raise
            what = f"a {key} that loads"
            where = f"[nodes.{runner.name}] {key}"
            raise LaunchError(source, where, what, None, found_text=str(exc)) from None


#: A node's own endpoint lists in a launch file.
_EPS = ("listen", "connect")


def _with_ros1(launch: Launch, args: argparse.Namespace) -> Launch:
    """``--ros1``: the ROS controller as the external runner (live or lockstep); ROS 1 installed."""
    from hil.errors import UsageError

    if not getattr(args, "ros1", False):
        return launch
    if "jetson_runner" not in launch.externals:
        raise UsageError("hil up: --ros1 needs --external jetson-runner (your ROS controller)")
    from hil.up.launch import NodeLaunch, with_node_values
    from hil.up.ros1 import check_ros1

    check_ros1()
    if not args.lockstep and "state_hz" not in launch.nodes.get("dji_bridge", NodeLaunch()).values:
        # The wrapper's 50 Hz package; its 100 Hz one is filled in between (the camera
        # renders each state: a faster state stream would be a faster camera). In
        # lockstep the states go with the 30 FPS frames: the packages at most 30 Hz.
        launch = with_node_values(launch, "dji_bridge", {"state_hz": 50})
    return replace(launch, ros1=True)


def _with_externals(launch: Launch, args: argparse.Namespace) -> Launch:
    """``--external``, ``--join-timeout``, ``--join-file`` over the launch file; live only."""
    from hil.errors import UsageError
    from hil.up.external import external_names
    from hil.up.launch import with_externals

    launch = with_externals(launch, external_names(getattr(args, "external", None) or ()))
    if getattr(args, "join_timeout", None) is not None:
        launch = replace(launch, join_timeout_s=args.join_timeout)
    if getattr(args, "join_file", None):
        launch = replace(launch, join_file=args.join_file)
    # The ROS 1 bridge takes the runner's part of the lockstep clock (hil_adapters.ros1_lockstep).
    if launch.externals and args.lockstep and not getattr(args, "ros1", False):
        raise UsageError(
            f"hil up: --lockstep: external node {', '.join(launch.externals)} cannot follow "
            "the lockstep clock; run it live"
        )
    if len(launch.externals) == len(launch_names()):
        raise UsageError("hil up: every node is external; hil up would start none")
    return launch


def _launch(args: argparse.Namespace) -> Launch:
    """The launch file with the command line over it, every part checked before any node."""
    from hil.up.launch import Launch, load_launch, with_runner_options

    launch = load_launch(args.launch) if args.launch else Launch()
    if args.scenario is not None:
        launch = replace(launch, scenario=args.scenario)
    if args.seed is not None:
        launch = replace(launch, seed=args.seed)
    if args.timeout is not None:
        launch = replace(launch, timeout_s=args.timeout)
    launch = with_runner_options(launch, detector=args.detector, device=args.device)
    launch = _with_ros1(_with_externals(launch, args), args)
    if "jetson_runner" not in launch.externals:
        _check_runner(launch, args.launch, args.detector is not None)
    from hil.bus.config import ZenohConfig, config_file_from_env, validate_endpoint

    zenoh_config = args.zenoh_config or config_file_from_env()
    if zenoh_config is not None:
        ZenohConfig(file=zenoh_config)  # a bad file is one line, before any node starts
        launch = replace(launch, zenoh_config=zenoh_config)
    if args.secure is not None:
        from hil.bus.certs import check_secure_dir
        from hil.node_specs import NODE_SPECS

        for spec in NODE_SPECS.values():  # every file of the run, before any node starts
            if spec.launched or spec.name == "hil_up":
                check_secure_dir(args.secure, spec.role)
        launch = replace(launch, secure=args.secure)
    connect = tuple(validate_endpoint(ep) for ep in args.connect or ())
    if connect:
        launch = replace(launch, connect=(*launch.connect, *connect))
    if launch.secure is not None:
        from hil.bus.config import check_no_plain_tcp

        given = {f"[nodes.{n}] {k}": getattr(v, k) for n, v in launch.nodes.items() for k in _EPS}
        check_no_plain_tcp({"connect": launch.connect, **given})
    _check_reachable(launch)
    return launch


def _check_reachable(launch: Launch) -> None:
    """Each endpoint to join answers, before any node starts (a few ms each, at most 3 s).

    A run that joins nothing it was told to join is a setup error, not a landing: the
    nodes would fly among themselves and pass, with the router's side never seeing it.

    Raises:
        UpError: Nothing Zenoh answers at one of them.
    """
    from hil.bus.certs import check_secure_dir
    from hil.bus.zenoh_transport import unreachable
    from hil.up.errors import UpError

    secure = None if launch.secure is None else check_secure_dir(launch.secure, "launcher")
    for endpoint in launch.connect:
        why = unreachable(endpoint, secure=secure, file=launch.zenoh_config)
        if why is not None:
            raise UpError(
                f"hil up: --connect {endpoint}: no Zenoh router or peer answers there ({why})"
            )


def run(args: argparse.Namespace) -> int:
    """Run ``hil up`` from parsed options.

    Args:
        args: The options of `add_arguments`.

    Returns:
        0 when the aircraft landed inside the target, 1 otherwise (a node that died
        or stalled, a recording that could not be written: `hil.up.faults`).

    Raises:
        UpError: A node failed, or no scenario was given.
        LaunchError: The launch file is malformed.
    """
    from hil import topics
    from hil.jsonout import dumps
    from hil.progress import progress
    from hil.sim.scenario import load_scenario, refuse_pipeline_knobs
    from hil.up.errors import UpError
    from hil.up.run import run_up
    from hil.up.supervisor import sigterm_as_interrupt

    check_foxglove_options(args, "hil up")
    launch = _launch(args)
    if launch.scenario is None:
        raise UpError("hil up: no scenario: give --scenario or [run] scenario in the launch file")
    scenario = load_scenario(launch.scenario)  # parsed once; a bad one is the one-line error
    if not args.lockstep:  # live, the latencies are the real ones (docs/decisions.md)
        refuse_pipeline_knobs(scenario, "live hil up")
    bar = progress(
        "landing", total=scenario.timeout_s, unit="s", quiet=args.quiet, fields=("phase",)
    )
    if args.foxglove is not None:
        from hil.live import endpoint

        endpoint(args.foxglove)  # a bad one is one line before any node starts
    with sigterm_as_interrupt(), bar, contextlib.ExitStack() as stack:
        live = None
        if args.foxglove is not None:
            from hil.live import live_view

            wait_s = float(args.foxglove_wait)
            live = stack.enter_context(
                live_view(args.foxglove, wait_s, "hil up", topics.TOPIC_TYPES)
            )
        result, extras = run_up(
            launch,
            lockstep=bool(args.lockstep),
            record=None if args.record is None else Path(args.record),
            on_progress=(lambda t, phase: bar.update(t, phase=phase)) if bar.enabled else None,
            live=live,
            scenario=scenario,
        )
    if args.json:
        print(dumps("hil-up", json_fields(result, extras)))
    else:
        print(_summary(result, extras))
    return 0 if passed(result, extras) else 1
