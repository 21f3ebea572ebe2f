"""`hil budget` on a log without StageTiming: end to end from the capture and command stamps.

A foreign runner publishes no ``hil_msgs/msg/StageTiming``; its flight commands still
carry their frame's capture stamp and ``frame_seq`` (docs/wire.md). End to end is then,
per command, its publication time minus its frame's image's (docs/budget.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil import topics
from hil.budget import log_budget
from hil.cli import main
from hil.core.budget import nearest_rank
from hil.log.reader import open_log
from hil.log.writer import McapWriter
from hil.msgs import encode, header, new
from hil.up import Launch, run_up

from .adapters.test_nodes import zenoh_ok  # noqa: F401 (a fixture)

MS = 1_000_000
IMAGE = topics.TOPIC_TYPES[topics.CAMERA_IMAGE]
STATE = topics.TOPIC_TYPES[topics.UAV_STATE]
FLIGHT = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
WALL = 1_700_000_000 * 10**9  # publication times on the real-time clock
ROOT = Path(__file__).resolve().parents[1]


def _image(stamp: int) -> bytes:
    data = np.frombuffer(b"\xff\xd8\xff\xd9", np.uint8)
    return encode(new(IMAGE, header=header(stamp, "camera"), format="jpeg", data=data), IMAGE)


def _state(seq: int, stamp: int) -> bytes:
    msg = new(STATE, header=header(stamp, "map"))
    msg.frame_seq = seq
    return encode(msg, STATE)


def _flight(seq: int, stamp: int) -> bytes:
    msg = new(FLIGHT, header=header(stamp, "base_link"))
    msg.frame_seq = seq
    return encode(msg, FLIGHT)


def write_log(path: Path, delays_ms: list[int], *, own_stamp: bool = False) -> Path:
    """Frame ``4 k`` (30 FPS) processed with ``delays_ms[k]`` from image to command.

    ``own_stamp``: the runner stamps its commands with a clock of its own (the match
    is then by ``frame_seq``, through the states).
    """
    with McapWriter(path) as w:
        for k, delay in enumerate(delays_ms):
            seq = 4 * k
            stamp = round(seq * 1e9 / 30)
            published = WALL + stamp
            w.write_message(topics.CAMERA_IMAGE, IMAGE, _image(stamp), published, published)
            w.write_message(topics.UAV_STATE, STATE, _state(seq, stamp), published, published)
            sent = published + delay * MS
            cmd_stamp = 123 + k if own_stamp else stamp
            w.write_message(topics.FLIGHT_CONTROL, FLIGHT, _flight(seq, cmd_stamp), sent, sent)
    return path


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 400), min_size=1, max_size=40), st.booleans())
def test_end_to_end_is_each_commands_publication_minus_its_frames(tmp_path_factory, delays, own):
    path = write_log(tmp_path_factory.mktemp("log") / "foreign.mcap", delays, own_stamp=own)
    found = log_budget(path)
    assert found.source == "stamps"
    assert found.unmatched == 0
    ordered = sorted(d * MS for d in delays)
    assert found.report.e2e.count == len(delays)
    assert found.report.e2e.p50_ns == nearest_rank(ordered, 50)
    assert found.report.e2e.p99_ns == nearest_rank(ordered, 99)
    assert found.report.deadline_misses == sum(d > 125 for d in delays)
    assert found.report.passed == all(d <= 125 for d in delays)
    assert found.report.stages == {}


def test_commands_without_their_frame_are_counted_not_judged(tmp_path):
    path = tmp_path / "gaps.mcap"
    with McapWriter(path) as w:
        w.write_message(topics.CAMERA_IMAGE, IMAGE, _image(0), WALL, WALL)
        w.write_message(topics.FLIGHT_CONTROL, FLIGHT, _flight(0, 0), WALL + 9 * MS, WALL + 9 * MS)
        # No image of frame 30; a command published before its image (clocks apart).
        w.write_message(topics.FLIGHT_CONTROL, FLIGHT, _flight(30, 10**9), WALL, WALL)
        w.write_message(topics.CAMERA_IMAGE, IMAGE, _image(2 * 10**9), WALL + 5, WALL + 5)
        w.write_message(topics.FLIGHT_CONTROL, FLIGHT, _flight(60, 2 * 10**9), WALL, WALL)
    found = log_budget(path)
    assert found.report.e2e.count == 1
    assert found.report.e2e.max_ns == 9 * MS
    assert found.unmatched == 2


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 400), st.integers(0, 5)), min_size=1, max_size=30))
def test_a_frames_repeated_commands_are_judged_once_by_the_first(tmp_path_factory, frames):
    # A runner that repeats its last decision at each tick while no new frame came
    # (examples/external_runner.py): each repeat descends from the same frame.
    path = tmp_path_factory.mktemp("log") / "repeats.mcap"
    with McapWriter(path) as w:
        for k, (delay, repeats) in enumerate(frames):
            stamp = round(4 * k * 1e9 / 30)
            published = WALL + stamp
            w.write_message(topics.CAMERA_IMAGE, IMAGE, _image(stamp), published, published)
            for r in range(1 + repeats):
                sent = published + (delay + 125 * r) * MS
                w.write_message(topics.FLIGHT_CONTROL, FLIGHT, _flight(4 * k, stamp), sent, sent)
    found = log_budget(path)
    assert found.unmatched == 0
    assert found.report.e2e.count == len(frames)
    assert found.report.e2e.max_ns == max(d for d, _ in frames) * MS


def test_a_log_with_neither_timings_nor_commands_is_one_line_and_exit_2(tmp_path, capsys):
    path = tmp_path / "images.mcap"
    with McapWriter(path) as w:
        w.write_message(topics.CAMERA_IMAGE, IMAGE, _image(0), WALL, WALL)
    assert main(["budget", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "no /dji/flight_control command" in err[0]


def test_a_stage_budget_on_a_log_without_stage_timing_is_refused(tmp_path, capsys):
    path = write_log(tmp_path / "foreign.mcap", [10, 20])
    assert main(["budget", str(path), "--stage-budget", "detect=50ms"]) == 2
    assert "has no /hil/stage_timing" in capsys.readouterr().err


@pytest.mark.usefixtures("zenoh_ok")
def test_hil_budget_on_a_live_recording_without_stage_timing(tmp_path, capsys):
    """A ``hil up --record`` with the StageTiming topic taken out: a foreign runner's log."""
    full = tmp_path / "run.mcap"
    scenario = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"
    result, _ = run_up(Launch(scenario=str(scenario)), work_dir=tmp_path, record=full)
    assert result.landed
    foreign = tmp_path / "foreign.mcap"
    with open_log(full) as reader, McapWriter(foreign) as w:
        commands = 0
        for m in reader.messages():
            if m.topic != topics.STAGE_TIMING:
                w.write_message(m.topic, m.typename, m.data, m.log_time_ns, m.publish_time_ns)
                commands += m.topic == topics.FLIGHT_CONTROL
    capsys.readouterr()
    code = main(["budget", str(foreign)])
    out = capsys.readouterr().out
    assert code in (0, 1)
    lines = out.splitlines()
    assert any(line.split()[0] == "end-to-end" for line in lines[2:])
    assert "verdict " + ("PASS" if code == 0 else "FAIL") in lines[-1]
    assert main(["budget", str(foreign), "--json"]) == code
    doc = json.loads(capsys.readouterr().out)
    assert doc["source"] == "stamps"
    assert doc["stages"] == {}
    # Every command of a processed frame is judged (the silent-camera steps have none).
    assert doc["e2e"]["count"] + doc["unmatched_commands"] == commands
    assert doc["e2e"]["count"] >= 0.9 * commands
    assert 0 < doc["e2e"]["p50_ms"] <= doc["e2e"]["p99_ms"]
    print(out)  # the measured figures, with -s
