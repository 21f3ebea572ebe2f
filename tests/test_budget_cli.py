"""`hil budget` over the stage timings of the committed fixture log."""

import json
import math
from pathlib import Path

import pytest

from hil.cli import main
from hil.log.reader import open_log
from hil.log.writer import McapWriter

LOG = Path(__file__).resolve().parent.parent / "fixtures" / "logs" / "landing.mcap"


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_fixture_run_passes_the_8_fps_budget(capsys):
    code, out, _ = run_cli(capsys, "budget", LOG, "--json")
    report = json.loads(out)
    assert code == 0
    assert report["pass"] is True
    assert report["fps"] == 8.0
    assert report["budget_ms"] == 125.0
    assert report["deadline_misses"] == 0
    assert set(report["stages"]) == {"decode", "detect", "control"}
    for stats in [*report["stages"].values(), report["e2e"]]:
        assert stats["p50_ms"] <= stats["p95_ms"] <= stats["p99_ms"] <= stats["max_ms"]


def test_a_stage_over_its_budget_fails_with_exit_1_naming_the_stage(capsys):
    code, out, _ = run_cli(capsys, "budget", LOG, "--stage-budget", "detect=1us")
    assert code == 1
    assert "detect" in out.splitlines()[-1]
    assert "FAIL" in out


def test_a_frame_rate_whose_period_is_shorter_than_the_runs_latency_counts_deadline_misses(capsys):
    code, out, _ = run_cli(capsys, "budget", LOG, "--fps", "100000", "--json")
    report = json.loads(out)
    assert code == 1
    assert report["deadline_misses"] == report["e2e"]["count"]


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--stage-budget", "detect=fast"], "fast"),
        (["--stage-budget", "detect"], "STAGE=DURATION"),
        (["--stage-budget", "lidar=5ms"], "lidar"),
        (["--fps", "0"], "--fps"),
    ],
)
def test_bad_budget_options_are_one_line_errors(capsys, argv, fragment):
    code, out, err = run_cli(capsys, "budget", LOG, *argv)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert fragment in err


def test_a_log_without_stage_timings_is_a_one_line_error(capsys, tmp_path):
    bare = tmp_path / "bare.mcap"
    with open_log(LOG) as reader, McapWriter(bare) as writer:
        for msg in reader.messages(topics=["/hil/detection"]):
            writer.write_message(
                msg.topic, msg.typename, msg.data, msg.log_time_ns, msg.publish_time_ns
            )
    code, _, err = run_cli(capsys, "budget", bare)
    assert code == 2
    assert "StageTiming" in err or "stage_timing" in err


def test_neither_or_both_of_log_and_live_is_a_one_line_error(capsys):
    code, _, err = run_cli(capsys, "budget")
    assert code == 2
    assert "--live" in err
    code, _, err = run_cli(capsys, "budget", LOG, "--live")
    assert code == 2
    assert err.count("\n") == 1


@pytest.mark.slow
def test_a_live_run_over_zenoh_is_judged_and_a_slow_stage_fails_it_by_name(capsys, tmp_path):
    pytest.importorskip("zenoh")
    scenario = tmp_path / "short.toml"
    scenario.write_text('[platform]\nmotion = "linear"\n[run]\ntimeout_s = 3.0\n')
    code, out, _ = run_cli(
        capsys, "budget", "--live", "--scenario", scenario, "--stage-budget", "detect=1us", "--json"
    )
    report = json.loads(out)
    assert code == 1
    assert report["failed_stages"] == ["detect"]
    assert {"transport", "detect", "control"} <= set(report["stages"])
    assert report["e2e"]["count"] > 0
    # Measured, not judged here: a latency bound belongs to tools/bench_loop.py, and one
    # stall on a loaded machine is this short run's p99.
    assert 0.0 < report["stages"]["transport"]["p99_ms"] < math.inf
