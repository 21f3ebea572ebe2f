"""The closed loop as three processes over Zenoh: end-to-end latency, lost frames, memory.

Usage: python tools/bench_loop.py [--duration 120] [--seed 1] [--record RUN.mcap [--force]]
       [--record-frames] [--jpeg-quality Q] [--slow-detect 60ms] [--stage-budget detect=50ms]
       [--json]

Starts ``hil node dji-bridge``, ``virtual-camera`` and ``jetson-runner`` as ``hil up``
does (`hil.up.run_up`: each a Zenoh peer on its own loopback port, connected to the
others and to this process's session, multicast scouting off, the bridge starting
its clock once it sees the other two), with the camera at 30 FPS 1280x720 (the
``mavic-air-live`` profile; raw bgr8 frames unless ``--jpeg-quality``), and runs the
loop for ``--duration`` seconds of wall clock from the moment all three are ready.
Meanwhile this process records the run with `hil.bus.record.LiveRecorder` (what
``hil up --record`` and ``hil budget --live`` use) and samples each node's memory.

**What keeps it flying for two minutes.** The built-in scenarios land in about 25 s,
after which the runner stops deciding. The bench writes its own scenario instead
(``bench-loop``): the linear scenario's kind of platform (east at 0.2 m/s) with the
aircraft starting 8 m behind it, the gimbal on the platform, at a height chosen from
``--duration`` so that the descent outlasts the run (``hil land`` descends this
scenario at about 2.3 s a metre: 47.9 m for 120 s, touchdown at 123.6 s; 6 m, at
least, for short runs: 25.4 s). The scenario's timeout is well past the duration.
The aircraft tracks the moving platform and descends for the whole run, the target
in view from the first frame: every decision is a real one (detection, geometry,
policy). If it touches down before ``--duration`` the run ends there and says so.
``--scenario`` runs another scenario instead.

Printed (``--json``: one object with the same figures):

* **end-to-end latency** p50 / p99 / max (nearest rank), per processed frame:
  capture (the camera's publication of the frame, the attachment's source
  timestamp) → command applied at the bridge. It is the frame's stage timings
  (``transport`` camera → runner, ``decode``, ``detect``, ``control``; their sum is
  what ``hil budget`` calls end to end) plus the flight command's delivery (its
  publication → its receipt here, on the bridge's host; the bridge applies a
  command on arrival). The wait in the runner's one-frame slot for its 125 ms tick
  (0-33 ms at 30 FPS) is not latency of the pipeline and is left out; the frame's
  age when its command arrives, wait included, is printed beside it.
* **lost in transport**: attachment sequence gaps per publisher — the camera's
  frames as the runner counted them, every other topic as this recorder counted
  them (a state the camera could not render in time shows as a gap too, by design).
* **peak RSS** of each node (``VmHWM`` from ``/proc/PID/status``, read before the
  stop, and the highest ``VmRSS`` sampled every 0.2 s).
* ``hil budget RUN.mcap`` on the recording (``--stage-budget`` passed on), and
  ``hil budget RUN.mcap --stage-budget detect=1us``: a stage over its budget, which
  must fail (exit 1) naming ``detect``. ``--slow-detect 60ms`` slows the runner's
  detector for real (a wrapper that adds a sleep to `hil.detect.hsv.HsvDetector.detect`
  before starting the runner; the adapter has no such hook itself), so that e.g.
  ``--stage-budget detect=50ms`` fails on a real slowdown.
* the machine's reference figure (`benchref.reference_figure`), measured in the same
  run after the nodes stopped.

Targets (issue 4): end-to-end p99 <= 15 ms, zero lost, runner RSS <= 300 MB, and the
``hil budget`` verdict passes. Exit 0 when all are met, 1 when one is missed, 2 for
bad options or a node that failed (one ``error:`` line).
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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
from hil.bus.certs import check_secure_dir
from hil.bus.record import LiveRecorder, RecordSummary
from hil.core.budget import latency_stats
from hil.errors import HilError, UsageError
from hil.log.reader import open_log
from hil.signals import stop_on_signals
from hil.up import NODE_NAMES

#: Acceptance targets (issue 4).
TARGET_E2E_P99_MS = 15.0
#: Secure mode may add at most this much to the end-to-end p99.
TARGET_TLS_EXTRA_P99_MS = 2.0
TARGET_LOST = 0
TARGET_RUNNER_RSS_MB = 300.0
#: The over-budget demonstration: no detector meets 1 us.
SLOWED_BUDGET = "detect=1us"
#: Seconds of descent per metre of start height (``hil land``, this scenario).
DESCENT_S_PER_M = 2.33
#: The aircraft starts this far behind the platform.
_BEHIND_M = 8.0
#: Who publishes what (docs/nodes.md), to name the publishers.
PUBLISHER_NODE: dict[str, str] = {
    topics.UAV_STATE: "dji_bridge",
    "/hil/touchdown": "dji_bridge",
    topics.CAMERA_INFO: "virtual_camera",
    topics.CAMERA_IMAGE: "virtual_camera",
    topics.CAMERA_IMAGE_RAW: "virtual_camera",
    topics.DETECTION: "jetson_runner",
    topics.TARGET_ESTIMATE: "jetson_runner",
    topics.FLIGHT_CONTROL: "jetson_runner",
    topics.GIMBAL_ROTATION: "jetson_runner",
    topics.STAGE_TIMING: "jetson_runner",
}
#: Runs the Jetson runner with a sleep added to every detection (``--slow-detect``).
SLOW_RUNNER = """\
import sys, time
from hil.detect.hsv import HsvDetector
delay_s = float(sys.argv[1])
detect = HsvDetector.detect
def slow_detect(self, image):
    time.sleep(delay_s)
    return detect(self, image)
HsvDetector.detect = slow_detect
from hil.nodes import load_adapter
sys.exit(load_adapter("jetson_runner").cli(sys.argv[2:], prog="hil node jetson-runner"))
"""


def bench_scenario(duration_s: float, folder: Path) -> tuple[Path, float]:
    """Write the ``bench-loop`` scenario for a run of ``duration_s``; return it and its height."""
    height = round(max(6.0, (duration_s - 13.0) / DESCENT_S_PER_M + 2.0), 1)
    # The gimbal starts on the platform, so the first frame already has the target.
    pitch = -round(math.degrees(math.atan2(height, _BEHIND_M)), 1)
    path = folder / "bench-loop.toml"
    path.write_text(
        f"""name = "bench-loop"
description = "tracking a platform driving east at 0.2 m/s, descending from {height:g} m"

[uav]
start_m = [-{_BEHIND_M:.1f}, 0.0, {height:.1f}]
yaw_deg = 0.0
speed_mps = 1.0
gimbal_pitch_deg = {pitch:.1f}

[platform]
motion = "linear"
speed_mps = 0.2
heading_deg = 0.0

[run]
seed = 0
timeout_s = {duration_s + 120.0:.1f}
""",
        encoding="utf-8",
    )
    return path, height


@dataclass
class Node:
    """One started node, with the memory figures sampled from it."""

    name: str
    proc: subprocess.Popen[bytes]
    stderr: Path
    report: Path
    rss_kb: int = 0
    hwm_kb: int = 0

    def sample(self) -> None:
        """Read VmRSS and VmHWM (kB) from /proc; keep the highest seen."""
        try:
            text = Path(f"/proc/{self.proc.pid}/status").read_text()
        except OSError:
            return
        for line in text.splitlines():
            key, _, value = line.partition(":")
            if key == "VmRSS":
                self.rss_kb = max(self.rss_kb, int(value.split()[0]))
            elif key == "VmHWM":
                self.hwm_kb = max(self.hwm_kb, int(value.split()[0]))

    @property
    def peak_mb(self) -> float:
        """The peak resident set, MB: VmHWM, or a higher sampled VmRSS."""
        return max(self.rss_kb, self.hwm_kb) / 1024.0

    def stderr_tail(self) -> str:
        """The last non-empty line the node wrote to stderr."""
        try:
            lines = [ln for ln in self.stderr.read_text(errors="replace").splitlines() if ln]
        except OSError:
            return ""
        return lines[-1] if lines else ""

    def read_report(self) -> dict[str, Any]:
        """The node's ``--report`` JSON ({} when it wrote none)."""
        try:
            data = json.loads(self.report.read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}


@dataclass
class Run:
    """What one loop run produced."""

    wall_s: float
    touchdown: dict[str, Any] | None
    nodes: dict[str, Node]
    reports: dict[str, dict[str, Any]]
    summary: RecordSummary
    stopped_by: str


def node_commands(
    scenario: str,
    seed: int,
    work: Path,
    listen: Mapping[str, str],
    launcher: str,
    args: argparse.Namespace,
) -> dict[str, list[str]]:
    """The three ``hil node`` command lines, as `hil.up.run_up` builds them."""
    commands: dict[str, list[str]] = {}
    for name, cli_name in NODE_NAMES.items():
        if name == "jetson_runner" and args.slow_detect_ns:
            cmd = [sys.executable, "-P", "-c", SLOW_RUNNER, repr(args.slow_detect_ns / 1e9)]
        else:
            cmd = [sys.executable, "-P", "-m", "hil.cli", "node", cli_name]
        cmd += ["--scenario", scenario, "--seed", str(seed), "--exit-with", str(os.getpid())]
        cmd += ["--report", str(work / f"{name}.json"), "--listen", listen[name]]
        for other, endpoint in listen.items():
            if other != name:
                cmd += ["--connect", endpoint]
        cmd += ["--connect", launcher]
        if args.secure_dir is not None:
            cmd += ["--secure", str(args.secure_dir)]
        if name == "dji_bridge":
            cmd += ["--wait-for", "virtual_camera,jetson_runner", "--ready-timeout", "30"]
        if name == "virtual_camera" and args.jpeg_quality is not None:
            cmd += ["--jpeg-quality", str(args.jpeg_quality)]
        commands[name] = cmd
    return commands


def run_loop(scenario: str, seed: int, record: Path, work: Path, args: argparse.Namespace) -> Run:
    """Start the nodes, run for ``args.duration`` s after they are ready, stop them.

    The nodes' reports and stderr go to ``work``.
    """
    from hil.msgs import decode

    scheme = "tls" if args.secure_dir is not None else "tcp"
    ports: list[int] = []
    for _ in NODE_NAMES:
        ports.append(free_loopback_port(ports))  # not bound yet: avoid handing one out twice
    listen = {name: f"{scheme}/127.0.0.1:{p}" for name, p in zip(NODE_NAMES, ports, strict=True)}
    launcher: ZenohTransport | None = None
    for _ in range(5):
        port = free_loopback_port(ports)
        try:
            config = ZenohConfig.loopback(port, connect=list(listen.values()))
            if args.secure_dir is not None:
                config = ZenohConfig.from_options(
                    listen=config.listen,
                    connect=config.connect,
                    secure=check_secure_dir(args.secure_dir, "launcher"),
                )
            launcher = ZenohTransport(config, node="bench_loop")
            break
        except SessionError:
            continue
    if launcher is None:
        raise HilError("bench_loop: could not open a Zenoh session on a free loopback port")
    recorded = [t for t in topics.TOPIC_TYPES if args.record_frames or t not in _IMAGE_TOPICS] + [
        "/hil/touchdown"
    ]
    recorder = LiveRecorder(
        record,
        launcher,
        topics=recorded,
        overwrite=args.force,
        metadata={"launcher": "tools/bench_loop.py", "scenario": scenario, "seed": str(seed)},
    )
    touchdown: list[dict[str, Any]] = []
    touched = threading.Event()

    def on_touchdown(sample: Any) -> None:
        with contextlib.suppress(ValueError):
            touchdown.append(json.loads(decode(sample.data, "std_msgs/msg/String").data))
            touched.set()

    nodes: dict[str, Node] = {}
    sampling = threading.Event()
    stopped_by = "duration"
    t_ready = time.monotonic()
    summary: RecordSummary | None = None
    try:
        recorder.start()
        launcher.subscribe("/hil/touchdown", "std_msgs/msg/String", on_touchdown)
        launcher_ep = f"{scheme}/127.0.0.1:{port}"
        for name, cmd in node_commands(scenario, seed, work, listen, launcher_ep, args).items():
            err = work / f"{name}.stderr"
            with err.open("wb") as fh:
                proc = subprocess.Popen(
                    cmd,
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=fh,
                    start_new_session=True,
                )
            nodes[name] = Node(name, proc, err, work / f"{name}.json")

        def sampler() -> None:
            while not sampling.wait(0.2):
                for node in nodes.values():
                    node.sample()

        threading.Thread(target=sampler, daemon=True).start()
        with stop_on_signals() as stop:
            deadline = time.monotonic() + 60.0
            while not set(NODE_NAMES) <= launcher.alive_nodes(timeout_s=0.5):
                _check_alive(nodes)
                if stop.is_set():
                    raise HilError("bench_loop: stopped by a signal before the nodes were ready")
                if time.monotonic() > deadline:
                    raise HilError("bench_loop: the nodes did not become ready within 60 s")
            t_ready = time.monotonic()
            end = t_ready + args.duration
            while time.monotonic() < end:
                _check_alive(nodes)
                if stop.wait(min(0.2, max(0.0, end - time.monotonic()))):
                    stopped_by = "signal"
                    break
                if touched.is_set():
                    stopped_by = "touchdown"
                    break
        wall_s = time.monotonic() - t_ready
        for node in nodes.values():
            node.sample()  # VmHWM before the stop: the peak of the run
    finally:
        sampling.set()
        _stop(nodes.values())
        summary = recorder.close(stopped_by)
        launcher.close()
    for node in nodes.values():
        if node.proc.returncode not in (0, -signal.SIGTERM):
            raise HilError(
                f"bench_loop: node {node.name} exited with {node.proc.returncode}: "
                f"{node.stderr_tail() or 'no message'}"
            )
    reports = {name: node.read_report() for name, node in nodes.items()}
    return Run(wall_s, touchdown[0] if touchdown else None, nodes, reports, summary, stopped_by)


_IMAGE_TOPICS = (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW)


def _check_alive(nodes: Mapping[str, Node]) -> None:
    for node in nodes.values():
        code = node.proc.poll()
        if code is not None:
            raise HilError(
                f"bench_loop: node {node.name} exited early with {code}: "
                f"{node.stderr_tail() or 'no message'}"
            )


def _stop(nodes: Any, grace_s: float = 10.0) -> None:
    """SIGTERM each node's group, SIGKILL what is left after ``grace_s``."""
    nodes = list(nodes)
    for node in nodes:
        if node.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(node.proc.pid, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    for node in nodes:
        with contextlib.suppress(subprocess.TimeoutExpired):
            node.proc.wait(max(0.0, deadline - time.monotonic()))
    for node in nodes:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(node.proc.pid, signal.SIGKILL)
        node.proc.wait()


def latencies(record: Path) -> dict[str, Any]:
    """End-to-end latency and frame age per processed frame, from the recording."""
    from hil.msgs import stamp_ns

    timings: dict[int, list[int]] = {}
    delivery: dict[int, tuple[int, int]] = {}  # frame seq -> (receipt, publication)
    info_published: dict[int, int] = {}  # capture stamp -> the camera's publication
    capture: dict[int, int] = {}  # frame seq -> capture stamp
    with open_log(record) as reader:
        wanted = [topics.STAGE_TIMING, topics.FLIGHT_CONTROL, topics.CAMERA_INFO]
        for msg in reader.messages(topics=wanted):
            m = msg.decode()
            if msg.topic == topics.STAGE_TIMING:
                timings[int(m.frame_seq)] = [int(d) for d in m.duration_ns]
                capture[int(m.frame_seq)] = int(m.capture_ns)
            elif msg.topic == topics.FLIGHT_CONTROL:
                delivery.setdefault(int(m.frame_seq), (msg.log_time_ns, msg.publish_time_ns))
            else:
                info_published[stamp_ns(m.header)] = msg.publish_time_ns
    e2e: list[int] = []
    ages: list[int] = []
    for seq, durations in timings.items():
        if seq not in delivery:
            continue
        received, published = delivery[seq]
        e2e.append(sum(durations) + (received - published))
        shown = info_published.get(capture[seq])
        if shown is not None:
            ages.append(received - shown)

    def stats(values: Sequence[int]) -> dict[str, Any]:
        if not values:
            return {"count": 0, "p50_ms": None, "p99_ms": None, "max_ms": None}
        s = latency_stats(values)
        return {
            "count": s.count,
            "p50_ms": s.p50_ns / 1e6,
            "p99_ms": s.p99_ns / 1e6,
            "max_ms": s.max_ns / 1e6,
        }

    return {"e2e": stats(e2e), "frame_age": stats(ages), "timed_frames": len(timings)}


def hil_budget(record: Path, budgets: Sequence[str]) -> dict[str, Any]:
    """Run ``hil budget RECORD --json`` (with ``--stage-budget``s); its JSON and exit code."""
    cmd = [sys.executable, "-m", "hil.cli", "budget", str(record), "--json"]
    for budget in budgets:
        cmd += ["--stage-budget", budget]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    try:
        out: dict[str, Any] = json.loads(proc.stdout)
    except ValueError:
        out = {"error": (proc.stderr or proc.stdout).strip()}
    out["exit"] = proc.returncode
    out["command"] = "hil budget RUN.mcap" + "".join(f" --stage-budget {b}" for b in budgets)
    return out


def lost_table(run: Run) -> list[dict[str, Any]]:
    """Sequence gaps per publisher: the camera's frames at the runner, the rest here.

    The camera numbers a frame after the state it renders, so a state it never
    rendered (superseded in its one-slot inbox by a newer one) is a gap by design: on
    its topics up to its ``frames_skipped`` gaps are counted as ``not_rendered``, the
    rest as ``lost`` (`hil.up.transport_lost`). Elsewhere ``lost`` is every gap.
    """
    runner = run.reports.get("jetson_runner", {})
    camera = run.reports.get("virtual_camera", {})
    skipped = int(camera.get("frames_skipped", 0))

    def row(
        topic: str, publisher: str, gid: str | None, by: str, received: Any, gaps: int
    ) -> dict[str, Any]:
        not_rendered = min(gaps, skipped) if publisher == "virtual_camera" else 0
        return {
            "topic": topic,
            "publisher": publisher,
            "gid": gid,
            "counted_by": by,
            "received": received,
            "gaps": gaps,
            "not_rendered": not_rendered,
            "lost": gaps - not_rendered,
        }

    rows = [
        row(
            str(camera.get("topic", "camera frames")),
            "virtual_camera",
            None,
            "jetson_runner",
            runner.get("frames_received"),
            int(runner.get("frames_lost", 0)),
        )
    ]
    for t in run.summary.topics:
        for p in t.publishers:
            publisher = PUBLISHER_NODE.get(t.topic, "?")
            rows.append(row(t.topic, publisher, p.gid.hex(), "recorder", p.received, p.lost))
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=120.0, metavar="S")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--scenario", help="run this scenario instead of bench-loop")
    parser.add_argument("--record", type=Path, metavar="RUN.mcap", help="keep the recording")
    parser.add_argument("--force", action="store_true", help="overwrite --record")
    parser.add_argument("--record-frames", action="store_true", help="record the camera too")
    parser.add_argument("--jpeg-quality", type=int, help="camera: 0 raw, 1-100 JPEG")
    parser.add_argument("--slow-detect", metavar="DURATION", help="add a sleep to detection")
    parser.add_argument("--stage-budget", action="append", default=[], metavar="STAGE=D")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--secure",
        action="store_true",
        help="also run the same loop over mutual TLS (hil certs) and print both",
    )
    args = parser.parse_args(argv)
    try:
        return _main(args)
    except HilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def _main(args: argparse.Namespace) -> int:
    from hil.budget import parse_duration_ns, parse_stage_budget
    from hil.sim.scenario import load_scenario

    if not 0 < args.duration <= 3600:
        raise UsageError(
            f"--duration: expected more than 0 and at most 3600 s, found {args.duration:g}"
        )
    if args.seed < 0:
        raise UsageError(f"--seed: expected a non-negative integer, found {args.seed}")
    if args.jpeg_quality is not None and not 0 <= args.jpeg_quality <= 100:
        raise UsageError(f"--jpeg-quality: expected 0-100, found {args.jpeg_quality}")
    for budget in args.stage_budget:
        parse_stage_budget(budget)
    args.slow_detect_ns = parse_duration_ns(args.slow_detect) if args.slow_detect else 0
    if args.record is not None:
        if args.record.exists() and not args.force:
            raise UsageError(f"--record {args.record}: exists (give --force to overwrite)")
        if not args.record.parent.is_dir():
            raise UsageError(f"--record {args.record}: folder {args.record.parent} does not exist")

    with tempfile.TemporaryDirectory(prefix="bench-loop-") as tmp:
        folder = Path(tmp)
        height = None
        if args.scenario is None:
            path, height = bench_scenario(args.duration, folder)
            scenario = str(path)
        else:
            scenario = args.scenario
        loaded = load_scenario(scenario)
        record = args.record if args.record is not None else folder / "run.mcap"
        args.secure_dir = None
        run = run_loop(scenario, args.seed, record, folder, args)
        lat = latencies(record)
        budget = hil_budget(record, args.stage_budget)
        slowed = hil_budget(record, [SLOWED_BUDGET])
        secure: dict[str, Any] | None = None
        if args.secure:
            from hil.bus.certs import make_certs

            args.secure_dir = folder / "certs"
            make_certs(args.secure_dir)
            (folder / "secure").mkdir()
            secure_record = folder / "secure.mcap"
            secure_run = run_loop(scenario, args.seed, secure_record, folder / "secure", args)
            secure_lat = latencies(secure_record)["e2e"]
            secure_lost = sum(int(row["lost"]) for row in lost_table(secure_run))
            secure = {"e2e": secure_lat, "lost": secure_lost}
    reference = reference_figure()

    runner = run.reports.get("jetson_runner", {})
    camera = run.reports.get("virtual_camera", {})
    lost = lost_table(run)
    lost_total = sum(int(row["lost"]) for row in lost)
    rss = {name: round(node.peak_mb, 1) for name, node in run.nodes.items()}
    quality = camera.get("jpeg_quality", loaded.render.jpeg_quality)
    p99 = lat["e2e"]["p99_ms"]
    met = {
        "e2e_p99": p99 is not None and p99 <= TARGET_E2E_P99_MS,
        "lost": lost_total <= TARGET_LOST,
        "runner_rss": rss.get("jetson_runner", 0.0) <= TARGET_RUNNER_RSS_MB,
        "budget": budget.get("exit") == 0,
    }
    slowed_ok = slowed.get("exit") == 1 and "detect" in slowed.get("failed_stages", [])
    out: dict[str, Any] = {
        "duration_s": args.duration,
        "wall_s": round(run.wall_s, 3),
        "stopped_by": run.stopped_by,
        "scenario": loaded.name,
        "start_height_m": height,
        "seed": args.seed,
        "camera": {
            "fps": 30,
            "profile": loaded.camera_profile,
            "encoding": f"jpeg q{quality}" if quality else "raw bgr8",
            "frames_published": camera.get("frames_published"),
            "states_superseded": camera.get("states_superseded"),
        },
        "frames_processed": runner.get("frames_processed"),
        "landed": bool(run.touchdown and run.touchdown.get("landed")),
        "touchdown": run.touchdown,
        "device": runner.get("device"),
        "e2e": lat["e2e"],
        "frame_age": lat["frame_age"],
        "lost": {"total": lost_total, "publishers": lost},
        "rss_mb": rss,
        "budget": budget,
        "budget_slowed": {**slowed, "fails_naming_detect": slowed_ok},
        "slow_detect_ms": args.slow_detect_ns / 1e6 if args.slow_detect_ns else None,
        "record": str(args.record) if args.record is not None else None,
        "recorded_messages": run.summary.messages,
        "reference": reference,
        "targets": {
            "e2e_p99_ms": TARGET_E2E_P99_MS,
            "lost": TARGET_LOST,
            "runner_rss_mb": TARGET_RUNNER_RSS_MB,
            "budget": "pass",
        },
        "met": met,
        "pass": all(met.values()),
    }
    if secure is not None:
        plain_p99, tls_p99 = lat["e2e"]["p99_ms"], secure["e2e"]["p99_ms"]
        extra = None if plain_p99 is None or tls_p99 is None else tls_p99 - plain_p99
        secure["extra_p99_ms"] = extra
        secure["met_extra_p99"] = extra is not None and extra <= TARGET_TLS_EXTRA_P99_MS
        out["secure"] = secure
    if args.json:
        print(json.dumps(out, sort_keys=True))
    else:
        print(format_report(out))
    return 0 if out["pass"] else 1


def _ms(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f} ms"


def format_report(out: Mapping[str, Any]) -> str:
    """The human-readable report."""
    cam = out["camera"]
    e2e, age = out["e2e"], out["frame_age"]
    ok = {True: "ok", False: "MISSED"}
    met = out["met"]
    height = f", from {out['start_height_m']:g} m" if out["start_height_m"] else ""
    td = out["touchdown"]
    landing = (
        f"touched down at {td['time_s']:.1f} s stream time"
        if td and td.get("landed")
        else "still flying at the end"
    )
    lines = [
        f"bench_loop: scenario {out['scenario']}{height}, seed {out['seed']}, "
        f"{out['wall_s']:.1f} s of loop (asked {out['duration_s']:g} s, ended by "
        f"{out['stopped_by']}); {landing}",
        f"  camera    30 FPS {cam['profile']} 1280x720 {cam['encoding']}: "
        f"{cam['frames_published']} frames published, {cam['states_superseded']} states "
        f"superseded before rendering; runner device {out['device']}",
        f"  frames    {out['frames_processed']} processed at 8 FPS",
        f"  e2e       capture -> command applied: p50 {_ms(e2e['p50_ms'])}, "
        f"p99 {_ms(e2e['p99_ms'])}, max {_ms(e2e['max_ms'])} over {e2e['count']} frames  "
        f"(target p99 <= {out['targets']['e2e_p99_ms']:g} ms: {ok[met['e2e_p99']]})",
        f"  age       frame age when its command arrives, incl. the wait for the 125 ms tick: "
        f"p50 {_ms(age['p50_ms'])}, p99 {_ms(age['p99_ms'])}, max {_ms(age['max_ms'])}",
        f"  lost      {out['lost']['total']} in transport, from attachment sequence gaps per "
        f"publisher (target {out['targets']['lost']}: {ok[met['lost']]})",
    ]
    for row in out["lost"]["publishers"]:
        gid = f" {row['gid'][:8]}" if row["gid"] else ""
        why = f" ({row['not_rendered']} not rendered)" if row["not_rendered"] else ""
        lines.append(
            f"    {row['topic']:<22} {row['publisher'] + gid:<24} received {row['received']:>5}"
            f"  gaps {row['gaps']}{why}  lost {row['lost']}  (counted by {row['counted_by']})"
        )
    rss = out["rss_mb"]
    lines.append(
        "  peak RSS  "
        + ", ".join(f"{name} {mb:.0f} MB" for name, mb in rss.items())
        + f"  (target runner <= {out['targets']['runner_rss_mb']:g} MB: {ok[met['runner_rss']]})"
    )
    for key in ("budget", "budget_slowed"):
        b = out[key]
        if "error" in b:
            lines.append(f"  {b['command']}: exit {b['exit']}: {b['error']}")
            continue
        failed = b.get("failed_stages") or []
        verdict = (
            "PASS"
            if b.get("pass")
            else "FAIL" + (f": over budget: {', '.join(failed)}" if failed else ": deadline misses")
        )
        stages = ", ".join(
            f"{name} p99 {s['p99_ms']:.2f}" for name, s in b.get("stages", {}).items()
        )
        lines.append(
            f"  {b['command']}: {verdict} (exit {b['exit']}); e2e p99 "
            f"{b['e2e']['p99_ms']:.2f} ms, {b['deadline_misses']} deadline misses; {stages} ms"
        )
    if out["slow_detect_ms"]:
        lines.append(
            f"  slowed    detection slowed by {out['slow_detect_ms']:g} ms (--slow-detect)"
        )
    if out["record"]:
        lines.append(f"  record    {out['record']} ({out['recorded_messages']} messages)")
    if out.get("secure"):
        sec = out["secure"]
        extra = sec["extra_p99_ms"]
        lines.append(
            f"  secure    the same loop over mutual TLS: e2e p50 {_ms(sec['e2e']['p50_ms'])}, "
            f"p99 {_ms(sec['e2e']['p99_ms'])} over {sec['e2e']['count']} frames, "
            f"{sec['lost']} lost; TLS adds {_ms(extra)} at p99 (goal <= "
            f"{TARGET_TLS_EXTRA_P99_MS:g} ms: {ok[sec['met_extra_p99']]})"
        )
    lines.append(f"  verdict   {'PASS' if out['pass'] else 'FAIL'}")
    lines.append(out["reference"])
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
