"""Across hosts (issue 4, item 9): each adapter in its own network namespace, over veth.

The three nodes run as ``hil node`` processes, each in a namespace of its own joined
by veth links to a Linux bridge in a fourth (`netns_helpers.Lab`: 10.77.0.0/24,
private to the lab). Zenoh endpoints are the veth addresses (``tcp/10.77.0.N:7447``),
multicast scouting off (the nodes' default), and each host has a /dev/shm of its own
so that Zenoh's shared-memory transport cannot carry the frames: the only way between
the nodes is the links. A watcher in the hub namespace (the test process cannot reach
the lab's network) collects the touchdown report. The test skips, saying why, where
namespaces cannot be made (not root, no ``ip``, no permission); the namespaces are
deleted in the fixture's finalizer, also on failure.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hil.up import transport_lost

from .netns_helpers import (
    NODE_HOSTS,
    Lab,
    existing_namespaces,
    netns_unavailable,
    node_command,
    watch_command,
)

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
SEED = 7
#: Wall-clock limit for the landing: the scenario times out at 20 s stream time;
#: the rest is for three interpreters importing numpy, OpenCV, Zenoh and torch.
LANDING_WALL_S = 120.0
#: A 1280x720 JPEG of the fixture scene is about 28 kB; frames crossed the runner's
#: link only if its veth received at least this much per frame (through Zenoh's
#: shared memory, had the hosts shared a /dev/shm, it took under 1 kB a frame).
MIN_FRAME_BYTES = 10_000


@pytest.fixture
def lab():
    """A fresh lab of namespaces, deleted afterwards whatever happened."""
    reason = netns_unavailable()
    if reason is not None:
        pytest.skip(f"network namespaces unavailable: {reason}")
    made = Lab.create()
    try:
        yield made
    finally:
        made.destroy()


def tail(path: Path) -> str:
    return path.read_text(errors="replace")[-1500:] if path.exists() else "(no stderr)"


def test_destroy_removes_the_namespaces_and_kills_what_runs_in_them(lab):
    names = set(lab.namespaces.values())
    assert names <= existing_namespaces()
    assert all(name.startswith(f"hil-{os.getpid()}-") for name in names)
    # A process started outside `Lab.start` (so `stop` does not know it) still dies.
    stray = subprocess.Popen([*lab.exec_prefix("runner"), "sleep", "60"], start_new_session=True)
    deadline = time.monotonic() + 10
    while stray.pid not in lab.pids("runner") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert stray.pid in lab.pids("runner")
    lab.destroy()
    assert stray.wait(timeout=10) == -signal.SIGKILL
    assert not names & existing_namespaces()
    assert lab.namespaces == {}
    lab.destroy()  # idempotent: the fixture's finalizer calls it again


def test_the_namespaces_see_only_the_lab(lab):
    # Each node host has lo and its veth end, nothing of the host's network.
    for host in ("bridge", "camera", "runner"):
        out = subprocess.run(
            [*lab.exec_prefix(host), "ip", "-j", "addr"], capture_output=True, text=True, check=True
        ).stdout
        addrs = {a["ifname"]: [i["local"] for i in a["addr_info"]] for a in json.loads(out)}
        assert set(addrs) == {"lo", "eth0"}
        assert lab.address(host) in addrs["eth0"]


def test_the_adapters_land_over_veth_links_each_in_its_own_namespace(lab, tmp_path):
    touchdown = tmp_path / "touchdown.json"
    watcher = lab.start("hub", watch_command(lab, touchdown, LANDING_WALL_S), tmp_path / "w.err")
    nodes: dict[str, subprocess.Popen[bytes]] = {}
    for node, (name, host) in NODE_HOSTS.items():
        cmd = node_command(
            lab, node, scenario=str(SCENARIO), seed=SEED, report=tmp_path / f"{name}.json"
        )
        nodes[name] = lab.start(host, cmd, tmp_path / f"{name}.err")
    deadline = time.monotonic() + LANDING_WALL_S
    while watcher.poll() is None and time.monotonic() < deadline:
        for name, proc in nodes.items():
            assert proc.poll() is None, f"{name} exited with {proc.returncode}: " + tail(
                tmp_path / f"{name}.err"
            )
        time.sleep(0.2)
    assert watcher.returncode == 0, "no touchdown report: " + tail(tmp_path / "w.err")
    runner_rx, _ = lab.link_bytes("runner")
    lab.stop()
    for name, proc in nodes.items():
        assert proc.returncode == 0, f"{name} exited with {proc.returncode}: " + tail(
            tmp_path / f"{name}.err"
        )
    report = json.loads(touchdown.read_text())
    bridge = json.loads((tmp_path / "dji_bridge.json").read_text())
    runner = json.loads((tmp_path / "jetson_runner.json").read_text())
    camera = json.loads((tmp_path / "virtual_camera.json").read_text())
    assert report["landed"], report
    assert not report["timed_out"], report
    assert bridge["landed"]
    assert bridge["deviation_m"] == report["deviation_m"]
    assert runner["final_phase"] == "LANDED"
    assert runner["frames_processed"] > 20, runner
    # Nothing lost on the links; a frame the loaded camera never rendered is no loss
    # (CI once saw one: a state superseded while a frame was being drawn).
    assert transport_lost(runner, camera) == 0, (runner, camera)
    # Exact, not a timing bound: a frame is late only when it arrives after a newer one
    # was processed, and the camera's frames come in order over one reliable link (peer
    # mode routes nothing through a third peer). A loaded runner supersedes frames.
    assert runner["frames_late"] == 0, runner
    assert bridge["commands"] >= 2 * runner["frames_processed"] - 2, (bridge, runner)
    # The frames went over the runner's veth link: that is the only way in.
    assert runner["frames_received"] <= camera["frames_published"]
    assert runner_rx >= runner["frames_received"] * MIN_FRAME_BYTES, (runner_rx, runner)


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
