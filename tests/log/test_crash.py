"""Crash-safe recording: real processes killed with SIGKILL, then `hil log recover`.

Each case starts a real child process that records through `McapWriter` and
reports every message its writer accepted (tests/log/crashkit.py), SIGKILLs it,
recovers the file and checks the bound: what came back is the first messages
handed, byte for byte, and none is missing that was logged a second or more
before the last one handed; `recover` says the file was cut (exit 3).
"""

from __future__ import annotations

import random
import shutil
import subprocess
import sys

import pytest

from hil.log import open_log, recover

from .crashkit import BOUND_NS, ROOT, check, run_and_kill

FIXTURE_SCENARIO = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"


def test_a_writer_killed_at_random_moments_loses_at_most_its_last_second(tmp_path):
    rng = random.Random(12)
    recovered_any = False
    for i in range(5):
        out = tmp_path / f"w{i}.mcap"
        outcome = run_and_kill(
            ["--synthetic", str(out), str(i)], out, rng.uniform(0.3, 1.8), tmp_path / f"r{i}.mcap"
        )
        check(outcome)
        recovered_any |= bool(outcome.recovered)
    assert recovered_any  # the loop reached the interesting case at least once


@pytest.fixture(scope="module")
def killed_landing(tmp_path_factory):
    """``hil land --record --all-frames`` SIGKILLed 2.5 s of log time into its recording."""
    root = tmp_path_factory.mktemp("landing")
    out = root / "land.mcap"
    args = ["--", "land", "--scenario", str(FIXTURE_SCENARIO), "--record", str(out)]
    outcome = run_and_kill(
        [*args, "--all-frames"], out, 0.0, root / "recovered.mcap", from_first=True, at_log_s=2.5
    )
    return out, outcome


def test_hil_land_record_killed_loses_at_most_its_last_second(killed_landing):
    _, outcome = killed_landing
    check(outcome)
    assert outcome.recovered  # 2.5 s in, whole chunks are on the disk


def test_hil_log_recover_says_what_a_killed_recording_lost(killed_landing, tmp_path):
    path, outcome = killed_landing
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "log", "recover", str(path), str(tmp_path / "r.mcap")],
        capture_output=True,
        text=True,
        check=False,
        cwd=tmp_path,
    )
    assert proc.returncode == 3, proc
    text = proc.stdout
    assert f"recovered {len(outcome.recovered)} messages" in text
    assert "lost 0" not in text
    assert "input truncated" in text
    assert "open chunk" in text
    last = max(h.log_ns for h in outcome.recovered)
    assert f"last message kept: log_time {last // 10**9}.{last % 10**9:09d} s" in text


@pytest.mark.parametrize("damaged", [8, 200])
def test_a_recording_whose_first_bytes_are_damaged_gives_its_chunks_back(
    killed_landing, tmp_path, damaged
):
    path, outcome = killed_landing
    broken = tmp_path / "broken.mcap"
    shutil.copyfile(path, broken)
    with broken.open("r+b") as f:
        f.write(b"\xa5" * damaged)  # the magic, then the header and the metadata too
    report = recover(broken, tmp_path / "r.mcap")
    assert report.exit_code == 3
    assert report.saved == len(outcome.recovered)  # every chunk is back
    with open_log(tmp_path / "r.mcap") as back:
        got = [(m.topic, m.log_time_ns) for m in back.messages()]
        kept_metadata = "hil" in back.metadata
    assert sorted(got) == sorted((h.topic, h.log_ns) for h in outcome.recovered)
    if damaged == 8:  # the header after the magic reads: nothing skipped
        assert report.skipped_bytes == 0
        assert kept_metadata
    else:  # the header and the metadata record went with the damage
        assert report.skipped_bytes > 0
        assert not report.exact


def test_recover_counts_the_open_chunk_a_killed_writer_lost_in_messages_and_seconds(tmp_path):
    """Issue 34 item 5: after a SIGKILL ``lost`` is never 0 for a cut between chunks;
    the estimate (one chunk like the last whole ones) is measured against the truth."""
    rng = random.Random(34)
    seen = 0
    for i in range(4):
        out = tmp_path / f"w{i}.mcap"
        outcome = run_and_kill(
            ["--synthetic", str(out), str(i)], out, rng.uniform(1.2, 2.5), tmp_path / f"r{i}.mcap"
        )
        report = outcome.report
        if not outcome.recovered or report["cut_record"] == "chunk":
            continue  # nothing whole to estimate from, or the cut chunk is the loss
        seen += 1
        true_lost = len(outcome.handed) - len(outcome.recovered)
        print(
            f"\nkill {i}: lost {true_lost} (truth, ±1) vs {report['lost']} estimated "
            f"({report['open_chunk_messages']} in {report['open_chunk_s']:.2f} s open chunk)"
        )
        assert report["open_chunk_lost"]
        assert report["open_chunk_messages"] >= 1
        assert report["lost"] >= report["open_chunk_messages"]
        # The writer closes a chunk within 1 s of log time: the open one spans no more.
        assert 0.0 < report["open_chunk_s"] <= BOUND_NS / 1e9 + 0.05
        # Never more than one chunk's worth of messages could be lost.
        assert true_lost <= 2 * report["open_chunk_messages"] + 1
    assert seen  # at least one kill between chunks
