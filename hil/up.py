"""``hil up``: the three adapters as separate OS processes joined over Zenoh.

`run_up` starts ``hil node dji-bridge``, ``virtual-camera`` and ``jetson-runner`` as
child processes (``sys.executable -m hil.cli node ...``), each a Zenoh peer listening
on its own loopback port and connecting to the others and to the launcher's own
session (multicast scouting off). It waits until every node's liveliness token is
visible (`hil.bus.ZenohTransport.wait_for_nodes`); the bridge itself starts the
world's clock only once it sees the camera and the runner. The run ends at the
bridge's touchdown report (``/hil/touchdown``), at the scenario's timeout (the bridge
reports that too) or at the wall-clock limit. Then every node gets SIGTERM, and
SIGKILL after a grace period; each runs in its own process group (session), and the
stop is in a ``finally``, so Ctrl-C or SIGTERM of ``hil up`` leaves no orphan.

The summary has the fields and ``--json`` keys of ``hil land``; the digest is the
runner's, over the outputs it published, in order. Live runs are real time: the
digest differs from run to run (lockstep is the deterministic mode).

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

import argparse
import contextlib
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

from hil.errors import HilError, SourceError
from hil.tomlfile import parse_toml

__all__ = [
    "NODE_NAMES",
    "Launch",
    "LaunchError",
    "NodeLaunch",
    "UpError",
    "cmd_up",
    "load_launch",
    "parse_launch",
    "run_up",
    "transport_lost",
]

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
_TOUCHDOWN_TOPIC = "/hil/touchdown"
_TOUCHDOWN_TYPE = "std_msgs/msg/String"
_LAUNCHER_NODE = "hil_up"


class LaunchError(SourceError):
    """A launch file that is not what ``hil up`` expects."""

    kind = "launch file"


class UpError(HilError):
    """A node failed to start, died, or never became ready."""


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


# --- processes -----------------------------------------------------------------------


@dataclass
class _Child:
    name: str
    proc: subprocess.Popen[bytes]
    stderr_path: Path
    report_path: Path

    def stderr_tail(self) -> str:
        try:
            lines = self.stderr_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        lines = [line for line in lines if line.strip()]
        return lines[-1] if lines else ""


def _signal_group(proc: subprocess.Popen[bytes], sig: int) -> None:
    """Send ``sig`` to a child's process group (it leads its own session)."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, sig)


def _stop_children(children: list[_Child], grace_s: float) -> None:
    """SIGTERM every child's group, wait up to ``grace_s``, then SIGKILL what is left."""
    for child in children:
        if child.proc.poll() is None:
            _signal_group(child.proc, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for child in children:
        with contextlib.suppress(subprocess.TimeoutExpired):
            child.proc.wait(max(0.0, deadline - time.monotonic()))
    for child in children:
        # Kill the whole group, also if the leader has exited and left children behind.
        _signal_group(child.proc, signal.SIGKILL)
        if child.proc.poll() is None:
            child.proc.wait()


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Turn SIGTERM into KeyboardInterrupt in the main thread, so ``finally`` runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _read_report(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def transport_lost(runner: dict[str, Any], camera: dict[str, Any]) -> int:
    """Camera frames the transport lost: the runner's gaps less those never rendered.

    The virtual camera numbers a frame after the state it renders, so a state it
    superseded while drawing is a gap at the runner by design; its report counts them
    (``frames_skipped``). The rest of the runner's gaps were lost on the way.

    Args:
        runner: The Jetson runner's report (``frames_lost``: its sequence gaps).
        camera: The virtual camera's report.

    Returns:
        The frames lost in transport (0 when the reports are missing).
    """
    gaps = int(runner.get("frames_lost", 0))
    return max(0, gaps - int(camera.get("frames_skipped", 0)))


def run_up(
    launch: Launch,
    *,
    lockstep: bool = False,
    nodes: tuple[str, ...] | None = None,
    work_dir: Path | None = None,
    python: str = sys.executable,
    record: Path | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Run one landing with the three nodes as processes, live or in lockstep.

    Args:
        launch: Settings; ``launch.scenario`` must be set.
        lockstep: Drive the nodes with the lockstep clock (`hil.bus.clock`): the run
            follows ``hil land`` step for step and has its digest. The wall-clock
            limit then applies only when ``launch.timeout_s`` is set; a tick that is
            not acknowledged within ``launch.ready_timeout_s`` fails the run.
        nodes: The nodes to start (default all of `NODE_NAMES`; fewer only to test
            what a missing node does).
        work_dir: Where the nodes' reports and stderr logs go (default: a temporary
            folder, removed afterwards).
        python: The interpreter that runs the nodes.
        record: Record every topic the nodes publish to this MCAP file
            (`hil.bus.record.LiveRecorder` on the launcher's session).

    Returns:
        The `hil.results.LandingResult` and extra fields (device, transport latency,
        lost frames, the nodes' reports).

    Raises:
        UpError: A node failed to start, died or did not become ready.
        ScenarioError: The scenario does not load.
    """
    from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
    from hil.bus.clock import ACK_TOPIC, ACK_TYPE, CLOCK_TOPIC, CLOCK_TYPE, AckBoard
    from hil.bus.transport import Sample
    from hil.msgs import decode
    from hil.results import LandingResult
    from hil.sim.scenario import load_scenario

    if launch.scenario is None:
        raise UpError("hil up: no scenario: give --scenario or [run] scenario in the launch file")
    scenario = load_scenario(launch.scenario)
    seed = scenario.seed if launch.seed is None else launch.seed
    timeout_s = launch.timeout_s if launch.timeout_s is not None else scenario.timeout_s + 30.0
    started = tuple(NODE_NAMES) if nodes is None else nodes
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="hil-up-") as tmp:
            return run_up(
                launch,
                lockstep=lockstep,
                nodes=nodes,
                work_dir=Path(tmp),
                python=python,
                record=record,
            )

    listen = {
        name: launch.nodes.get(name, NodeLaunch()).listen
        or (f"tcp/127.0.0.1:{free_loopback_port()}",)
        for name in NODE_NAMES
    }
    touchdown: list[dict[str, Any]] = []
    touched = threading.Event()

    def on_touchdown(sample: Sample) -> None:
        try:
            touchdown.append(json.loads(decode(sample.data, _TOUCHDOWN_TYPE).data))
        except ValueError:
            return
        touched.set()

    launcher: ZenohTransport | None = None
    for _ in range(5):
        port = free_loopback_port()
        connect = [ep for eps in listen.values() for ep in eps]
        try:
            launcher = ZenohTransport(
                ZenohConfig.loopback(port, connect=connect), node=_LAUNCHER_NODE
            )
            break
        except SessionError:
            continue
    if launcher is None:
        raise UpError("hil up: could not open a Zenoh session on a free loopback port")
    launcher_ep = f"tcp/127.0.0.1:{port}"
    recorder = None
    if record is not None:
        from hil.bus.record import LiveRecorder

        recorder = LiveRecorder(record, launcher, metadata={"launcher": "hil up"})
        recorder.start()
    children: list[_Child] = []
    wall0 = time.monotonic()
    board = AckBoard()
    end: dict[str, Any] = {}
    ticks = 0
    try:
        launcher.subscribe(_TOUCHDOWN_TOPIC, _TOUCHDOWN_TYPE, on_touchdown)
        if lockstep:
            launcher.subscribe(
                ACK_TOPIC, ACK_TYPE, lambda sample: board.on_sample_data(sample.data)
            )
            clock_pub = launcher.publisher(CLOCK_TOPIC, CLOCK_TYPE)
        for name, cli_name in NODE_NAMES.items():
            if name not in started:
                continue
            node = launch.nodes.get(name, NodeLaunch())
            others = [ep for other, eps in listen.items() if other != name for ep in eps]
            cmd = [python, "-m", "hil.cli", "node", cli_name, "--scenario", scenario.source]
            cmd += ["--seed", str(seed), "--report", str(work_dir / f"{name}.json")]
            for ep in listen[name]:
                cmd += ["--listen", ep]
            for ep in [*others, launcher_ep, *node.connect]:
                cmd += ["--connect", ep]
            if name == "dji_bridge":
                cmd += ["--wait-for", "virtual_camera,jetson_runner"]
                cmd += ["--ready-timeout", repr(launch.ready_timeout_s)]
            if lockstep:
                cmd += ["--lockstep"]
            cmd += list(node.options)
            stderr_path = work_dir / f"{name}.stderr"
            with stderr_path.open("wb") as err:
                proc = subprocess.Popen(
                    cmd,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=err,
                    start_new_session=True,
                )
            children.append(_Child(name, proc, stderr_path, work_dir / f"{name}.json"))
        _wait_ready(launcher, children, launch.ready_timeout_s)
        if lockstep:
            limit = None if launch.timeout_s is None else wall0 + launch.timeout_s
            end, ticks = _lockstep(
                launcher, board, clock_pub, children, launch.ready_timeout_s, limit
            )
        else:
            deadline = wall0 + timeout_s
            while not touched.wait(0.2):
                _check_alive(children)
                if time.monotonic() >= deadline:
                    break
    finally:
        _stop_children(children, launch.grace_s)
        if recorder is not None:
            recorder.close()
        launcher.close()
    wall_s = time.monotonic() - wall0
    for child in children:
        if child.proc.returncode not in (0, -signal.SIGTERM):
            raise UpError(
                f"hil up: node {child.name} exited with {child.proc.returncode}: "
                f"{child.stderr_tail() or 'no message'}"
            )
    reports = {child.name: _read_report(child.report_path) for child in children}
    bridge = reports.get("dji_bridge") or (touchdown[0] if touchdown else {})
    runner = reports.get("jetson_runner", {})
    if lockstep:
        touchdown[:] = [end]
    landed = bool(touchdown and touchdown[0].get("landed")) or bool(bridge.get("landed"))
    td = touchdown[0] if touchdown else bridge

    def num(value: object) -> float:
        return float(value) if isinstance(value, int | float) else math.nan

    result = LandingResult(
        scenario=scenario.name,
        seed=seed,
        policy=str(runner.get("policy", "baseline")),
        geometry=str(runner.get("geometry", "linear")),
        landed=landed,
        inside_target=landed and bool(td.get("inside_target")),
        on_platform=landed and bool(td.get("on_platform")),
        deviation_m=num(td.get("deviation_m")) if landed else math.nan,
        dx_m=num(td.get("dx_m")) if landed else math.nan,
        dy_m=num(td.get("dy_m")) if landed else math.nan,
        time_s=num(td.get("time_s", bridge.get("time_s"))),
        frames_processed=int(runner.get("frames_processed", 0)),
        target_lost_frames=int(runner.get("target_lost_frames", 0)),
        bbox_rejected=int(runner.get("bbox_rejected", 0)),
        final_phase="LANDED" if lockstep and landed else str(runner.get("final_phase", "UNKNOWN")),
        digest=str(runner.get("digest", "")),
        wall_s=wall_s,
    )
    camera = reports.get("virtual_camera", {})
    extras: dict[str, Any] = {
        "mode": "lockstep" if lockstep else "live",
        "device": runner.get("device", "cpu"),
        "device_note": runner.get("device_note", ""),
        "frames_lost": transport_lost(runner, camera),
        "frames_not_rendered": int(camera.get("frames_skipped", 0)),
        "transport": runner.get("transport", {}),
        "frame_to_command": runner.get("frame_to_command", {}),
        "nodes": reports,
    }
    if lockstep:
        extras["ticks"] = ticks
    return result, extras


def _lockstep(
    launcher: Any,
    board: Any,
    clock_pub: Any,
    children: list[_Child],
    step_timeout_s: float,
    deadline: float | None,
) -> tuple[dict[str, Any], int]:
    """Drive a lockstep run (`hil.bus.clock`) to the bridge's ``end`` ack.

    Returns:
        The touchdown report and the number of ticks published.

    Raises:
        UpError: A node is not ready within ``step_timeout_s``, a tick is not
            acknowledged within it, the wall-clock ``deadline`` passes, or a node dies.
    """
    from hil.bus.clock import (
        CLOCK_TOPIC,
        clock_message,
        missing_subscribers,
        tick_time_ns,
    )

    wanted = set(NODE_NAMES)
    ready_by = time.monotonic() + step_timeout_s
    while True:
        _check_alive(children)
        absent = wanted - board.nodes("ready")
        subs = missing_subscribers(launcher, (CLOCK_TOPIC,), 0.2) if not absent else {}
        if not absent and not subs:
            break
        if time.monotonic() >= ready_by:
            lacking = sorted(absent or subs.get(CLOCK_TOPIC, set()))
            raise UpError(
                f"hil up --lockstep: not ready after {step_timeout_s:g} s, "
                f"the clock did not start: no ready ack from {', '.join(lacking)}"
            )
        board.wait(lambda: wanted <= board.nodes("ready"), 0.2)
    k = 0
    while True:
        t_k = tick_time_ns(k)
        clock_pub.publish(clock_message(t_k), time.time_ns())

        def done(k: int = k) -> bool:
            if board.find("dji_bridge", ("end",), k) is not None:
                return True
            applied = board.find("dji_bridge", ("applied",), k)
            return applied is not None and board.find("jetson_runner", ("step",), k) is not None

        stall_by = time.monotonic() + step_timeout_s
        while not board.wait(done, 0.2):
            _check_alive(children)
            now = time.monotonic()
            if now >= stall_by or (deadline is not None and now >= deadline):
                why = "no ack" if now >= stall_by else "wall-clock limit"
                raise UpError(
                    f"hil up --lockstep: stalled at tick {k} (t = {t_k / 1e9:.3f} s, {why}): "
                    f"waiting for {_owed(board, k)}"
                )
        end = board.find("dji_bridge", ("end",), k)
        if end is not None:
            return dict(end.report), k + 1
        board.forget_before(k)
        k += 1


def _owed(board: Any, k: int) -> str:
    """Which node's ack tick ``k`` still waits for."""
    advanced = board.find("dji_bridge", ("advanced",), k)
    if advanced is None:
        return "dji_bridge (advance the world)"
    n = advanced.frame
    if board.find_frame("virtual_camera", "frame", n) is None:
        return f"virtual_camera (frame {n})"
    if board.find("jetson_runner", ("step",), k) is None:
        return f"jetson_runner (step on frame {n})"
    return f"dji_bridge (apply the commands of frame {n})"


def _check_alive(children: list[_Child]) -> None:
    for child in children:
        code = child.proc.poll()
        if code is not None:
            raise UpError(
                f"hil up: node {child.name} exited early with {code}: "
                f"{child.stderr_tail() or 'no message'}"
            )


def _wait_ready(launcher: Any, children: list[_Child], timeout_s: float) -> None:
    """Wait until every node's liveliness token is visible, or fail naming the missing."""
    deadline = time.monotonic() + timeout_s
    wanted = {child.name for child in children}
    while True:
        _check_alive(children)
        seen: set[str] = launcher.alive_nodes(timeout_s=0.5)
        if wanted <= seen:
            return
        if time.monotonic() >= deadline:
            missing = ", ".join(sorted(wanted - seen))
            raise UpError(f"hil up: nodes not ready after {timeout_s:g} s: {missing}")
        time.sleep(0.05)


# --- command -------------------------------------------------------------------------


def _summary(result: Any, extras: dict[str, Any]) -> str:
    r = result
    if not r.landed:
        verdict = f"did not land within {r.time_s:.1f} s (timeout), final phase {r.final_phase}"
    else:
        where = (
            "inside the target"
            if r.inside_target
            else ("on the platform, outside the target" if r.on_platform else "off the platform")
        )
        verdict = f"landed {where}: {100 * r.deviation_m:.1f} cm from the platform centre"
    transport = extras.get("transport") or {}
    p50, p99 = transport.get("p50_ms"), transport.get("p99_ms")
    latency = "n/a" if p50 is None else f"p50 {p50:.2f} ms, p99 {p99:.2f} ms"
    lines = [
        f"hil up: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}",
        "  nodes    dji_bridge, virtual_camera, jetson_runner over Zenoh "
        f"(runner device {extras.get('device', 'cpu')})",
        f"  result   {verdict}",
        f"  time     {r.time_s:.2f} s simulated in {r.wall_s:.2f} s wall "
        f"({extras.get('mode', 'live')})",
        f"  frames   {r.frames_processed} processed at 8 FPS, "
        f"{r.target_lost_frames} with the target lost, "
        f"{extras.get('frames_lost', 0)} lost in transport, "
        f"{extras.get('frames_not_rendered', 0)} not rendered by the camera",
        f"  transport {latency}",
        f"  digest   {r.digest}",
        f"  verdict  {'PASS' if r.inside_target else 'FAIL'}",
    ]
    return "\n".join(lines)


def cmd_up(args: argparse.Namespace) -> int:
    """Run ``hil up`` from parsed options.

    Args:
        args: ``launch``, ``scenario``, ``seed``, ``timeout``, ``json``, ``lockstep``.

    Returns:
        0 when the aircraft landed inside the target, 1 otherwise.

    Raises:
        UpError: A node failed, or ``--lockstep`` was asked for.
        LaunchError: The launch file is malformed.
    """
    from dataclasses import replace

    launch = load_launch(args.launch) if args.launch else Launch()
    if args.scenario is not None:
        launch = replace(launch, scenario=args.scenario)
    if args.seed is not None:
        launch = replace(launch, seed=args.seed)
    if args.timeout is not None:
        launch = replace(launch, timeout_s=args.timeout)
    if launch.scenario is None:
        raise UpError("hil up: no scenario: give --scenario or [run] scenario in the launch file")
    record = getattr(args, "record", None)
    with _sigterm_as_interrupt():
        result, extras = run_up(
            launch, lockstep=bool(args.lockstep), record=None if record is None else Path(record)
        )
    if args.json:
        out = result.to_json()
        out.update({k: v for k, v in extras.items() if k != "nodes"})
        print(json.dumps(out, sort_keys=True))
    else:
        print(_summary(result, extras))
    return 0 if result.inside_target else 1
