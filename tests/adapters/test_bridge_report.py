"""The bridge's report is a documented ``hil-bridge-report``, and ``hil verdict`` judges it.

A lockstep ``hil up`` leaves the bridge's report in its work folder: it validates
against docs/json.md and ``hil verdict`` passes it (exit 0). A bridge started by hand
(``hil node dji-bridge``) hears commands from publishers on loopback, written with a
raw Zenoh ``put`` so the key's type hash is the test's to choose: ``TypeHashNotSupported``
is accepted (docs/wire.md), another hash is refused as ``type_hash``, a second
publisher as ``publisher``, each counted by publisher; a gap in the runner's commands
is a stall; ``hil verdict`` fails that report naming the other publishers (exit 1).
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import pytest

from hil import topics
from hil.bus.attachment import encode_attachment
from hil.bus.keys import TYPE_HASH_NOT_SUPPORTED, topic_key
from hil.cli import main as hil_main
from hil.msgs import encode, header, new
from hil.results.bridge_report import read_bridge_report
from hil.up import Launch, run_up

from ..json_contract import check_documented, contracts
from .node_helpers import WAIT_S, kill_group, listening_peer, start_node, wait_matched
from .test_nodes import zenoh_ok  # noqa: F401 (a fixture)

ROOT = Path(__file__).resolve().parents[2]
FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
FC_TYPE = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]


@pytest.mark.usefixtures("zenoh_ok")
def test_a_hil_up_bridge_report_is_documented_and_hil_verdict_passes_it(tmp_path, capsys):
    result, _ = run_up(Launch(scenario=str(FIXTURE)), lockstep=True, work_dir=tmp_path)
    path = tmp_path / "dji_bridge.json"
    report = json.loads(path.read_text())
    check_documented(report)
    assert report["landed"]
    assert result.inside_target
    by_publisher = report["commands_by_publisher"]
    assert set(by_publisher) == set(report["runner_gids"].values())
    assert all(p["runner"] and p["rejected"] == {} for p in by_publisher.values())
    assert sum(p["accepted"] for p in by_publisher.values()) == report["commands_accepted"]
    assert report["stalls"] == []
    capsys.readouterr()
    assert hil_main(["verdict", str(path)]) == 0
    out = capsys.readouterr().out
    assert "landed inside the target" in out
    assert out.rstrip().endswith("verdict  PASS")


def _command(seq: int) -> bytes:
    cmd = new(FC_TYPE, header=header(0, "base_link"), roll_pitch_mode=1, yaw_mode=1)
    cmd.frame_seq = seq
    return encode(cmd, FC_TYPE)


@pytest.mark.usefixtures("zenoh_ok")
def test_a_hand_launched_bridge_counts_each_publisher_and_hil_verdict_fails_it(tmp_path, capsys):
    path = tmp_path / "bridge.json"
    ours = topic_key(topics.FLIGHT_CONTROL, FC_TYPE)
    unsupported = ours.rsplit("/", 1)[0] + "/" + TYPE_HASH_NOT_SUPPORTED
    foreign = ours.rsplit("/", 1)[0] + "/RIHS01_" + "ab" * 32
    runner, other, stranger = bytes(range(16)), bytes([7] * 16), bytes([9] * 16)
    proc = None
    try:
        with listening_peer() as (bus, port):
            probe = bus.publisher(topics.FLIGHT_CONTROL, FC_TYPE)  # sends nothing
            proc = start_node("dji-bridge", port, "--scenario", "linear", "--report", str(path))
            wait_matched(probe, proc, "the bridge never subscribed to the flight commands")
            session = bus._session  # a raw put: the key's hash is ours to choose
            seq = 0

            def put(key: str, gid: bytes, n: int) -> None:
                session.put(key, _command(n), attachment=encode_attachment(n, time.time_ns(), gid))

            for burst in range(2):  # 10 Hz, then a 1 s gap (the runner's limit is 0.5 s)
                for _ in range(5):
                    seq += 1
                    put(unsupported, runner, seq)
                    time.sleep(0.1)
                if burst == 0:
                    time.sleep(1.0)
            for n in range(1, 4):
                put(foreign, stranger, n)  # another definition of FlightControl
                put(ours, other, n)  # hil's own hash, but not the runner
            time.sleep(0.5)
        os.killpg(proc.pid, signal.SIGTERM)
        proc.communicate(timeout=WAIT_S)
        assert proc.returncode == 0
    finally:
        if proc is not None:
            kill_group(proc)
    report = read_bridge_report(path)
    check_documented(report)
    by_publisher = report["commands_by_publisher"]
    assert by_publisher[runner.hex()] == {
        "accepted": 10,
        "rejected": {},
        "runner": True,
        "topics": [topics.FLIGHT_CONTROL],
    }
    assert by_publisher[stranger.hex()]["rejected"] == {"type_hash": 3}
    assert by_publisher[other.hex()]["rejected"] == {"publisher": 3}
    assert report["commands_rejected"]["type_hash"] == 3
    assert report["commands_rejected"]["publisher"] == 3
    assert report["commands_accepted"] == 10
    stalls = [s for s in report["stalls"] if s["node"] == "jetson_runner"]
    assert stalls
    assert stalls[0]["length_s"] >= 0.9
    assert stalls[0]["topic"] == topics.FLIGHT_CONTROL
    capsys.readouterr()
    assert hil_main(["verdict", str(path)]) == 1
    out = capsys.readouterr().out
    verdict = out.rstrip().splitlines()[-1]
    assert verdict.startswith("  verdict  FAIL")
    assert f"3 commands from publisher {other.hex()}, not the runner" in verdict
    assert f"3 commands from publisher {stranger.hex()}" in verdict
    assert "node jetson_runner stalled" in verdict


@pytest.mark.parametrize(
    ("text", "found"),
    [
        ("not json", "expected JSON"),
        ('{"format": "hil-up", "format_version": 1}', "format: expected 'hil-bridge-report'"),
        ('{"format": "hil-bridge-report", "format_version": 2}', "format_version: expected 1"),
        ('{"format": "hil-bridge-report", "format_version": 1}', "landed: expected bool"),
    ],
)
def test_hil_verdict_on_a_file_that_is_no_bridge_report_is_one_line_and_exit_2(
    tmp_path, capsys, text, found
):
    path = tmp_path / "r.json"
    path.write_text(text)
    assert hil_main(["verdict", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, lines
    assert found in lines[0]
    assert str(path) in lines[0]


def test_the_documented_example_reads_back_and_passes(tmp_path, capsys):
    example = contracts()["hil-bridge-report"].examples[0]
    path = tmp_path / "example.json"
    path.write_text(json.dumps(example))
    assert read_bridge_report(path) == example
    assert hil_main(["verdict", str(path)]) == 0
    assert capsys.readouterr().out.rstrip().endswith("verdict  PASS")
