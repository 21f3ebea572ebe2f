"""tools/bench_soak.py: its slope, its scenario, its bad options, and a short real soak."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.sim.scenario import load_scenario

from ..tool_module import load_tool

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "tools" / "bench_soak.py"


BENCH_MODULE = load_tool("bench_soak")

finite = st.floats(-100.0, 100.0, allow_nan=False)


@given(finite, finite, st.integers(3, 50), st.floats(0.5, 30.0))
def test_the_slope_of_a_straight_line_is_its_slope_per_minute(a, b, n, step):
    points = [(i * step, a + b * i * step) for i in range(n)]
    assert BENCH_MODULE.slope_per_min(points) == pytest.approx(b * 60.0, abs=1e-6)


def test_under_three_points_or_one_instant_have_no_slope():
    assert BENCH_MODULE.slope_per_min([(0.0, 1.0), (1.0, 2.0)]) is None
    assert BENCH_MODULE.slope_per_min([(5.0, 1.0)] * 4) is None


def test_the_soak_scenario_keeps_the_target_out_of_view_for_the_whole_run(tmp_path):
    scenario = load_scenario(str(BENCH_MODULE.soak_scenario(30.0, tmp_path)))
    assert scenario.timeout_s == 1800.0
    x, y, _ = scenario.uav.start_m
    assert (x**2 + y**2) ** 0.5 > 100.0  # the platform sits at the origin


@pytest.mark.parametrize(
    ("argv", "word"),
    [
        (["--minutes", "0"], "--minutes"),
        (["--minutes", "nan"], "--minutes"),
        (["--minutes", "60"], "--minutes"),
        (["--interval", "-1"], "--interval"),
        (["--scenario", "no-such.toml"], "--scenario"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(argv, word):
    proc = subprocess.run(
        [sys.executable, str(BENCH), *argv], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert proc.stderr.startswith(f"error: {word}"), proc.stderr


def test_a_short_soak_samples_every_node_and_reports_the_run():
    argv = ["--minutes", "0.2", "--interval", "1", "--warmup", "0", "--json"]
    proc = subprocess.run(
        [sys.executable, str(BENCH), *argv],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out["nodes"]) == {"hil_up", "dji-bridge", "virtual-camera", "jetson-runner"}
    for name, fig in out["nodes"].items():
        assert fig["samples"] >= 3, (name, fig)
        assert fig["slope_mb_per_min"] is not None, (name, fig)
    assert out["lost"]["frames_lost"] == 0
    assert out["frames_processed"] > 0
    assert out["exit_code"] == 1  # the timeout's verdict: the target was never in view
    assert out["reference"].startswith("reference: ")
