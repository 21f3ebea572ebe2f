"""`run_up`: one landing with the three adapters as processes joined over Zenoh.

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

The result has the fields of ``hil land``; the digest is the runner's, over the
outputs it published, in order. Live runs are real time: the digest differs from
run to run (lockstep is the deterministic mode).
"""

from __future__ import annotations

import json
import math
import os
import secrets
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from hil.nodes import PEER_KEY_OPTIONS
from hil.up.errors import UpError
from hil.up.launch import NODE_NAMES, Launch, NodeLaunch
from hil.up.lockstep import drive_lockstep
from hil.up.supervisor import (
    HEARTBEATS,
    Child,
    Stall,
    StallWatch,
    check_alive,
    read_report,
    stop_children,
    wait_ready,
)

__all__ = ["run_up", "transport_lost"]


def _forward(launcher: Any, live: Any) -> None:
    """Hand every sample of the recording's topics to ``live`` as it arrives.

    No node publishes the box overlay (a recording draws it): it is drawn here from
    each detection, labelled with the phase of the runner's last command.
    """
    from hil import topics
    from hil.core.controller import Phase
    from hil.msgs.cdr import decode, encode, stamp_ns
    from hil.record import box_annotation

    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    phase = [""]

    def forward(topic: str, typename: str) -> Callable[[Any], None]:
        def on_sample(sample: Any) -> None:
            now = time.time_ns()  # receive time on the real-time clock, as hil record
            sent = sample.attachment.timestamp_ns if sample.attachment is not None else now
            sent = sent if sent >= 0 else now
            live.write_message(topic, typename, sample.data, now, sent)
            if topic == topics.FLIGHT_CONTROL:
                try:
                    phase[0] = Phase(int(decode(sample.data, typename).phase)).name
                except ValueError:
                    phase[0] = ""
            elif topic == topics.DETECTION:
                det = decode(sample.data, typename)
                box = box_annotation(stamp_ns(det.header), det, phase[0])
                live.write_message(
                    topics.IMAGE_ANNOTATIONS, box_type, encode(box, box_type), now, sent
                )

        return on_sample

    for topic, typename in topics.TOPIC_TYPES.items():
        if topic != topics.IMAGE_ANNOTATIONS:
            launcher.subscribe(topic, typename, forward(topic, typename))


def _follow(
    launcher: Any, keys: dict[str, bytes], on_progress: Callable[[float, str], None]
) -> None:
    """Subscribe to the bridge's states and the runner's commands, for a progress bar.

    Only the owners' publishers count (as for every node): a peer's samples could
    otherwise move the bar.
    """
    from hil import topics
    from hil.bus.transport import derived_gid
    from hil.core.controller import Phase
    from hil.msgs.cdr import decode, stamp_ns

    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    command_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    bridge = derived_gid(keys["dji_bridge"], topics.UAV_STATE)
    runner = derived_gid(keys["jetson_runner"], topics.FLIGHT_CONTROL)
    phase = [""]

    def owned(sample: Any, gid: bytes) -> bool:
        return sample.attachment is not None and sample.attachment.gid == gid

    def on_command(sample: Any) -> None:
        if owned(sample, runner):
            value = int(decode(sample.data, command_type).phase)
            try:
                phase[0] = Phase(value).name
            except ValueError:  # a phase this release does not know: its number
                phase[0] = str(value)

    def on_state(sample: Any) -> None:
        if owned(sample, bridge):
            on_progress(stamp_ns(decode(sample.data, state_type).header) / 1e9, phase[0])

    launcher.subscribe(topics.FLIGHT_CONTROL, command_type, on_command)
    launcher.subscribe(topics.UAV_STATE, state_type, on_state)


_TOUCHDOWN_TOPIC = "/hil/touchdown"
_TOUCHDOWN_TYPE = "std_msgs/msg/String"
_LAUNCHER_NODE = "hil_up"
#: How long ``hil up --record`` waits, after the nodes stop, for samples on their way.
RECORD_DRAIN_S = 2.0


def _beat(watch: StallWatch, node: str, gid: bytes) -> Callable[[Any], None]:
    """A subscriber callback that records a heartbeat of ``node`` from its publisher only.

    Any peer can publish on the heartbeat topics; a sample from another publisher
    must not keep a stalled node looking alive.
    """

    def on_sample(sample: Any) -> None:
        if sample.attachment is not None and sample.attachment.gid == gid:
            watch.beat(node)

    return on_sample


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
    on_progress: Callable[[float, str], None] | None = None,
    live: Any = None,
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
        on_progress: Called with the simulated time (s) of each state the bridge
            publishes and the phase of the runner's last command (for a progress
            bar); the launcher only listens, so the run is the same without it.
        live: A `hil.record.MessageSink` (the Foxglove live view, `hil.live`) that
            gets every sample of the recording's topics as the launcher receives it,
            stamped with the real-time clock as `hil record` stamps them.

    Returns:
        The `hil.results.LandingResult` and extra fields (device, transport latency,
        lost frames, the nodes' reports).

    Raises:
        UpError: A node failed to start, died or did not become ready.
        ScenarioError: The scenario does not load.
    """
    from hil import topics
    from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
    from hil.bus.certs import check_secure_dir
    from hil.bus.clock import ACK_TOPIC, ACK_TYPE, CLOCK_TOPIC, CLOCK_TYPE, AckBoard
    from hil.bus.config import tls_endpoints
    from hil.bus.transport import Sample, derived_gid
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
                on_progress=on_progress,
                live=live,
            )

    scheme = "tls" if launch.secure is not None else "tcp"
    handed_out: list[int] = []  # picked and not bound yet: the OS may pick one again

    def new_port() -> int:
        handed_out.append(free_loopback_port(handed_out))
        return handed_out[-1]

    listen = {
        name: launch.nodes.get(name, NodeLaunch()).listen or (f"{scheme}/127.0.0.1:{new_port()}",)
        for name in NODE_NAMES
    }
    secure = None if launch.secure is None else check_secure_dir(launch.secure, "launcher")
    if secure is not None:
        listen = {name: tls_endpoints(eps) for name, eps in listen.items()}
    touchdown: list[dict[str, Any]] = []
    touched = threading.Event()
    # Each node's publisher GIDs follow from a key only the launcher hands out, so
    # the bridge obeys only the runner, the runner trusts only the bridge's state,
    # and only the bridge's touchdown ends the wait.
    keys = {name: secrets.token_bytes(16) for name in (*NODE_NAMES, _LAUNCHER_NODE)}
    # Whose messages each node takes (frames, state, commands, clock and acks).
    trusts = {
        "virtual_camera": ("dji_bridge", _LAUNCHER_NODE),
        "jetson_runner": ("virtual_camera", "dji_bridge", _LAUNCHER_NODE),
        "dji_bridge": ("jetson_runner", _LAUNCHER_NODE),
    }
    bridge_touchdown = derived_gid(keys["dji_bridge"], _TOUCHDOWN_TOPIC)
    forged: list[int] = []

    def on_touchdown(sample: Sample) -> None:
        if sample.attachment is None or sample.attachment.gid != bridge_touchdown:
            forged.append(1)
            return
        try:
            touchdown.append(json.loads(decode(sample.data, _TOUCHDOWN_TYPE).data))
        except ValueError:
            return
        touched.set()

    launcher: ZenohTransport | None = None
    for _ in range(5):
        port = new_port()
        connect = [ep for eps in listen.values() for ep in eps]
        try:
            own = ZenohConfig.loopback(port, connect=[*connect, *launch.connect])
            if secure is not None:  # the launcher's links are mutual TLS too
                own = replace(own, listen=tls_endpoints(own.listen))
                own = replace(own, connect=tls_endpoints(own.connect), secure=secure)
            own = replace(own, file=launch.zenoh_config)
            launcher = ZenohTransport(own, node=_LAUNCHER_NODE, gid_key=keys[_LAUNCHER_NODE])
            break
        except SessionError:
            continue
    if launcher is None:
        raise UpError("hil up: could not open a Zenoh session on a free loopback port")
    launcher_ep = f"{scheme}/127.0.0.1:{port}"
    recorder = None
    if record is not None:
        from hil.bus.record import LiveRecorder, missed_at_end

        recorder = LiveRecorder(record, launcher, metadata={"launcher": "hil up"})
        recorder.start()
    children: list[Child] = []
    stalls: list[Stall] = []
    recording: dict[str, Any] | None = None
    wall0 = time.monotonic()
    board = AckBoard({name: derived_gid(keys[name], ACK_TOPIC) for name in NODE_NAMES})
    ticks = 0
    try:
        launcher.subscribe(_TOUCHDOWN_TOPIC, _TOUCHDOWN_TYPE, on_touchdown)
        if lockstep:
            launcher.subscribe(
                ACK_TOPIC,
                ACK_TYPE,
                lambda sample: board.on_sample(
                    sample.data, None if sample.attachment is None else sample.attachment.gid
                ),
            )
            clock_pub = launcher.publisher(CLOCK_TOPIC, CLOCK_TYPE)
        for name, cli_name in NODE_NAMES.items():
            if name not in started:
                continue
            node = launch.nodes.get(name, NodeLaunch())
            others = [ep for other, eps in listen.items() if other != name for ep in eps]
            # -P: a hil/ folder in the working directory must not shadow the package.
            cmd = [python, "-P", "-m", "hil.cli", "node", cli_name, "--scenario", scenario.source]
            cmd += ["--exit-with", str(os.getpid())]
            cmd += ["--seed", str(seed), "--report", str(work_dir / f"{name}.json")]
            cmd += ["--gid-key", keys[name].hex()]
            for ep in listen[name]:
                cmd += ["--listen", ep]
            for ep in [*others, launcher_ep, *launch.connect, *node.connect]:
                cmd += ["--connect", ep]
            if launch.zenoh_config is not None:
                cmd += ["--zenoh-config", launch.zenoh_config]
            if launch.secure is not None:
                cmd += ["--secure", launch.secure]
            for peer in trusts[name]:
                cmd += [PEER_KEY_OPTIONS[peer][0], keys[peer].hex()]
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
            children.append(Child(name, proc, stderr_path, work_dir / f"{name}.json"))
        wait_ready(launcher, children, launch.ready_timeout_s)
        if on_progress is not None:
            _follow(launcher, keys, on_progress)
        if live is not None:
            _forward(launcher, live)
        if lockstep:
            limit = None if launch.timeout_s is None else wall0 + launch.timeout_s
            _, ticks = drive_lockstep(
                launcher, board, clock_pub, children, launch.ready_timeout_s, limit
            )
        else:
            deadline = wall0 + timeout_s
            watch = StallWatch(launch.stall_limits_s)
            for name, topic in HEARTBEATS.items():
                if name in started:
                    beat = _beat(watch, name, derived_gid(keys[name], topic))
                    launcher.subscribe(topic, topics.TOPIC_TYPES[topic], beat)
            while not touched.wait(0.1):
                check_alive(children)
                for stall in watch.check():
                    print(f"hil up: stall: {stall.describe()}", file=sys.stderr, flush=True)
                if time.monotonic() >= deadline:
                    break
            # After the touchdown the runner stops deciding: its silence is no stall.
            stalls = watch.finish()
    finally:
        stop_children(children, launch.grace_s)
        if recorder is not None:
            # The nodes have stopped: what is on its way is written first.
            recorder.drain(RECORD_DRAIN_S)
        ignored_touchdowns = len(forged)  # one count for the log and the JSON
        if recorder is not None:
            # What the bus refused goes into the log beside what it carried.
            gate = read_report(work_dir / "dji_bridge.json")
            runner_report = read_report(work_dir / "jetson_runner.json")
            recorder.add_metadata(
                "hil_bus",
                {
                    "commands_rejected": json.dumps(gate.get("commands_rejected", {})),
                    "commands_accepted": str(gate.get("commands_accepted", "")),
                    "states_ignored": str(runner_report.get("states_ignored", "")),
                    "touchdowns_ignored": str(ignored_touchdowns),
                },
            )
            # Which detector ran, and on what: the stage timings name the stages only.
            recorder.add_metadata(
                "hil_detector",
                {
                    key: str(runner_report.get(key, ""))
                    for key in ("detector", "detector_device", "detector_device_note")
                },
            )
            # A stalled node is marked in the log, beside the traffic it left out.
            recorder.add_metadata(
                "hil_supervision",
                {
                    "stalls": json.dumps([stall.to_json() for stall in stalls]),
                    "stall_limits_s": json.dumps(launch.stall_limits_s),
                },
            )
            # What never came is counted against what each publisher says it sent.
            sent = [
                entry
                for name in NODE_NAMES
                for entry in read_report(work_dir / f"{name}.json").get("published", [])
                if isinstance(entry, dict)
            ]
            so_far = recorder.summary()
            missed = missed_at_end(so_far, [*sent, *launcher.sent()])
            recording = {"messages": so_far.messages, "lost": so_far.lost, "missed_at_end": missed}
            recorder.add_metadata(
                "hil_recording", {key: json.dumps(value) for key, value in recording.items()}
            )
            recorder.close()
        launcher.close()
    wall_s = time.monotonic() - wall0
    for child in children:
        if child.proc.returncode not in (0, -signal.SIGTERM):
            raise UpError(
                f"hil up: node {child.name} exited with {child.proc.returncode}: "
                f"{child.stderr_tail() or 'no message'}"
            )
    reports = {child.name: read_report(child.report_path) for child in children}
    # The verdict is the bridge's own report of the world it flew, never a message.
    bridge = reports.get("dji_bridge", {})
    runner = reports.get("jetson_runner", {})
    td = bridge
    landed = bool(bridge.get("landed"))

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
        detector=str(runner.get("detector", "hsv")),
    )
    camera = reports.get("virtual_camera", {})
    extras: dict[str, Any] = {
        "mode": "lockstep" if lockstep else "live",
        "device": runner.get("device", "cpu"),
        "device_note": runner.get("device_note", ""),
        "detector_device": runner.get("detector_device", "cpu"),
        "detector_device_note": runner.get("detector_device_note", ""),
        "frames_lost": transport_lost(runner, camera),
        "frames_not_rendered": int(camera.get("frames_skipped", 0)),
        "transport": runner.get("transport", {}),
        "frame_to_command": runner.get("frame_to_command", {}),
        "nodes": reports,
    }
    extras["touchdowns_ignored"] = ignored_touchdowns
    extras["commands_rejected"] = bridge.get("commands_rejected", {})
    extras["states_ignored"] = int(runner.get("states_ignored", 0))
    extras["frames_ignored"] = int(runner.get("frames_ignored", 0))
    extras["acks_forged"] = board.forged
    extras["stalls"] = [stall.to_json() for stall in stalls]
    if recording is not None:
        extras["recording"] = recording
    if lockstep:
        extras["ticks"] = ticks
    return result, extras
