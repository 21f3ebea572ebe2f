"""Supervision: no node outlives ``hil up``, and a stalled node fails the run.

Real ``hil up`` processes on loopback. A watcher session of the test's own, which
``hil up --connect`` joins, says when the loop is flying (the runner's first
command), so the faults come at a known moment and not after a guessed sleep.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port
from hil.log.reader import open_log
from hil.up.supervisor import StallWatch

from ..json_contract import check_documented

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"


def _hil() -> str:
    """The installed ``hil`` script (its folder, not the working directory, is on its path)."""
    found = shutil.which("hil", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip("no hil script beside this Python")
    return found


def _children(pid: int) -> dict[int, str]:
    """PID -> command line of the processes whose parent is ``pid``."""
    found: dict[int, str] = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        # The parent PID is the 2nd field after the command name in parentheses.
        if int(stat.rpartition(")")[2].split()[1]) == pid:
            found[int(entry.name)] = cmdline
    return found


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rpartition(")")[2].split()[0] != "Z"


class _Watcher:
    """A session hil up connects to; records when the runner's first command passed."""

    def __init__(self) -> None:
        self.port = free_loopback_port()
        try:
            self.bus = ZenohTransport(ZenohConfig.loopback(self.port), node="watcher")
        except SessionError as exc:
            pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
        self.flying = threading.Event()
        topic = topics.FLIGHT_CONTROL
        self.bus.subscribe(topic, topics.TOPIC_TYPES[topic], lambda _: self.flying.set())

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    def close(self) -> None:
        self.bus.close()


@pytest.fixture
def watcher():
    w = _Watcher()
    yield w
    w.close()


def test_the_stall_watch_reports_a_silence_past_its_limit_once_with_its_length():
    watch = StallWatch({"dji_bridge": 0.5, "jetson_runner": 0.5}, clock=lambda: 0.0)
    for i in range(10):  # 30 Hz, then 0.9 s of silence, then 30 Hz again
        watch.beat("dji_bridge", i / 30)
        watch.beat("jetson_runner", i / 30)
    assert watch.check(0.3 + 0.45) == []  # within the limit: nothing
    (ongoing,) = [s for s in watch.check(1.0) if s.node == "dji_bridge"]
    assert ongoing.ongoing
    assert ongoing.at_s == pytest.approx(0.3)
    assert all(s.node != "dji_bridge" for s in watch.check(1.1))  # reported once
    watch.beat("dji_bridge", 1.2)
    stalls = watch.finish(1.25)
    bridge = [s for s in stalls if s.node == "dji_bridge"]
    assert [(s.at_s, s.length_s, s.ongoing) for s in bridge] == [pytest.approx((0.3, 0.9, False))]
    # The runner never came back: still silent at the end.
    runner = [s for s in stalls if s.node == "jetson_runner"]
    assert len(runner) == 1
    assert runner[0].ongoing
    assert runner[0].length_s == pytest.approx(0.95)
    watch.beat("dji_bridge", 5.0)  # after finish nothing counts
    assert watch.finish(5.0) == stalls


def test_killing_hil_up_takes_every_node_with_it_even_with_a_hil_folder_in_the_cwd(
    tmp_path, watcher
):
    # A folder named hil in the working directory (the parent of a checkout) that
    # would break any child importing it instead of the installed package.
    (tmp_path / "hil").mkdir()
    (tmp_path / "hil" / "__init__.py").write_text("raise ImportError('the wrong hil')\n")
    proc = subprocess.Popen(
        [_hil(), "up", "--scenario", str(FIXTURE), "--connect", watcher.endpoint],
        cwd=tmp_path,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        if not watcher.flying.wait(90):
            proc.kill()
            pytest.fail(f"the loop never flew: {proc.communicate()[1].decode()[-2000:]}")
        nodes = {pid: cmd for pid, cmd in _children(proc.pid).items() if " -m hil.nodes " in cmd}
        assert len(nodes) == 3, nodes
        os.kill(proc.pid, signal.SIGKILL)
        killed = time.monotonic()
        proc.wait(10)
        gone: dict[int, float] = {}
        while len(gone) < len(nodes) and time.monotonic() - killed < 10:
            for pid in nodes:
                if pid not in gone and not _alive(pid):
                    gone[pid] = time.monotonic() - killed
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            proc.kill()
    left = {nodes[pid] for pid in nodes if pid not in gone}
    assert not left, f"nodes outlived hil up: {left}"
    # Each stops on its own (parent-death signal) well within the 0.5 s grace plus
    # a loaded machine's scheduling; the figure is measured, not judged, in the note.
    assert max(gone.values()) < 5.0, gone


def test_a_bridge_stalled_by_sigstop_fails_the_run_and_is_marked_in_json_and_log(tmp_path, watcher):
    log = tmp_path / "run.mcap"
    argv = [_hil(), "up", "--scenario", str(FIXTURE), "--connect", watcher.endpoint, "--json"]
    proc = subprocess.Popen(
        [*argv, "--record", str(log)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        if not watcher.flying.wait(90):
            proc.kill()
            pytest.fail(f"the loop never flew: {proc.communicate()[1][-2000:]}")
        (bridge,) = [pid for pid, cmd in _children(proc.pid).items() if "dji-bridge" in cmd]
        os.kill(bridge, signal.SIGSTOP)
        time.sleep(1.5)  # the fault's length, not a synchronisation
        os.kill(bridge, signal.SIGCONT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    result = json.loads(out)
    stalls = [s for s in result["stalls"] if s["node"] == "dji_bridge"]
    assert len(stalls) == 1, result["stalls"]
    assert stalls[0]["topic"] == topics.UAV_STATE
    assert 1.2 <= stalls[0]["length_s"] <= 5.0, stalls
    assert "hil up: stall: dji_bridge silent" in err
    with open_log(log) as recorded:
        marked = json.loads(recorded.metadata["hil_supervision"]["stalls"])
        lag = json.loads(recorded.metadata["hil_supervision"]["launcher_lag"])
    assert marked == result["stalls"]
    assert lag == result["launcher_lag"]  # the launcher's own blind spans, beside them


def test_hil_up_itself_stopped_is_its_own_lag_not_the_nodes_stall(watcher):
    # hil up SIGSTOPped: its nodes fly on, its watch is blind; every heartbeat comes
    # late at once. That is the launcher's lag, never "node X stalled". `linear` flies
    # 22 s: the stop lands mid-flight even when the watcher hears the first command late
    # (it hears the nodes only once they link to it directly; the launcher routes nothing).
    # The watch starts before the nodes are ready, so a stop soon after the first command
    # is inside it (it once started after them and missed a stop there, 3 runs in 6).
    argv = [_hil(), "up", "--scenario", "linear", "--connect", watcher.endpoint, "--json"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if not watcher.flying.wait(90):
            proc.kill()
            pytest.fail(f"the loop never flew: {proc.communicate()[1][-2000:]}")
        os.kill(proc.pid, signal.SIGSTOP)
        time.sleep(1.5)  # the lag's length, not a synchronisation
        os.kill(proc.pid, signal.SIGCONT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.kill()
    result = json.loads(out)
    assert check_documented(result).name == "hil-up"
    assert result["stalls"] == [], result["stalls"]
    lag = result["launcher_lag"]
    assert lag["through_bus"], lag
    unwatched = [s for s in lag["blind"] if s["unwatched"]]
    assert len(unwatched) == 1, lag
    assert 1.3 <= unwatched[0]["length_s"] <= 5.0, lag
    assert {s["node"] for s in lag["excused"]} >= {"dji_bridge", "virtual_camera"}, lag
    # The stall verdict is unknown for that span: the run fails, saying why.
    assert proc.returncode == 1, err
    assert any(r.startswith("hil up could not watch from t=") for r in result["reasons"])
    assert not any(" stalled: " in r for r in result["reasons"]), result["reasons"]
    assert "hil up: fell behind: could not watch" in err
    assert "hil up: stall:" not in err
