"""Faults on the real processes (issue 4, item 8): each with its documented safe behaviour.

The three adapters run as separate OS processes over loopback Zenoh (peer mode,
multicast off), live (real time, not lockstep), each in its own process group; the
test process is a fourth Zenoh peer that watches ``/uav/state`` and the runner's
outputs. Every process group is killed in a ``finally``.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil import topics
from hil.bus import Attachment, ZenohConfig, ZenohTransport, free_loopback_port
from hil.capture import frame_message
from hil.core.controller import Phase, Telemetry
from hil.msgs import decode, encode
from hil.pipeline import Frame

from .node_helpers import WAIT_S, kill_group
from .test_nodes import NODES, zenoh_ok  # noqa: F401 (a fixture)

#: The bridge's hover timeout (its ``--command-timeout`` default) and the horizontal
#: velocity loop's time constant (`hil.sim.uav.UavParams`).
COMMAND_TIMEOUT_S = 0.5
HORIZONTAL_TAU_S = 0.35
#: The linear scenario's speed: the runner's per-axis horizontal command.
MAX_COMMANDED_MPS = 1.0
#: "Hovering": horizontal speed below this.
STILL_MPS = 0.05
FC_TYPE = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
STATE_TYPE = topics.TOPIC_TYPES[topics.UAV_STATE]


def speed(state: Any) -> float:
    return math.hypot(float(state.velocity.x), float(state.velocity.y))


@dataclass
class Rig:
    """The three nodes and the test's own Zenoh peer, with what it has seen."""

    tmp: Path
    ports: dict[str, int]
    tester_port: int
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    states: list[tuple[float, Any]] = field(default_factory=list)
    commands: list[tuple[float, Any]] = field(default_factory=list)
    outputs: list[tuple[float, str, int]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    bus: ZenohTransport | None = None

    def endpoint(self, name: str) -> str:
        return f"tcp/127.0.0.1:{self.ports[name]}"

    def start(self, name: str, *, new_port: bool = False) -> subprocess.Popen[bytes]:
        """Start node ``name`` (its ``hil node`` name), joined to the others and the test."""
        if new_port or name not in self.ports:
            self.ports[name] = free_loopback_port()
        cmd = [sys.executable, "-m", "hil.cli", "node", name, "--scenario", "linear"]
        cmd += ["--seed", "1", "--listen", self.endpoint(name)]
        cmd += ["--report", str(self.tmp / f"{NODES[name]}.json")]
        for other in NODES:
            if other != name and other in self.ports:
                cmd += ["--connect", self.endpoint(other)]
        cmd += ["--connect", f"tcp/127.0.0.1:{self.tester_port}"]
        if name == "dji-bridge":
            cmd += ["--wait-for", "virtual_camera,jetson_runner"]
        err = (self.tmp / f"{NODES[name]}.stderr").open("ab")
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=err,
            start_new_session=True,
        )
        err.close()
        old = self.procs.get(name)
        if old is not None:
            self.procs[f"{name}#{old.pid}"] = old  # still cleaned up at the end
        self.procs[name] = proc
        return proc

    def kill(self, name: str) -> float:
        """SIGKILL node ``name``'s group; return when (it is kept for the final cleanup)."""
        proc = self.procs.pop(name)
        self.procs[f"{name}#{proc.pid}"] = proc
        os.killpg(proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        proc.wait(timeout=WAIT_S)
        return killed

    def stderr(self, name: str) -> str:
        path = self.tmp / f"{NODES[name]}.stderr"
        return path.read_text(errors="replace")[-2000:] if path.exists() else ""

    def on_state(self, sample: Any) -> None:
        msg = decode(sample.data, STATE_TYPE)
        with self.lock:
            self.states.append((time.monotonic(), msg))

    def on_command(self, sample: Any) -> None:
        msg = decode(sample.data, FC_TYPE)
        with self.lock:
            self.commands.append((time.monotonic(), msg))

    def on_output(self, topic: str) -> Callable[[Any], None]:
        typename = topics.TOPIC_TYPES[topic]

        def callback(sample: Any) -> None:
            seq = int(decode(sample.data, typename).frame_seq)
            with self.lock:
                self.outputs.append((time.monotonic(), topic, seq))

        return callback

    def wait_for(self, what: str, predicate: Callable[[], bool], timeout_s: float) -> float:
        """Wait until ``predicate()`` (under the lock); return when; fail naming ``what``."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                if predicate():
                    return time.monotonic()
            for name, proc in self.procs.items():
                if "#" not in name and proc.poll() is not None:
                    pytest.fail(f"{name} exited with {proc.returncode}: {self.stderr(name)}")
            if time.monotonic() > deadline:
                pytest.fail(f"not within {timeout_s} s: {what}")
            time.sleep(0.01)

    def states_since(self, t: float) -> list[tuple[float, Any]]:
        with self.lock:
            return [(ts, m) for ts, m in self.states if ts >= t]

    def commands_since(self, t: float) -> list[tuple[float, Any]]:
        with self.lock:
            return [(ts, m) for ts, m in self.commands if ts >= t]

    def wait_flying(self) -> float:
        """Until the runner commands and the aircraft flies towards the target (> 0.5 m/s)."""
        return self.wait_for(
            "the runner commands and the aircraft flies at > 0.5 m/s",
            lambda: bool(self.commands) and bool(self.states) and speed(self.states[-1][1]) > 0.5,
            WAIT_S,
        )

    def stop(self, name: str) -> dict[str, Any]:
        """SIGTERM node ``name``, wait for its clean exit, return its report."""
        proc = self.procs[name]
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=WAIT_S)
        assert proc.returncode == 0, self.stderr(name)
        return json.loads((self.tmp / f"{NODES[name]}.json").read_text())


@contextmanager
def rig(tmp_path: Path) -> Iterator[Rig]:
    """The three nodes live over loopback Zenoh, ready; every group killed at the end."""
    r = Rig(tmp_path, {}, free_loopback_port())
    try:
        for name in NODES:
            r.ports[name] = free_loopback_port()
        config = ZenohConfig.loopback(r.tester_port, connect=[r.endpoint(name) for name in NODES])
        r.bus = ZenohTransport(config, node="fault_tester")
        r.bus.subscribe(topics.UAV_STATE, STATE_TYPE, r.on_state)
        r.bus.subscribe(topics.FLIGHT_CONTROL, FC_TYPE, r.on_command)
        for topic in (*topics.DIGEST_TOPICS, topics.STAGE_TIMING):
            r.bus.subscribe(topic, topics.TOPIC_TYPES[topic], r.on_output(topic))
        for name in NODES:
            r.start(name)
        assert r.bus.wait_for_nodes(NODES.values(), WAIT_S), "the nodes did not appear"
        yield r
    finally:
        for proc in r.procs.values():
            with_sigcont(proc)
            kill_group(proc)
        if r.bus is not None:
            r.bus.close()


def with_sigcont(proc: subprocess.Popen[bytes]) -> None:
    """Resume a stopped group (a SIGKILLed stopped process dies anyway; this is tidy)."""
    with suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGCONT)


@pytest.mark.usefixtures("zenoh_ok")
def test_a_killed_runner_leaves_the_aircraft_hovering_within_the_command_timeout(tmp_path):
    with rig(tmp_path) as r:
        r.wait_flying()
        killed = r.kill("jetson-runner")
        time.sleep(3.0)
        with r.lock:
            last_command = max(t for t, _ in r.commands)
        after = r.states_since(killed)
        fastest = max(speed(m) for _, m in after)
        flagged_at, hover_state = next((t, m) for t, m in after if m.hovering_timeout)
        flagged = flagged_at - killed
        still = next(t for t, m in after if speed(m) < STILL_MPS) - killed
        late = [m for t, m in after if t >= killed + 2.0]
        print(
            f"\nkill → hovering_timeout {flagged:.3f} s (at {speed(hover_state):.2f} m/s), "
            f"→ speed < {STILL_MPS} m/s {still:.3f} s; last command "
            f"{killed - last_command:.3f} s before the kill; {len(after)} states in "
            f"{time.monotonic() - killed:.1f} s"
        )
        # The bridge counts the timeout from the last command's arrival (at most one
        # 125 ms period before the kill): flagged by kill + 0.5 s + a state period + slack.
        assert flagged <= COMMAND_TIMEOUT_S + 0.3
        # Then the velocity decays as exp(-t / 0.35 s) from its value at the flag (the
        # 4 m/s² limit does not bind below 1.4 m/s): below 0.05 m/s after
        # 0.35·ln(v/0.05) s (1.1 s from 1.15 m/s), + 0.3 s slack. Absolute bound: the
        # runner's fastest command is forward + side at 1 m/s each (√2 m/s), so
        # 0.5 + 0.35·ln(28.3) + 0.3 ≈ 2.0 s after the kill.
        decay = HORIZONTAL_TAU_S * math.log(max(speed(hover_state), STILL_MPS) / STILL_MPS)
        assert still <= flagged + decay + 0.3
        assert fastest <= math.sqrt(2) * MAX_COMMANDED_MPS + 0.05
        assert still <= 2.0
        # It keeps publishing state (30 Hz) and stays hovering.
        assert len(after) >= 0.8 * 30 * 3.0
        assert all(m.hovering_timeout and speed(m) < STILL_MPS for m in late)
        assert r.procs["dji-bridge"].poll() is None
        report = r.stop("dji-bridge")
        assert not report["landed"]


@pytest.mark.usefixtures("zenoh_ok")
def test_a_restarted_runner_resumes_the_landing(tmp_path):
    with rig(tmp_path) as r:
        r.wait_flying()
        r.kill("jetson-runner")
        r.wait_for(
            "the aircraft hovers on the timeout",
            lambda: r.states[-1][1].hovering_timeout and speed(r.states[-1][1]) < STILL_MPS,
            5.0,
        )
        hover_x = float(r.states_since(0)[-1][1].position.x)
        restarted = time.monotonic()
        r.start("jetson-runner", new_port=True)
        first = r.wait_for(
            "commands resume from the new runner",
            lambda: any(t > restarted for t, _ in r.commands),
            WAIT_S,
        )
        moving = r.wait_for(
            "the aircraft flies towards the target again",
            lambda: speed(r.states[-1][1]) > 0.5 and not r.states[-1][1].hovering_timeout,
            5.0,
        )
        time.sleep(2.0)
        x = float(r.states[-1][1].position.x)
        resumed = r.commands_since(first)
        print(
            f"\nrestart → first command {first - restarted:.2f} s, → flying "
            f"{moving - restarted:.2f} s; x {hover_x:.2f} → {x:.2f} m in "
            f"{time.monotonic() - moving:.1f} s"
        )
        # The platform (ahead, east) drives away at 0.3 m/s; the aircraft closes in.
        assert x > hover_x + 1.0
        assert all(m.phase != Phase.LANDED for _, m in resumed)
        assert sum(m.roll > 0 for _, m in resumed) >= len(resumed) // 2  # forward
        report = r.stop("jetson-runner")
        assert report["frames_processed"] >= 0.8 * len(resumed)


@pytest.mark.usefixtures("zenoh_ok")
def test_a_silent_camera_makes_the_runner_report_target_lost_and_hold(tmp_path):
    with rig(tmp_path) as r:
        r.wait_flying()
        camera = r.procs["virtual-camera"]
        os.killpg(camera.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            lost = r.wait_for(
                "a LOST_HOVER command",
                lambda: any(t > stopped and m.phase == Phase.LOST_HOVER for t, m in r.commands),
                2.0,
            )
            time.sleep(max(0.0, stopped + 2.0 - time.monotonic()))
        finally:
            os.killpg(camera.pid, signal.SIGCONT)
        resumed = time.monotonic()
        during = [
            m for t, m in r.commands_since(stopped) if t <= resumed and m.phase != Phase.TRACKING
        ]
        tracking = r.wait_for(
            "tracking resumes",
            lambda: any(t > resumed and m.phase == Phase.TRACKING for t, m in r.commands),
            3.0,
        )
        states = [m for t, m in r.states_since(lost + 1.0) if t <= resumed]
        print(
            f"\nSIGSTOP → LOST_HOVER command {lost - stopped:.3f} s; {len(during)} lost "
            f"commands in the 2 s; SIGCONT → TRACKING {tracking - resumed:.3f} s; "
            f"max speed while lost {max(speed(m) for m in states):.3f} m/s"
        )
        # 3 silent periods and one tick, with slack for a stall on a loaded machine.
        assert lost - stopped <= 0.375 + 0.125 + 0.5
        assert during
        assert all(m.phase in (Phase.LOST_HOVER, Phase.LOST_CLIMB) for m in during)
        assert all(m.pitch == 0.0 and m.roll == 0.0 and not m.land for m in during)
        assert max(speed(m) for m in states) < 0.2  # holds (the velocity decays in ~1 s)
        assert states
        assert not any(m.hovering_timeout for m in states)  # a commanded hold
        report = r.stop("jetson-runner")
        assert report["camera_silent_steps"] >= len(during) - 2


@pytest.mark.usefixtures("zenoh_ok")
def test_a_late_frame_counts_as_a_deadline_miss_and_is_never_processed(tmp_path):
    with rig(tmp_path) as r:
        r.wait_flying()
        r.wait_for("ten processed frames", lambda: len(r.commands) >= 10, WAIT_S)
        assert r.bus is not None
        raw_type = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
        pub = r.bus.publisher(topics.CAMERA_IMAGE_RAW, raw_type)
        assert pub.wait_matched(WAIT_S)
        with r.lock:
            processed = {int(m.frame_seq) for _, m in r.commands}
        newest = max(processed)
        old = [s for s in range(newest - 1, 0, -1) if s not in processed][:3]
        assert len(old) == 3
        image = np.zeros((720, 1280, 3), dtype=np.uint8)
        for seq in old:
            frame = Frame(seq, seq * 1_000_000_000 // 30, Telemetry(0.0, 0.0), image=image)
            _, typename, msg = frame_message(frame)
            assert typename == raw_type
            pub.put(encode(msg, raw_type), Attachment(seq + 1, time.time_ns(), pub.gid))
        injected = time.monotonic()
        r.wait_for(
            "frames processed after the late ones",
            lambda: sum(t > injected for t, _ in r.commands) >= 8,
            WAIT_S,
        )
        report = r.stop("jetson-runner")
        with r.lock:
            seqs = [int(m.frame_seq) for _, m in r.commands]
            outputs = list(r.outputs)
        print(f"\nlate frames {old} (newest processed {newest}): report {report['frames_late']}")
        assert report["frames_late"] == len(old)
        assert not [o for o in outputs if o[2] in old], "an output for a late frame"
        assert seqs == sorted(set(seqs)), "frames processed out of order"
        assert report["frames_processed"] == len(seqs)
