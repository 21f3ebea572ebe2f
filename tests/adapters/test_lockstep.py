"""``hil up --lockstep``: three processes over Zenoh, step for step like ``hil land``."""

from __future__ import annotations

import json
import os
import pty
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hil import topics
from hil.bus import SessionError, ZenohConfig, ZenohTransport
from hil.bus.clock import ACK_TOPIC, decision_frame, decode_ack, is_decision_frame
from hil.cli import main
from hil.core.controller import Phase
from hil.core.schedule import frame_stamp_ns
from hil.log.reader import open_log
from hil.msgs import decode, stamp_ns
from hil.up import Launch, UpError, run_up

from ..json_contract import check_documented

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
SHORT = """\
name = "linear-short"
description = "linear, cut off by a 2 s timeout (the timeout path)"

[platform]
motion = "linear"

[run]
seed = 3
timeout_s = 2.0
"""


@pytest.fixture(scope="module")
def zenoh_ok():
    """Skip when Zenoh cannot open a loopback session here."""
    try:
        bus = ZenohTransport(ZenohConfig.loopback(0), node="probe")
    except SessionError as exc:
        pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
    bus.close()


def hil_json(*args: str, drawn: list[str] | None = None) -> dict[str, object]:
    """Run ``hil ARGS --json``.

    With ``drawn``, stderr is a pseudo-terminal, and what was drawn on it (the
    progress bar) is appended to ``drawn``.
    """
    master = slave = -1
    if drawn is not None:
        master, slave = pty.openpty()
        chunks: list[bytes] = []
        reader = threading.Thread(target=_drain, args=(master, chunks), daemon=True)
        reader.start()
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", *args, "--json"],
        stdout=subprocess.PIPE,
        stderr=slave if drawn is not None else subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
        cwd=ROOT,
    )
    if drawn is not None:
        os.close(slave)
        reader.join(timeout=5)
        os.close(master)
        drawn.append(b"".join(chunks).decode("utf-8", "replace"))
    assert proc.stdout, proc.stderr
    out: dict[str, object] = json.loads(proc.stdout)
    check_documented(out)
    return out


def _drain(fd: int, chunks: list[bytes]) -> None:
    while True:
        try:
            data = os.read(fd, 65536)
        except OSError:  # the terminal's other end closed
            return
        if not data:
            return
        chunks.append(data)


def test_the_decision_frames_are_the_newest_frame_at_each_tick():
    ticks = {decision_frame(k) for k in range(200)}
    assert {n for n in range(700) if is_decision_frame(n)} == {n for n in ticks if n < 700}
    for k in range(200):
        n = decision_frame(k)
        assert frame_stamp_ns(n, 30) <= k * 125_000_000 < frame_stamp_ns(n + 1, 30)


@pytest.mark.parametrize("which", ["fixture-hop (JPEG, lands)", "linear-short (raw, timeout)"])
def test_a_lockstep_run_has_the_digest_of_hil_land(zenoh_ok, tmp_path, capsys, which):
    if which.startswith("fixture"):
        scenario = str(FIXTURE)
    else:
        scenario = str(tmp_path / "short.toml")
        Path(scenario).write_text(SHORT, encoding="utf-8")
    # hil land in process (the same command; its process is not what is compared).
    assert main(["land", "--scenario", scenario, "--json"]) in (0, 1)
    land = json.loads(capsys.readouterr().out)
    # On a terminal, so that the progress bar follows the run, and served to Foxglove
    # (the launcher subscribes to every topic): neither may change the run.
    drawn: list[str] = []
    live = ("--foxglove", "127.0.0.1:0")
    up = hil_json("up", "--lockstep", "--scenario", scenario, *live, drawn=drawn)
    assert up["mode"] == "lockstep"
    assert up["digest"] == land["digest"]
    timeout = "20.0" if which.startswith("fixture") else "2.0"
    assert f"/{timeout} s" in drawn[0]  # simulated time against the scenario's timeout
    assert any(phase.name in drawn[0] for phase in Phase)
    assert "Foxglove live view on ws://127.0.0.1:" in drawn[0]
    for key in ("landed", "inside_target", "time_s", "frames_processed", "final_phase"):
        assert up[key] == land[key], key
    assert up["deviation_m"] == land["deviation_m"]
    assert up["frames_lost"] == 0
    assert land["landed"] is which.startswith("fixture")


#: ``[pipeline]`` tables flown by hil land and hil up --lockstep (issue 32).
KNOBS = {
    "process 300 ms": ("process_latency_ms = 300\n", 300),
    "drawn, drops, 6 FPS": (
        'camera_latency_ms = {dist = "normal", mean = 80, sd = 30}\n'
        'process_latency_ms = {dist = "lognormal", mean = 60, sd = 20}\n'
        "command_latency_ms = 40\nframe_drop_rate = 0.1\nprocessed_fps = 6\n",
        40,
    ),
}


@pytest.mark.parametrize("which", list(KNOBS))
def test_a_lockstep_run_with_pipeline_knobs_has_the_digest_of_hil_land(
    zenoh_ok, tmp_path, capsys, which
):
    table, least_ms = KNOBS[which]
    scenario = tmp_path / "knobs.toml"
    scenario.write_text(FIXTURE.read_text(encoding="utf-8") + "\n[pipeline]\n" + table)
    assert main(["land", "--scenario", str(scenario), "--json"]) in (0, 1)
    land = json.loads(capsys.readouterr().out)
    log = tmp_path / "up.mcap"
    up = hil_json("up", "--lockstep", "--scenario", str(scenario), "--record", str(log))
    assert up["digest"] == land["digest"]
    for key in ("landed", "inside_target", "time_s", "frames_processed", "deviation_m"):
        assert up[key] == land[key], key
    assert land["landed"]
    # The recording: the bridge's acks say when each frame's commands acted.
    with open_log(log) as reader:
        acks = [decode_ack(m.data) for m in reader.messages(topics=[ACK_TOPIC])]
        kind = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
        flights = [decode(m.data, kind) for m in reader.messages(topics=[topics.FLIGHT_CONTROL])]
    captured = {int(f.frame_seq): stamp_ns(f.header) for f in flights}
    acted = {a.frame: a.act_ns for a in acks if a.node == "dji_bridge" and a.act_ns >= 0}
    assert len(captured) == land["frames_processed"]
    assert set(acted) <= set(captured)
    assert len(acted) >= len(captured) - 1  # the last may be cut off by the touchdown
    lags = [acted[n] - captured[n] for n in acted]
    assert min(lags) >= least_ms * 1_000_000, min(lags)


def test_a_lockstep_run_does_not_advance_while_a_node_is_missing(zenoh_ok, tmp_path):
    # The timeout also bounds the two started nodes' own start-up (1-2 s here; a
    # start-up past it fails the test, naming the started nodes, never passes it).
    launch = Launch(scenario=str(FIXTURE), ready_timeout_s=5.0, grace_s=3.0)
    t0 = time.monotonic()
    with pytest.raises(UpError) as info:
        run_up(launch, lockstep=True, nodes=("dji_bridge", "virtual_camera"), work_dir=tmp_path)
    message = str(info.value)
    assert "\n" not in message
    assert "not ready" in message
    assert "jetson_runner" in message
    assert time.monotonic() - t0 < 30
    bridge = json.loads((tmp_path / "dji_bridge.json").read_text())
    camera = json.loads((tmp_path / "virtual_camera.json").read_text())
    assert bridge["states_published"] == 0
    assert bridge["commands"] == 0
    assert camera["frames_published"] == 0
