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
from hil.msgs import decode, encode, stamp_ns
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
#: Stream time is int ns; freshness is decided per 10 ms physics sub-step
#: (`hil.sim.world.MAX_STEP_NS`).
SECOND_NS = 1_000_000_000
PHYSICS_STEP_NS = 10_000_000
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

    def wait_stamp(self, what: str, stamp: int) -> None:
        """Until the bridge has published a state stamped ``stamp`` or later (stream time)."""
        self.wait_for(
            what, lambda: any(stamp_ns(m.header) >= stamp for _, m in self.states), WAIT_S
        )

    def states_stamped(self, lo: int, hi: int | None = None) -> list[Any]:
        """States stamped in ``[lo, hi)`` (stream time), in stamp order."""
        with self.lock:
            got = [m for _, m in self.states]
        return sorted(
            (
                m
                for m in got
                if lo <= stamp_ns(m.header) and (hi is None or stamp_ns(m.header) < hi)
            ),
            key=lambda m: stamp_ns(m.header),
        )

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
    """Judged on the bridge's own clock: its state stamps against the arrival of the
    runner's last command (its report's ``last_command_ns``), so neither a stall of
    this test nor the delivery of the states can move a bound."""
    with rig(tmp_path) as r:
        r.wait_flying()
        killed = r.kill("jetson-runner")
        flagged = r.wait_for(
            "a state flagged hovering_timeout after the kill",
            lambda: any(t >= killed and m.hovering_timeout for t, m in r.states),
            WAIT_S,
        )
        with r.lock:
            flag = next(m for t, m in r.states if t >= killed and m.hovering_timeout)
        flag_ns = stamp_ns(flag.header)
        # 2.5 s more of the bridge's stream time.
        r.wait_stamp("2.5 s of states after the flag", flag_ns + 5 * SECOND_NS // 2)
        report = r.stop("dji-bridge")
        last_ns = report["last_command_ns"]
        timeout_ns = round(COMMAND_TIMEOUT_S * SECOND_NS)
        fresh = r.states_stamped(last_ns, last_ns + timeout_ns + 1)
        expired = r.states_stamped(last_ns + timeout_ns + PHYSICS_STEP_NS)
        still = next(m for m in expired if speed(m) < STILL_MPS)
        still_ns = stamp_ns(still.header)
        print(
            f"\nkill → hovering_timeout heard {flagged - killed:.3f} s later, stamped "
            f"{(flag_ns - last_ns) / 1e9:.3f} s after the last command's arrival (at "
            f"{speed(flag):.2f} m/s); speed < {STILL_MPS} m/s {(still_ns - flag_ns) / 1e9:.3f} s "
            f"after the flag; {len(fresh)} states within the timeout, {len(expired)} after"
        )
        # The timeout counts from the last command's arrival: every state stamped up to
        # then is commanded, every one a physics step later hovers (no wall clock).
        assert len(fresh) >= 5  # about 15 at 30 Hz: the window was seen
        assert not any(m.hovering_timeout for m in fresh)
        assert all(m.hovering_timeout for m in expired)
        assert last_ns + timeout_ns < flag_ns
        # Then the velocity decays as exp(-t / 0.35 s) from its value at the flag (the
        # 4 m/s² limit barely binds below 1.4 m/s): below 0.05 m/s after
        # 0.35·ln(v/0.05) s, plus one state period and 60 ms for the limit.
        decay = HORIZONTAL_TAU_S * math.log(max(speed(flag), STILL_MPS) / STILL_MPS)
        assert still_ns - flag_ns <= (decay + 1 / 30 + 0.06) * SECOND_NS
        # The runner's fastest command is forward + side at 1 m/s each (√2 m/s).
        assert max(speed(m) for m in r.states_stamped(last_ns)) <= math.sqrt(2) + 0.05
        # It kept publishing state and stays hovering, still.
        late = r.states_stamped(still_ns)
        assert stamp_ns(late[-1].header) - still_ns >= SECOND_NS
        assert all(m.hovering_timeout and speed(m) < STILL_MPS for m in late)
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
        with r.lock:
            moving_ns = stamp_ns(r.states[-1][1].header)
        r.wait_stamp("2 s of flight after the restart", moving_ns + 2 * SECOND_NS)
        x = float(r.states_stamped(moving_ns + 2 * SECOND_NS)[0].position.x)
        resumed = r.commands_since(first)
        print(
            f"\nrestart → first command {first - restarted:.2f} s, → flying "
            f"{moving - restarted:.2f} s; x {hover_x:.2f} → {x:.2f} m in "
            "2.0 s of stream time"
        )
        # The platform (ahead, east) drives away at 0.3 m/s; the aircraft closes in.
        assert x > hover_x + 1.0
        assert all(m.phase != Phase.LANDED for _, m in resumed)
        assert sum(m.roll > 0 for _, m in resumed) >= len(resumed) // 2  # forward
        report = r.stop("jetson-runner")
        assert report["frames_processed"] >= 0.8 * len(resumed)


@pytest.mark.usefixtures("zenoh_ok")
def test_a_silent_camera_makes_the_runner_report_target_lost_and_hold(tmp_path):
    """Judged on header stamps: the first lost command's (the runner stamps a step
    without a frame with its newest telemetry's stamp) against the last processed
    frame's, and the hold on the states' stamps, never on when this test heard them."""
    with rig(tmp_path) as r:
        r.wait_flying()
        camera = r.procs["virtual-camera"]
        os.killpg(camera.pid, signal.SIGSTOP)
        stopped = time.monotonic()
        try:
            r.wait_for(
                "a LOST_HOVER command",
                lambda: any(t > stopped and m.phase == Phase.LOST_HOVER for t, m in r.commands),
                WAIT_S,
            )
            with r.lock:
                i = next(
                    i
                    for i, (t, m) in enumerate(r.commands)
                    if t > stopped and m.phase == Phase.LOST_HOVER
                )
                lost_ns = stamp_ns(r.commands[i][1].header)
                frame_ns = max(
                    stamp_ns(m.header) for _, m in r.commands[:i] if m.phase == Phase.TRACKING
                )
            # Hold the camera for 1.5 s of the bridge's stream time after the first.
            r.wait_stamp("1.5 s of states after the lost command", lost_ns + 3 * SECOND_NS // 2)
        finally:
            os.killpg(camera.pid, signal.SIGCONT)
        resumed = time.monotonic()
        during = [
            m for t, m in r.commands_since(stopped) if t <= resumed and m.phase != Phase.TRACKING
        ]
        tracking = r.wait_for(
            "tracking resumes",
            lambda: any(t > resumed and m.phase == Phase.TRACKING for t, m in r.commands),
            WAIT_S,
        )
        holding = r.states_stamped(lost_ns + SECOND_NS, lost_ns + 3 * SECOND_NS // 2)
        print(
            f"\nSIGSTOP → LOST_HOVER stamped {(lost_ns - frame_ns) / 1e9:.3f} s after the last "
            f"processed frame; {len(during)} lost commands; SIGCONT → TRACKING heard "
            f"{tracking - resumed:.3f} s later; max speed while lost "
            f"{max(speed(m) for m in holding):.3f} m/s"
        )
        # Three silent periods and one tick after the last frame arrived, which is
        # after its capture; 0.5 s of slack for a stall of the runner itself.
        assert lost_ns - frame_ns <= (0.375 + 0.125 + 0.5) * SECOND_NS
        assert during
        assert all(m.phase in (Phase.LOST_HOVER, Phase.LOST_CLIMB) for m in during)
        assert all(m.pitch == 0.0 and m.roll == 0.0 and not m.land for m in during)
        assert len(holding) >= 5  # about 15 states at 30 Hz
        assert max(speed(m) for m in holding) < 0.2  # holds (the velocity decays in ~1 s)
        assert not any(m.hovering_timeout for m in holding)  # a commanded hold
        report = r.stop("jetson-runner")
        assert report["camera_silent_steps"] >= len(during) - 2


@pytest.mark.usefixtures("zenoh_ok")
def test_a_late_frame_counts_as_a_deadline_miss_and_is_never_processed(tmp_path):
    with rig(tmp_path) as r:
        r.wait_flying()
        r.wait_for("ten processed frames", lambda: len(r.commands) >= 10, WAIT_S)
        assert r.bus is not None
        raw_type = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
        # The late frames come as the camera's: the runner takes frames only from the
        # camera's publisher (another GID's are ignored, not late: test_rogue), so they
        # carry its GID, which any peer on the bus can read off a frame.
        camera_gid: list[bytes] = []

        def note_gid(sample: Any) -> None:
            if sample.attachment is not None and not camera_gid:
                camera_gid.append(sample.attachment.gid)

        sub = r.bus.subscribe(topics.CAMERA_IMAGE_RAW, raw_type, note_gid)
        r.wait_for("a camera frame", lambda: bool(camera_gid), WAIT_S)
        sub.close()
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
            pub.put(encode(msg, raw_type), Attachment(seq + 1, time.time_ns(), camera_gid[0]))
        injected = time.monotonic()
        r.wait_for(
            "frames processed after the late ones",
            lambda: sum(t > injected for t, _ in r.commands) >= 8,
            WAIT_S,
        )
        report = r.stop("jetson-runner")
        # Every command the runner sent before it stopped reaches this test: wait for
        # them rather than read the list while the last ones are still on their way.
        deadline = time.monotonic() + WAIT_S
        while len(r.commands) < report["frames_processed"] and time.monotonic() < deadline:
            time.sleep(0.01)
        with r.lock:
            seqs = [int(m.frame_seq) for _, m in r.commands]
            outputs = list(r.outputs)
        print(f"\nlate frames {old} (newest processed {newest}): report {report['frames_late']}")
        # Exactly the injected ones: the camera's frames come over one reliable link in
        # order (peer mode routes nothing through a third peer), so none of them is late,
        # however loaded the machine; a stall makes frames superseded, never late.
        assert report["frames_late"] == len(old)
        assert not [o for o in outputs if o[2] in old], "an output for a late frame"
        assert seqs == sorted(set(seqs)), "frames processed out of order"
        assert report["frames_processed"] == len(seqs)
