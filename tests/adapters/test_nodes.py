"""The adapters as real OS processes over loopback Zenoh, and ``hil up``."""

from __future__ import annotations

import itertools
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport
from hil.bus.keys import liveliness_pattern
from hil.cli import main as hil_main
from hil.msgs import decode, encode, header, new, stamp_ns
from hil.nodes import load_adapter
from hil.up import LaunchError, parse_launch

from ..json_contract import check_documented
from .node_helpers import (
    WAIT_S,
    fail_with_stderr,
    group_gone,
    kill_group,
    listening_peer,
    start_node,
    wait_matched,
)

NODES = {
    "dji-bridge": "dji_bridge",
    "virtual-camera": "virtual_camera",
    "jetson-runner": "jetson_runner",
}


@pytest.fixture(scope="module")
def zenoh_ok():
    """Skip when Zenoh cannot open a loopback session here."""
    try:
        bus = ZenohTransport(ZenohConfig.loopback(0), node="probe")
    except SessionError as exc:
        pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
    bus.close()


def test_the_adapters_import_as_hil_adapters_whether_installed_or_not():
    for module in NODES.values():
        mod = load_adapter(module)
        assert mod.__name__ == f"hil_adapters.{module}"
        assert callable(mod.main)
        assert callable(mod.cli)


def test_the_runner_picks_a_torch_device_only_for_a_network(tmp_path):
    import numpy as np

    from hil.policy.baseline import BaselinePolicy
    from hil.policy.network import MlpParams, MlpPolicy
    from hil.policy.torch_policy import TorchMlpPolicy

    runner = load_adapter("jetson_runner")
    base = BaselinePolicy()
    assert runner.network_device(base) == (base, "none", "the policy has no neural-network part")
    rng = np.random.default_rng(0)
    sizes = (3, 16, 12)
    params = MlpParams(
        tuple(rng.normal(size=(a, b)).astype(np.float32) for a, b in itertools.pairwise(sizes)),
        tuple(np.zeros(b, np.float32) for b in sizes[1:]),
    )
    mlp = MlpPolicy(params)
    policy, device, note = runner.network_device(mlp)
    assert device in ("cpu", "cuda")
    assert "torch" in note
    # On a CPU the numpy network is kept; on a GPU torch runs it, with the same choices.
    assert (policy is mlp) == (device == "cpu")
    on_cpu = TorchMlpPolicy(params, "cpu")
    for obs in rng.uniform(-1, 1, (50, 3)).tolist():
        assert on_cpu.act(obs) == mlp.act(obs)


def test_every_node_becomes_ready_and_stops_cleanly_on_sigterm(zenoh_ok, tmp_path):
    procs: dict[str, subprocess.Popen[bytes]] = {}
    try:
        with listening_peer() as (bus, port):
            for name in NODES:
                report = tmp_path / f"{NODES[name]}.json"
                procs[name] = start_node(name, port, "--report", str(report))
            if not bus.wait_for_nodes(NODES.values(), WAIT_S):
                missing = set(NODES.values()) - bus.alive_nodes()
                for name, proc in procs.items():
                    if NODES[name] in missing:
                        fail_with_stderr(proc, f"{NODES[name]} never announced itself")
        for proc in procs.values():
            os.killpg(proc.pid, signal.SIGTERM)
        for name, proc in procs.items():
            _, err = proc.communicate(timeout=WAIT_S)
            assert proc.returncode == 0, (name, err.decode())
            assert not Path(f"/proc/{proc.pid}").exists()
            assert group_gone(proc.pid), f"{name} left a process behind"
            report = json.loads((tmp_path / f"{NODES[name]}.json").read_text())
            assert report["node"] == NODES[name]
    finally:
        for proc in procs.values():
            kill_group(proc)


def test_the_bridge_hovers_once_commands_stop_arriving(zenoh_ok, tmp_path):
    """Judged on the bridge's clock: its states' stamps against its report's arrival
    time of the last command, not on when this test heard them."""
    states = []
    lock = threading.Lock()
    report = tmp_path / "bridge.json"

    def on_state(sample):
        msg = decode(sample.data, topics.TOPIC_TYPES[topics.UAV_STATE])
        with lock:
            states.append(msg)

    proc = None
    try:
        with listening_peer() as (bus, port):
            bus.subscribe(topics.UAV_STATE, topics.TOPIC_TYPES[topics.UAV_STATE], on_state)
            fc_type = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
            pub = bus.publisher(topics.FLIGHT_CONTROL, fc_type)
            proc = start_node(
                "dji-bridge", port, "--scenario", "linear", "--seed", "0", "--report", str(report)
            )
            wait_matched(pub, proc, "the bridge never subscribed to the flight commands")
            deadline = time.monotonic() + WAIT_S
            while not states and time.monotonic() < deadline:
                time.sleep(0.01)
            assert states, "no state from the bridge"
            # Forward at 1 m/s (VELOCITY + BODY: roll is forward) for 1 s at 10 Hz.
            for _ in range(10):
                cmd = new(
                    fc_type,
                    header=header(0, "base_link"),
                    roll=1.0,
                    roll_pitch_mode=1,  # VELOCITY
                    yaw_mode=1,  # ANGULAR_VELOCITY
                    coordinate_system=1,  # BODY
                )
                pub.publish(encode(cmd, fc_type), 0)
                time.sleep(0.1)
            # The last command arrives after the newest state heard now: wait for 2 s
            # of the bridge's stream time after that (0.5 s timeout + the settling).
            with lock:
                heard_ns = stamp_ns(states[-1].header)
            deadline = time.monotonic() + WAIT_S
            while time.monotonic() < deadline:
                with lock:
                    if stamp_ns(states[-1].header) >= heard_ns + 2_000_000_000:
                        break
                time.sleep(0.01)
        os.killpg(proc.pid, signal.SIGTERM)
        proc.communicate(timeout=WAIT_S)
        assert proc.returncode == 0
    finally:
        if proc is not None:
            kill_group(proc)
    last_ns = json.loads(report.read_text())["last_command_ns"]
    with lock:
        by_stamp = sorted(states, key=lambda m: stamp_ns(m.header))
    fresh = [m for m in by_stamp if last_ns - 500_000_000 <= stamp_ns(m.header) <= last_ns]
    hovering = [m for m in by_stamp if stamp_ns(m.header) > last_ns + 510_000_000]
    assert max(math.hypot(m.velocity.x, m.velocity.y) for m in fresh) > 0.5
    assert not any(m.hovering_timeout for m in fresh)
    assert stamp_ns(hovering[-1].header) - last_ns >= 1_500_000_000
    assert all(m.hovering_timeout for m in hovering)
    assert math.hypot(hovering[-1].velocity.x, hovering[-1].velocity.y) < 0.05


def wait_for_publisher(bus, proc, node: str, mangled_topic: str) -> None:
    """Until ``node``'s publisher on a topic (its rmw_zenoh liveliness token, which
    comes over the link that carries our subscription to it) is visible."""
    pattern = liveliness_pattern(bus.domain_id, "MP", node)
    deadline = time.monotonic() + WAIT_S
    while True:
        replies = bus.session.liveliness().get(pattern, timeout=0.5)
        keys = [str(r.ok.key_expr) for r in replies if r.ok is not None]
        if any(mangled_topic in key for key in keys):
            return
        if proc.poll() is not None or time.monotonic() >= deadline:
            fail_with_stderr(proc, f"{node} never declared its publisher on {mangled_topic}")
        time.sleep(0.01)


def test_a_frame_the_camera_never_rendered_is_a_gap_it_reports_not_a_transport_loss(
    zenoh_ok, tmp_path
):
    """The test is the bridge: states 0, 1, 2, 5, 6 reach a real camera process."""
    from hil.bus import LossCounter
    from hil.core.schedule import frame_stamp_ns
    from hil.record import uav_state_message
    from hil.sim.scenario import load_scenario
    from hil.sim.world import World
    from hil.up import transport_lost

    report = tmp_path / "camera.json"
    seqs: list[int] = []
    loss = LossCounter()
    lock = threading.Lock()

    def on_image(sample):
        with lock:
            seqs.append(sample.attachment.seq)
            loss.observe(sample.attachment)

    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    world = World(load_scenario("linear"), 0)
    proc = None
    try:
        with listening_peer() as (bus, port):
            for topic in (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW):  # JPEG or raw
                bus.subscribe(topic, topics.TOPIC_TYPES[topic], on_image)
            pub = bus.publisher(topics.UAV_STATE, state_type)
            proc = start_node(
                "virtual-camera", port, "--scenario", "linear", "--seed", "0",
                "--report", str(report),
            )  # fmt: skip
            wait_matched(pub, proc, "the camera never subscribed to the state")
            wait_for_publisher(bus, proc, "virtual_camera", "%camera%image")
            for n in (0, 1, 2, 5, 6):  # 3 and 4 never reach it: superseded, in effect
                stamp = frame_stamp_ns(n, 30)
                world.advance_to(stamp)
                pub.publish(encode(uav_state_message(world.state, n, stamp), state_type), stamp)
                deadline = time.monotonic() + WAIT_S
                while time.monotonic() < deadline and (not seqs or seqs[-1] != n + 1):
                    time.sleep(0.01)
            os.killpg(proc.pid, signal.SIGTERM)
            proc.communicate(timeout=WAIT_S)
        camera = json.loads(report.read_text())
    finally:
        if proc is not None:
            kill_group(proc)
    assert seqs == [1, 2, 3, 6, 7]  # rmw_zenoh numbering: frame n is n + 1
    assert camera["frames_skipped"] == 2
    assert camera["frames_published"] == 5
    gaps = loss.lost_total
    assert gaps == 2
    assert transport_lost({"frames_lost": gaps}, camera) == 0
    assert transport_lost({"frames_lost": gaps + 1}, camera) == 1  # one more: the wire's


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("[run]\nsede = 1\n", "unknown key 'sede'"),
        ("[nodes.camera]\n", "unknown node 'camera'"),
        ("[nodes.dji_bridge]\nstate_hz = 'fast'\n", "state_hz"),
        ("[run\n", "valid TOML"),
        ("[other]\n", "unknown section"),
    ],
)
def test_a_malformed_launch_file_is_one_error_line_and_exit_2(tmp_path, capsys, text, needle):
    path = tmp_path / "launch.toml"
    path.write_text(text)
    assert hil_main(["up", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: launch file")
    assert needle in err
    assert err.count("\n") == 1


def test_a_launch_file_sets_scenario_seed_and_node_options():
    launch = parse_launch(
        '[run]\nscenario = "linear"\nseed = 3\n'
        '[nodes.jetson_runner]\nfps = 8\ngeometry = "exact"\n'
        '[nodes.dji_bridge]\nlisten = ["tcp/127.0.0.1:7999"]\n'
    )
    assert (launch.scenario, launch.seed) == ("linear", 3)
    assert launch.nodes["jetson_runner"].values == {"fps": 8, "geometry": "exact"}
    assert launch.node_options("jetson_runner")[:4] == ["--fps", "8", "--policy", "baseline"]
    assert launch.node_options("jetson_runner")[4:6] == ["--geometry", "exact"]
    assert launch.nodes["dji_bridge"].listen == ("tcp/127.0.0.1:7999",)
    with pytest.raises(LaunchError, match="listen"):
        parse_launch('[nodes.dji_bridge]\nlisten = ["tcp/nohost"]\n')
    more = parse_launch(
        "[nodes.dji_bridge]\nresend_hz = 25\n"
        '[nodes.virtual_camera]\nsource = "video:clip.avi"\nrate = 2\n'
    )
    assert more.node_options("dji_bridge") == ["--resend-hz", "25.0"]
    assert more.node_options("virtual_camera") == ["--source", "video:clip.avi", "--rate", "2.0"]


def test_hil_up_lands_a_moving_platform_scenario_inside_the_target(zenoh_ok):
    # The short complete landing on a moving platform (5 s of stream time): the same
    # live path as linear's 22 s, at a fraction of the suite's time.
    fixture = str(Path(__file__).resolve().parents[2] / "fixtures/scenarios/fixture-hop.toml")
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "up", "--scenario", fixture, "--json"],
        capture_output=True,
        text=True,
        timeout=150,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    check_documented(out)
    land_keys = {
        "scenario", "seed", "landed", "inside_target", "on_platform", "deviation_m",
        "time_s", "frames_processed", "target_lost_frames", "digest",
    }  # fmt: skip
    assert land_keys <= out.keys()
    assert out["landed"]
    assert out["inside_target"]
    # The runner kept its rate over the landing's stream time (the bridge's clock): at
    # least half of 8 FPS even on a loaded machine, and the flight was a real one.
    assert out["time_s"] > 3.0
    assert out["frames_processed"] >= 0.5 * 8 * out["time_s"]
    assert len(out["digest"]) == 64
    assert out["frames_lost"] == 0
    assert out["device"] == "none"  # the baseline has no network: torch is not imported
