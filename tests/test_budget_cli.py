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


@pytest.mark.slow
def test_a_live_run_that_stalled_fails_the_budget_saying_what_and_when(capsys, tmp_path):
    """The runner's heartbeat (its commands, 8 FPS: every 125 ms) past a 0.1 s limit."""
    pytest.importorskip("zenoh")
    (tmp_path / "short.toml").write_text('[platform]\nmotion = "linear"\n[run]\ntimeout_s = 3.0\n')
    launch = tmp_path / "launch.toml"
    launch.write_text('[run]\nscenario = "short.toml"\n[nodes.jetson_runner]\nstall_s = 0.1\n')
    code, out, _ = run_cli(capsys, "budget", "--live", launch, "--json")
    report = json.loads(out)
    assert code == 1
    assert report["pass"] is False
    stalls = [s for s in report["stalls"] if s["node"] == "jetson_runner"]
    assert stalls, report["stalls"]
    first = stalls[0]
    assert first["ongoing"] is False  # heard again: the runner decides on
    assert report["faults"][0].startswith(
        f"stall: jetson_runner (/dji/flight_control) silent {first['length_s']:.2f} s "
        f"from t={first['at_s']:.2f} s to t={first['at_s'] + first['length_s']:.2f} s, "
        "then heard again"
    )
    code, out, _ = run_cli(capsys, "budget", "--live", launch)
    assert code == 1
    assert "  stall: jetson_runner (/dji/flight_control) silent " in out
    assert "  verdict FAIL: the run's faults: stall" in out


def test_the_live_faults_say_what_happened_and_when():
    from hil.core.budget import budget_report
    from hil.up.live_budget import LiveBudget

    ok = LiveBudget(budget_report({"detect": [1]}, [1]), 0, {})
    assert ok.faults == []
    stall = {
        "node": "virtual_camera",
        "topic": "/camera/camera_info",
        "at_s": 2.5,
        "length_s": 1.25,
    }
    ended = LiveBudget(ok.report, 0, {}, [dict(stall, ongoing=True)], frames_lost=3)
    assert ended.faults == [
        "stall: virtual_camera (/camera/camera_info) silent 1.25 s from t=2.50 s to t=3.75 s, "
        "never heard again before the run ended",
        "frames lost: 3 camera frames lost in transport",
    ]
    assert not ended.passed
