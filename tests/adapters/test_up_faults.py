"""Faults mid-flight in a real ``hil up`` (issue 34 items 3 and 4): hover, verdict, exit 1.

A real ``hil up --json`` on loopback; a watcher session of the test's own, which
``hil up --connect`` joins, hears the bridge's states (to judge the hover on the
bridge's own stamps) and says when the loop flies, so each fault comes at a known
moment. The faults are real: SIGKILL of a node's process group, SIGSTOP of one
that never resumes, and the recording made immutable (``chattr +i``) as it is
written.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
from hil.msgs import decode, stamp_ns

#: The bridge's command timeout (its default) and the runner's camera-silent rule
#: (3 decision periods, docs/nodes.md "Faults").
COMMAND_TIMEOUT_S = 0.5
CAMERA_SILENT_S = 0.375
#: The velocity loop's decay from the fastest command (√2 m/s, τ 0.35 s) to 0.05 m/s.
SETTLE_S = 0.35 * math.log(math.sqrt(2) / 0.05) + 0.1
STILL_MPS = 0.05
STATE_TYPE = topics.TOPIC_TYPES[topics.UAV_STATE]


def _hil() -> str:
    found = shutil.which("hil", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip("no hil script beside this Python")
    return found


class _Watcher:
    """A session hil up connects to: the bridge's states, and when the loop flies."""

    def __init__(self) -> None:
        self.port = free_loopback_port()
        try:
            self.bus = ZenohTransport(ZenohConfig.loopback(self.port), node="watcher")
        except SessionError as exc:
            pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
        self.flying = threading.Event()
        self.lock = threading.Lock()
        self.states: list[tuple[float, Any]] = []
        fc = topics.FLIGHT_CONTROL
        self.bus.subscribe(fc, topics.TOPIC_TYPES[fc], lambda _: self.flying.set())
        self.bus.subscribe(topics.UAV_STATE, STATE_TYPE, self._on_state)

    def _on_state(self, sample: Any) -> None:
        msg = decode(sample.data, STATE_TYPE)
        with self.lock:
            self.states.append((time.monotonic(), msg))

    def stamped_after(self, t_mono: float) -> list[Any]:
        """States heard after ``t_mono``, by stamp."""
        with self.lock:
            got = [m for t, m in self.states if t >= t_mono]
        return sorted(got, key=lambda m: stamp_ns(m.header))

    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def close(self) -> None:
        self.bus.close()


@pytest.fixture
def watcher():
    w = _Watcher()
    yield w
    w.close()


def _node_pid(proc: subprocess.Popen[str], cli_name: str) -> int:
    """The PID of the node ``cli_name`` that ``hil up`` started."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if int(stat.rpartition(")")[2].split()[1]) == proc.pid and cli_name in cmd:
            return int(entry.name)
    raise AssertionError(f"no {cli_name} under hil up")


def _up(watcher: _Watcher, *extra: str) -> subprocess.Popen[str]:
    argv = [_hil(), "up", "--scenario", "linear", "--seed", "1", "--json", "--quiet"]
    return subprocess.Popen(
        [*argv, "--connect", watcher.endpoint(), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _fly(proc: subprocess.Popen[str], watcher: _Watcher, after_s: float = 2.0) -> None:
    """Wait until the loop flies, then ``after_s`` more (the aircraft is moving)."""
    if not watcher.flying.wait(90):
        proc.kill()
        pytest.fail(f"the loop never flew: {proc.communicate()[1][-2000:]}")
    time.sleep(after_s)


def _finish(proc: subprocess.Popen[str], timeout: float = 60) -> tuple[dict[str, Any], str]:
    out, err = proc.communicate(timeout=timeout)
    assert "Traceback" not in err, err
    assert proc.returncode == 1, err
    return json.loads(out), err


def _assert_hovered(states: list[Any], from_ns: int, label: str) -> None:
    """Every state stamped from ``from_ns`` on: still, and at one height."""
    held = [m for m in states if stamp_ns(m.header) >= from_ns]
    assert len(held) >= 15, f"{label}: only {len(held)} states after the hover was due"
    speeds = [math.hypot(m.velocity.x, m.velocity.y) for m in held]
    heights = [float(m.altitude_m) for m in held]
    print(
        f"\n{label}: {len(held)} states over {(stamp_ns(held[-1].header) - from_ns) / 1e9:.2f} s "
        f"after the hover was due: speed max {max(speeds):.3f} m/s, height "
        f"{min(heights):.3f}-{max(heights):.3f} m"
    )
    assert max(speeds) < STILL_MPS, speeds
    assert max(heights) - min(heights) < 0.1, heights
    assert all(m.flying and not m.landed for m in held)


def _killed_state_ns(watcher: _Watcher, killed: float) -> int:
    """The stamp of the first state heard after the kill (the bridge's clock then)."""
    first = watcher.stamped_after(killed)
    assert first, "no state after the kill"
    return stamp_ns(first[0].header)


def test_killing_the_camera_mid_flight_hovers_and_fails_the_run_naming_it(watcher):
    proc = _up(watcher)
    try:
        _fly(proc, watcher)
        os.killpg(_node_pid(proc, "virtual-camera"), signal.SIGKILL)
        killed = time.monotonic()
        result, err = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    ended = time.monotonic() - killed
    assert result["verdict"] == "FAIL"
    (fault,) = [f for f in result["faults"] if f["node"] == "virtual_camera"]
    assert fault["kind"] == "node_died"
    assert "-9" in fault["detail"]
    assert any(r.startswith("node virtual_camera died at t=") for r in result["reasons"])
    assert "hil up: fault: node virtual_camera died at t=" in err
    # Camera silent → the runner holds in LOST_HOVER: still within the documented time.
    due = _killed_state_ns(watcher, killed) + round((CAMERA_SILENT_S + SETTLE_S) * 1e9)
    _assert_hovered(watcher.stamped_after(killed), due, "camera killed")
    assert result["hover"]["still_since_s"] is not None
    assert result["hover"]["still_since_s"] <= due / 1e9
    assert not result["landed"]
    print(f"camera killed: hil up ended {ended:.2f} s after the kill")


def test_killing_the_runner_mid_flight_hovers_on_the_command_timeout_and_fails(watcher):
    proc = _up(watcher)
    try:
        _fly(proc, watcher)
        os.killpg(_node_pid(proc, "jetson-runner"), signal.SIGKILL)
        killed = time.monotonic()
        result, _ = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    (fault,) = [f for f in result["faults"] if f["node"] == "jetson_runner"]
    assert fault["kind"] == "node_died"
    assert any(r.startswith("node jetson_runner died at t=") for r in result["reasons"])
    # The bridge's command timeout: its hover starts one timeout after the last command.
    hover = result["hover"]
    assert hover["hover_timeout_since_s"] is not None
    due = _killed_state_ns(watcher, killed) + round((COMMAND_TIMEOUT_S + SETTLE_S) * 1e9)
    assert hover["hover_timeout_since_s"] <= (due - SETTLE_S * 1e9) / 1e9 + 0.1
    _assert_hovered(watcher.stamped_after(killed), due, "runner killed")
    after = [m for m in watcher.stamped_after(killed) if stamp_ns(m.header) >= due]
    assert all(m.hovering_timeout for m in after)


def test_a_runner_stalled_for_good_ends_the_run_with_a_fail_naming_the_stall(watcher):
    proc = _up(watcher)
    try:
        _fly(proc, watcher)
        runner = _node_pid(proc, "jetson-runner")
        os.killpg(runner, signal.SIGSTOP)  # never resumed: hil up must end the run itself
        stopped = time.monotonic()
        result, err = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    ended = time.monotonic() - stopped
    stalls = [s for s in result["stalls"] if s["node"] == "jetson_runner"]
    assert stalls, result["stalls"]
    assert stalls[-1]["ongoing"], result["stalls"]
    assert any(r.startswith("node jetson_runner stalled") for r in result["reasons"])
    assert "hil up: stall: jetson_runner silent" in err
    # Stall limit, then the hold (timeout + settle), then the stop's SIGTERM (resumed).
    assert ended < 20, ended
    print(f"\nrunner stopped: hil up ended {ended:.2f} s later")


def _chattr(path: Path, flag: str) -> bool:
    done = subprocess.run(["chattr", flag, str(path)], capture_output=True, check=False)
    return done.returncode == 0


def test_a_recording_made_unwritable_mid_run_stops_the_run_in_5_s_with_one_line(watcher, tmp_path):
    if shutil.which("chattr") is None:
        pytest.skip("no chattr to make the recording immutable")
    probe = tmp_path / "probe"
    probe.write_bytes(b"")
    if not _chattr(probe, "+i"):
        pytest.skip("chattr +i refused here (not root, or the filesystem lacks it)")
    _chattr(probe, "-i")
    log = tmp_path / "run.mcap"
    proc = _up(watcher, "--record", str(log))
    try:
        _fly(proc, watcher, 1.5)
        assert _chattr(log, "+i")
        made = time.monotonic()
        out, err = proc.communicate(timeout=30)
        ended = time.monotonic() - made
    finally:
        _chattr(log, "-i")
        if proc.poll() is None:
            proc.kill()
    print(f"\nrecording immutable: hil up ended {ended:.2f} s later; stderr: {err!r}")
    assert proc.returncode == 1, err
    assert ended < 5.0
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert str(log) in lines[0]
    assert "[Errno 1] (EPERM)" in lines[0]
    result = json.loads(out)
    assert result["verdict"] == "FAIL"
    assert any(r.startswith("recording incomplete") for r in result["reasons"])
    assert "EPERM" in result["recording"]["error"]


def test_killing_the_runner_in_lockstep_ends_the_run_at_its_tick_with_a_fail_naming_it(watcher):
    """Lockstep: the clock stops when a node dies (nothing moves without it), so the
    run ends at once, its fault naming the node and the tick: FAIL, JSON, exit 1
    (it was `exited early`, exit 2, no JSON)."""
    proc = _up(watcher, "--lockstep")
    try:
        _fly(proc, watcher, 1.0)
        os.killpg(_node_pid(proc, "jetson-runner"), signal.SIGKILL)
        killed = time.monotonic()
        result, err = _finish(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    ended = time.monotonic() - killed
    ticks = result["ticks"]
    print(f"\nrunner killed in lockstep: hil up ended {ended:.2f} s later at tick {ticks}")
    assert result["mode"] == "lockstep"
    assert result["verdict"] == "FAIL"
    (fault,) = [f for f in result["faults"] if f["node"] == "jetson_runner"]
    assert fault["kind"] == "node_died"
    assert "-9" in fault["detail"]
    assert f"the clock stopped at tick {result['ticks'] - 1}," in fault["detail"]
    assert any(r.startswith("node jetson_runner died at t=") for r in result["reasons"])
    assert "hil up: fault: node jetson_runner died at t=" in err
    assert not result["landed"]
    # The bridge's report is there: the world frozen where the clock stopped.
    assert result["hover"]["final_altitude_m"] is not None
    assert ended < 10, ended


def test_a_node_that_dies_before_it_is_ready_is_one_line_and_a_setup_error(tmp_path):
    """Before the run flies a node's death is a setup failure: `UpError` (exit 2),
    one line naming the node, its exit code and its last stderr line."""
    from hil.up import Launch, UpError, run_up

    fake = tmp_path / "python"
    fake.write_text('#!/bin/sh\necho "noise" >&2\necho "node broke: no GPU" >&2\nexit 3\n')
    fake.chmod(0o755)
    scenario = Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "fixture-hop.toml"
    for lockstep in (False, True):
        launch = Launch(scenario=str(scenario), ready_timeout_s=20.0, grace_s=2.0)
        work = tmp_path / f"run-{lockstep}"
        work.mkdir()
        with pytest.raises(UpError) as info:
            run_up(launch, lockstep=lockstep, work_dir=work, python=str(fake))
        message = str(info.value)
        assert "\n" not in message
        assert message.startswith("hil up: node "), message
        assert "exited with 3 before it was ready: node broke: no GPU" in message
        # The stall watch, begun before the ready check, stopped with the failure: its
        # own heartbeat's thread (and Zenoh session) does not outlive the run.
        beats = [t for t in threading.enumerate() if t.name == "hil-up-selfbeat"]
        assert not beats, beats
