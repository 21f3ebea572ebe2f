"""`run_up`: one landing with the three adapters as processes joined over Zenoh.

`run_up` starts the catalog's nodes (`hil.node_specs.launched_nodes`: the bridge, the camera
and the runner) as child processes (``sys.executable -m hil.nodes ADAPTER NAME ...``, the
adapter by its import path), each a Zenoh peer listening on its own loopback port and
connecting to the others and to the launcher's own session (multicast scouting off). It
waits until every node's liveliness token is visible
(`hil.bus.ZenohTransport.wait_for_nodes`); the bridge itself starts the world's clock only
once it sees the camera and the runner. The run ends at the bridge's touchdown report
(``/hil/touchdown``), at the scenario's timeout (the bridge reports that too), at the
wall-clock limit, or after a fault (`hil.up.faults`: a node that died or stalled, once the
hover it calls for has had time to show; a recording that cannot be written, at once). Then
every node gets SIGTERM, and SIGKILL after a grace period; each runs in its own process
group (session), and the stop is in a ``finally``: Ctrl-C or SIGTERM leaves no orphan.

The result has the fields of ``hil land``; the digest is the runner's, over the
outputs it published, in order (with ``--ros1``, the ROS bridge's, over the commands
it forwarded for the ROS controller). Live runs are real time: the digest differs from
run to run (lockstep is the deterministic mode).
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil import topics
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.node_specs import NodeSpec, consumers_of, launched_nodes, node_spec, peer_key_options
from hil.sim.pipeline_timing import LoopSchedule
from hil.up.errors import UpError
from hil.up.external import SessionWatch, join_document, judge, wait_joined, write_join
from hil.up.faults import Fault, FaultLog, hold_s
from hil.up.follow import follow_progress, forward_live
from hil.up.launch import Launch, NodeLaunch
from hil.up.lockstep import drive_lockstep
from hil.up.ros1 import start_bridge
from hil.up.supervisor import (
    Child,
    Stall,
    StallWatch,
    Touchdown,
    check_alive,
    read_report,
    stop_children,
    wait_ready,
    watch_nodes,
)

if TYPE_CHECKING:
    from hil.sim.scenario import Scenario

__all__ = ["collect", "node_command", "run_up", "spawn", "supervise", "transport_lost"]


_TOUCHDOWN_TOPIC = topics.TOUCHDOWN
_TOUCHDOWN_TYPE = "std_msgs/msg/String"
_LAUNCHER_NODE = "hil_up"
#: How long ``hil up --record`` waits, after the nodes stop, for samples on their way.
RECORD_DRAIN_S = 2.0
#: The bridge's report of the hover (`hil_adapters.flight_account.HoverWatch`).
_HOVER_KEYS = ("hover_timeout_since_s", "still_since_s", "final_altitude_m", "final_speed_mps")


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


@dataclass
class _Run:
    """One `run_up` between its steps: what `_open_run` sets up and the steps share.

    Attributes:
        launch: The settings.
        scenario: The scenario, parsed once (`hil.sim.scenario.Scenario`).
        seed: The run's seed.
        lockstep: Whether the launcher drives the lockstep clock.
        started: The nodes to start (ROS 2 node names).
        work_dir: Where the reports and stderr logs go.
        python: The interpreter of the nodes.
        keys: Per node (and the launcher), the key its publisher GIDs follow from.
        listen: Per node, its listen endpoints.
        launcher: The launcher's own Zenoh session.
        launcher_ep: Its endpoint, which every node connects to.
        board: The lockstep acks received (`hil.bus.clock.AckBoard`).
        touchdown: The bridge's touchdown report.
        children: The nodes started so far.
        recorder: The ``--record`` recorder (None: none).
        faults: The faults of a live run, once it is watched (`hil.up.faults.FaultLog`).
        joined: The external nodes' joins (`hil.up.external.wait_joined`).
        runner_sessions: The sessions announcing the runner at the end of the run.
        lag: A live run's `hil.up.supervisor.StallWatch.lag` (the launcher's blind spans).
    """

    launch: Launch
    scenario: Any
    seed: int
    lockstep: bool
    started: tuple[str, ...]
    work_dir: Path
    python: str
    keys: dict[str, bytes]
    listen: dict[str, tuple[str, ...]]
    launcher: Any
    launcher_ep: str
    board: Any
    touchdown: Touchdown
    children: list[Child] = field(default_factory=list)
    recorder: Any = None
    faults: FaultLog | None = None
    joined: dict[str, Any] = field(default_factory=dict)
    runner_sessions: list[str] = field(default_factory=list)
    lag: dict[str, Any] | None = None


def _open_launcher(
    launch: Launch,
    listen: dict[str, tuple[str, ...]],
    key: bytes,
    new_port: Callable[[], int],
    secure: Any,
) -> tuple[Any, str]:
    """The launcher's session, on a free loopback port, joined to every node's endpoint."""
    from hil.bus import SessionError, ZenohConfig, ZenohTransport
    from hil.bus.config import tls_endpoints

    scheme = "tls" if launch.secure is not None else "tcp"
    for _ in range(5):
        port = new_port()
        connect = [ep for eps in listen.values() for ep in eps]
        try:
            own = ZenohConfig.loopback(port, connect=[*connect, *launch.connect])
            if secure is not None:  # the launcher's links are mutual TLS too
                own = replace(own, listen=tls_endpoints(own.listen))
                own = replace(own, connect=tls_endpoints(own.connect), secure=secure)
                own = replace(own, adminspace=True)  # the peers' certificate roles
            own = replace(own, file=launch.zenoh_config)
            launcher = ZenohTransport(own, node=_LAUNCHER_NODE, gid_key=key)
            return launcher, f"{scheme}/127.0.0.1:{port}"
        except SessionError:
            continue
    raise UpError("hil up: could not open a Zenoh session on a free loopback port")


def _open_run(
    launch: Launch,
    scenario: Any,
    lockstep: bool,
    nodes: tuple[str, ...] | None,
    work_dir: Path,
    python: str,
) -> _Run:
    """Pick every node's endpoints and keys, and open the launcher's session."""
    from hil.bus import free_loopback_port
    from hil.bus.certs import check_secure_dir
    from hil.bus.clock import ACK_TOPIC, AckBoard
    from hil.bus.config import tls_endpoints
    from hil.bus.transport import derived_gid

    specs = launched_nodes()
    scheme = "tls" if launch.secure is not None else "tcp"
    handed_out: list[int] = []  # picked and not bound yet: the OS may pick one again

    def new_port() -> int:
        handed_out.append(free_loopback_port(handed_out))
        return handed_out[-1]

    listen = {
        spec.name: launch.nodes.get(spec.name, NodeLaunch()).listen
        or (f"{scheme}/127.0.0.1:{new_port()}",)
        for spec in specs
    }
    secure = None if launch.secure is None else check_secure_dir(launch.secure, "launcher")
    if secure is not None:
        listen = {name: tls_endpoints(eps) for name, eps in listen.items()}
    # Each node's publisher GIDs follow from a key only the launcher hands out, so
    # the bridge obeys only the runner, the runner trusts only the bridge's state,
    # and only the bridge's touchdown ends the wait.
    keyed = {*(spec.name for spec in specs), *peer_key_options()}
    keys = {name: secrets.token_bytes(16) for name in keyed}
    launcher, launcher_ep = _open_launcher(launch, listen, keys[_LAUNCHER_NODE], new_port, secure)
    ackers = [spec.name for spec in specs if spec.in_lockstep]
    return _Run(
        launch=launch,
        scenario=scenario,
        seed=scenario.seed if launch.seed is None else launch.seed,
        lockstep=lockstep,
        started=tuple(n for n in nodes or listen if n not in launch.externals),
        work_dir=work_dir,
        python=python,
        keys=keys,
        listen=listen,
        launcher=launcher,
        launcher_ep=launcher_ep,
        board=AckBoard({name: derived_gid(keys[name], ACK_TOPIC) for name in ackers}),
        touchdown=Touchdown(derived_gid(keys["dji_bridge"], _TOUCHDOWN_TOPIC)),
    )


def node_command(run: _Run, spec: NodeSpec) -> list[str]:
    """The command line of one node: its adapter, the run's settings, its own options."""
    name, launch = spec.name, run.launch
    node = launch.nodes.get(name, NodeLaunch())
    others = [ep for other, eps in run.listen.items() if other != name for ep in eps]
    cmd = spec.start_command(run.python)
    cmd += ["--scenario", run.scenario.source, "--exit-with", str(os.getpid())]
    cmd += ["--seed", str(run.seed), "--report", str(run.work_dir / f"{name}.json")]
    cmd += ["--gid-key", run.keys[name].hex()]
    for ep in run.listen[name]:
        cmd += ["--listen", ep]
    for ep in [*others, run.launcher_ep, *launch.connect, *node.connect]:
        cmd += ["--connect", ep]
    if launch.zenoh_config is not None:
        cmd += ["--zenoh-config", launch.zenoh_config]
    if launch.secure is not None:
        cmd += ["--secure", launch.secure]
    for peer in spec.trusts:
        cmd += [str(node_spec(peer).peer_key_option), run.keys[peer].hex()]
    if spec.waits_for_consumers:
        cmd += ["--wait-for", ",".join(consumers_of(name))]
        # The user's nodes join after hil's own are up: the clock waits for both.
        wait_s = launch.ready_timeout_s + (launch.join_timeout_s if launch.externals else 0.0)
        cmd += ["--ready-timeout", repr(wait_s)]
    if run.lockstep and spec.in_lockstep:
        cmd += ["--lockstep"]
    return cmd + launch.node_options(name)


def _join(run: _Run) -> Path:
    """Write the join file of the external nodes (`hil.up.external`); return its path."""
    path = Path(run.launch.join_file or run.work_dir / "join.json")
    settings = {"scenario": run.scenario.source, "seed": run.seed, "secure": run.launch.secure}
    doc = join_document(run.launch.externals, run.keys, run.listen, run.launcher_ep, settings)
    write_join(path, doc)
    return path


def spawn(run: _Run) -> Any:
    """Listen for the touchdown (and the acks), then start every node in its session.

    Returns:
        The clock's publisher of a lockstep run, else None.
    """
    from hil.bus.clock import ACK_TOPIC, ACK_TYPE, CLOCK_TOPIC, CLOCK_TYPE

    run.launcher.subscribe(_TOUCHDOWN_TOPIC, _TOUCHDOWN_TYPE, run.touchdown.on_sample)
    clock_pub = None
    if run.lockstep:
        board = run.board
        run.launcher.subscribe(
            ACK_TOPIC,
            ACK_TYPE,
            lambda sample: board.on_sample(
                sample.data, None if sample.attachment is None else sample.attachment.gid
            ),
        )
        clock_pub = run.launcher.publisher(CLOCK_TOPIC, CLOCK_TYPE)
    if run.launch.externals:
        names = ", ".join(run.launch.externals)
        print(f"hil up: external {names}: join with {(join := _join(run))}", file=sys.stderr)
        if run.launch.ros1:  # the ROS 1 dji_sdk bridge joins as the runner (hil.up.ros1)
            run.children.append(start_bridge(run.work_dir, join, os.getpid(), run.lockstep))
    for spec in launched_nodes():
        if spec.name not in run.started:
            continue
        stderr_path = run.work_dir / f"{spec.name}.stderr"
        with stderr_path.open("wb") as err:
            proc = subprocess.Popen(
                node_command(run, spec),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=err,
                start_new_session=True,
            )
        run.children.append(Child(spec.name, proc, stderr_path, run.work_dir / f"{spec.name}.json"))
    return clock_pub


def supervise(
    run: _Run,
    clock_pub: Any,
    wall0: float,
    on_progress: Callable[[float, str], None] | None,
    live: Any,
) -> tuple[list[Stall], int]:
    """Wait for the nodes, then follow the run to its end: lockstep, or live and watched.

    Returns:
        The stalls (live runs) and the ticks published (lockstep runs).
    """
    launch, launcher = run.launch, run.launcher
    # A live run is watched from before its nodes are ready: they fly as soon as they
    # are, and a silence (or the launcher's own lag) before a later start went unseen.
    watch = None if run.lockstep else _watch(run)
    try:
        wait_ready(launcher, run.children, launch.ready_timeout_s)
        if launch.externals:  # the user's nodes join once hil's own are up
            check = lambda: check_alive(run.children)  # noqa: E731
            where = Path(launch.join_file or run.work_dir / "join.json")
            run.joined = wait_joined(
                launcher, launch.externals, launch.join_timeout_s, check, where
            )
        if on_progress is not None:
            follow_progress(launcher, run.keys, on_progress)
        if live is not None:
            forward_live(launcher, live, run.scenario.start_time_ns)
    except BaseException:  # no flight: the watch's own session (its heartbeat) closes
        if watch is not None:
            watch.finish()
        raise
    if run.lockstep:
        limit = None if launch.timeout_s is None else wall0 + launch.timeout_s
        run.faults = FaultLog(0.0)  # a fault stops the clock: the run ends at once
        step_s, kids = launch.ready_timeout_s, run.children
        sched = LoopSchedule(run.scenario.pipeline, run.seed, run.scenario.timeout_ns)
        args = (launcher, run.board, clock_pub, kids, step_s, limit, run.faults, run.recorder)
        _, ticks = drive_lockstep(*args, sched)
        return [], ticks
    timeout_s = launch.timeout_s if launch.timeout_s is not None else run.scenario.timeout_s + 30.0
    deadline = wall0 + timeout_s
    assert watch is not None
    runners = SessionWatch(launcher, "jetson_runner")  # who announced it, during the run
    faults = run.faults = FaultLog(hold_s(launch), t0=watch.t0)
    faults.denied(run.joined)  # an external node whose certificate is of another role
    try:
        while not run.touchdown.event.wait(0.1):
            faults.look(run.children, watch, run.recorder)
            # After a fault the others fly on for a while: the bridge's hover is seen.
            if faults.due(watch.silent()) or time.monotonic() >= deadline:
                break
    finally:  # The watch ends with the run, before the liveliness query below: the
        # nodes fall quiet once the run is over (the runner stops deciding after the
        # touchdown), and a silence past the end is no stall (nor one "never heard again").
        stalls, run.lag = watch.finish(), watch.lag()
    run.runner_sessions = runners.sessions()
    return stalls, 0


def _watch(run: _Run) -> StallWatch:
    """The stall watch of a live run: every node's heartbeat and the launcher's own."""
    names = (*run.started, *run.launch.externals)
    return watch_nodes(run.launcher, run.launcher_ep, run.launch.stall_limits_s, names, run.keys)


def _start_recorder(run: _Run, record: Path | None) -> Any:
    """``--record``: a `hil.bus.record.LiveRecorder` on the launcher's session, or None."""
    if record is None:
        return None
    from hil.bus.record import LiveRecorder
    from hil.log.bag_writer import STREAM_STAMPS

    meta = {"launcher": "hil up", "stamp_clock": STREAM_STAMPS}
    recorder = LiveRecorder(record, run.launcher, metadata=meta)
    recorder.start()
    run.recorder = recorder
    return recorder


def _close_recording(run: _Run, recorder: Any, stalls: list[Stall]) -> dict[str, Any]:
    """Write what the run's reports add to the log, and close it: its ``recording``."""
    from hil.bus.record_summary import camera_frames_lost, missed_at_end

    work_dir, launch = run.work_dir, run.launch
    # The nodes have stopped: what is on its way is written first.
    recorder.drain(RECORD_DRAIN_S)
    # What the bus refused goes into the log beside what it carried.
    gate = read_report(work_dir / "dji_bridge.json")
    runner_report = read_report(work_dir / "jetson_runner.json")
    recorder.add_metadata(
        "hil_bus",
        {
            "commands_rejected": json.dumps(gate.get("commands_rejected", {})),
            "commands_accepted": str(gate.get("commands_accepted", "")),
            "intrusion": json.dumps(gate.get("intrusion")),
            "states_ignored": str(runner_report.get("states_ignored", "")),
            "touchdowns_ignored": str(run.touchdown.forged),
        },
    )
    # Which detector ran, and on what: the stage timings name the stages only.
    keys = ("detector", "detector_device", "detector_device_note")
    recorder.add_metadata("hil_detector", {key: str(runner_report.get(key, "")) for key in keys})
    # A stalled node is marked in the log, beside the traffic it left out.
    recorder.add_metadata(
        "hil_supervision",
        {
            "stalls": json.dumps([stall.to_json() for stall in stalls]),
            "stall_limits_s": json.dumps(launch.stall_limits_s),
            "launcher_lag": json.dumps(run.lag),
        },
    )
    # What never came is counted against what each publisher says it sent.
    sent = [
        entry
        for spec in launched_nodes()
        for entry in read_report(work_dir / f"{spec.name}.json").get("published", [])
        if isinstance(entry, dict)
    ]
    so_far = recorder.summary()
    missed = missed_at_end(so_far, [*sent, *run.launcher.sent()])
    camera = read_report(work_dir / "virtual_camera.json").get("published", [])
    recording = {"messages": so_far.messages, "lost": so_far.lost, "missed_at_end": missed}
    recording["frames_lost"] = camera_frames_lost(so_far, camera)  # dropped, not a stall
    recorder.add_metadata(
        "hil_recording", {key: json.dumps(value) for key, value in recording.items()}
    )
    recorder.close()
    if recorder.error is not None:  # the run's verdict says so (`collect`)
        recording.update(error=recorder.error, dropped=recorder.dropped)
    return recording


def collect(
    run: _Run, wall_s: float, ticks: int, stalls: list[Stall], recording: dict[str, Any] | None
) -> tuple[Any, dict[str, Any]]:
    """The landing from the nodes' reports, once they have stopped, with the run's faults.

    A node that died (or exited with anything but 0 or SIGTERM) and a recording that
    could not be written are ``faults`` (`hil.up.faults.Fault`): the verdict fails
    naming them (`hil.up.faults.verdict_reasons`).
    """
    from hil.results import LandingResult
    from hil.results.bridge_report import touchdown_fields

    log = run.faults if run.faults is not None else FaultLog(0.0)
    error = None if recording is None else recording.get("error")
    if error and not any(f.kind == "recording" for f in log.faults):
        log.faults.append(Fault("recording", "hil_up", None, str(error)))
    faults = log.at_stop(run.children, (0, -signal.SIGTERM))
    reports = {child.name: read_report(child.report_path) for child in run.children}
    # The verdict is the bridge's own report of the world it flew, never a message.
    # An external bridge writes no report here: its touchdown report is its account.
    bridge = reports.get("dji_bridge") or (run.touchdown.reports or [{}])[-1]
    runner = reports.get("jetson_runner", {})
    if "jetson_runner" in run.launch.externals:  # the user's: its own detector and policy
        runner = dict.fromkeys(("policy", "geometry", "detector"), "external")
        if "ros1_bridge" in reports:  # the commands it forwarded for the ROS controller
            ros1 = reports["ros1_bridge"]
            runner.update(
                digest=ros1.get("digest", ""), frames_processed=ros1.get("lockstep_steps", 0)
            )
    touchdown = touchdown_fields(bridge)
    landed = touchdown["landed"]
    result = LandingResult(
        scenario=run.scenario.name,
        seed=run.seed,
        policy=str(runner.get("policy", DEFAULT_POLICY)),
        geometry=str(runner.get("geometry", DEFAULT_GEOMETRY)),
        **touchdown,
        frames_processed=int(runner.get("frames_processed", 0)),
        target_lost_frames=int(runner.get("target_lost_frames", 0)),
        bbox_rejected=int(runner.get("bbox_rejected", 0)),
        final_phase="LANDED"
        if run.lockstep and landed
        else str(runner.get("final_phase", "UNKNOWN")),
        digest=str(runner.get("digest", "")),
        wall_s=wall_s,
        detector=str(runner.get("detector", DEFAULT_DETECTOR)),
    )
    camera = reports.get("virtual_camera", {})
    extras: dict[str, Any] = {
        "mode": "lockstep" if run.lockstep else "live",
        "device": runner.get("device", "cpu"),
        "device_note": runner.get("device_note", ""),
        "detector_device": runner.get("detector_device", "cpu"),
        "detector_device_note": runner.get("detector_device_note", ""),
        "frames_lost": transport_lost(runner, camera),
        "frames_not_rendered": int(camera.get("frames_skipped", 0)),
        "transport": runner.get("transport", {}),
        "frame_to_command": runner.get("frame_to_command", {}),
        "nodes": reports,
        **({"ros1": reports["ros1_bridge"]} if "ros1_bridge" in reports else {}),
    }
    extras["touchdowns_ignored"] = run.touchdown.forged
    extras["commands_accepted"] = int(bridge.get("commands_accepted", 0))
    extras["commands_rejected"] = bridge.get("commands_rejected", {})
    # A second source under the runner's GID: the bridge hovered; the run fails.
    extras["intrusion"] = bridge.get("intrusion")
    ext, own = run.launch.externals, reports.get("jetson_runner")  # own: the camera's frames
    extras.update(judge(ext, run.joined, bridge, run.keys, run.runner_sessions, own))
    extras["states_ignored"] = int(runner.get("states_ignored", 0))
    extras["frames_ignored"] = int(runner.get("frames_ignored", 0))
    extras["acks_forged"] = run.board.forged
    extras["stalls"] = [stall.to_json() for stall in stalls]
    if run.lag is not None:  # live: when the launcher itself fell behind (hil.up.hearing)
        extras["launcher_lag"] = run.lag
    # What the links were: the run's own word that TLS was on (docs/json.md).
    secure, connect = run.launch.secure, list(run.launch.connect)
    extras["links"] = {"tls": secure is not None, "certs": secure, "connect": connect}
    extras["faults"] = [fault.to_json() for fault in faults]
    # The bridge's own account of the hover a fault calls for (its report's keys).
    extras["hover"] = {key: bridge.get(key) for key in _HOVER_KEYS}
    if recording is not None:
        extras["recording"] = recording
    if run.lockstep:
        extras["ticks"] = ticks
    return result, extras


def run_up(
    launch: Launch,
    *,
    lockstep: bool = False,
    nodes: tuple[str, ...] | None = None,
    work_dir: Path | None = None,
    python: str = sys.executable,
    record: Path | None = None,
    on_progress: Callable[[float, str], None] | None = None,
    live: Any = None,
    scenario: Scenario | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Run one landing with the nodes as processes, live or in lockstep.

    Three steps: `spawn` the nodes, `supervise` the run to its end, `collect` the
    nodes' reports into the landing.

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
        on_progress: Called with the simulated time (s) of each state the bridge
            publishes and the phase of the runner's last command (for a progress
            bar); the launcher only listens, so the run is the same without it.
        live: A `hil.record.MessageSink` (the Foxglove live view, `hil.live`) that
            gets every sample of the recording's topics as the launcher receives it,
            stamped as `hil land` stamps them (the scenario's start time plus the
            sample's header stamp, `hil.up.follow.forward_live`).
        scenario: ``launch.scenario`` already loaded (the launcher parses it once).

    Returns:
        The `hil.results.LandingResult` and extra fields (device, transport latency, lost
        frames, the nodes' reports).

    Raises:
        UpError: A node failed to start, died or did not become ready.
        ScenarioError: The scenario does not load, or a live run sets ``[pipeline]`` knobs.
    """
    from hil.sim.scenario import load_scenario, refuse_pipeline_knobs

    if launch.scenario is None:
        raise UpError("hil up: no scenario: give --scenario or [run] scenario in the launch file")
    scenario = load_scenario(launch.scenario) if scenario is None else scenario
    if not lockstep:  # live, the latencies are the real ones (docs/decisions.md)
        refuse_pipeline_knobs(scenario, "live hil up")
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="hil-up-") as tmp:
            again: dict[str, Any] = {"record": record, "on_progress": on_progress, "live": live}
            args = {"lockstep": lockstep, "nodes": nodes, "python": python, **again}
            return run_up(launch, work_dir=Path(tmp), scenario=scenario, **args)
    run = _open_run(launch, scenario, lockstep, nodes, work_dir, python)
    recorder = _start_recorder(run, record)
    stalls: list[Stall] = []
    recording: dict[str, Any] | None = None
    ticks = 0
    wall0 = time.monotonic()
    try:
        clock_pub = spawn(run)
        stalls, ticks = supervise(run, clock_pub, wall0, on_progress, live)
    finally:
        stop_children(run.children, launch.grace_s)
        # The log and the JSON count the same forgeries: none after the nodes stopped.
        run.touchdown.close()
        if recorder is not None:
            recording = _close_recording(run, recorder, stalls)
        run.launcher.close()
    return collect(run, time.monotonic() - wall0, ticks, stalls, recording)
