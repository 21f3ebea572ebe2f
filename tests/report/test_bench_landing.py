"""tools/bench_landing.py: a suite file's runs, the wall time against the gate's budget."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from hil.report.runner import SuiteRun
from hil.report.suite import Suite

from ..tool_module import load_tool

REPO = Path(__file__).resolve().parents[2]
BENCH = REPO / "tools" / "bench_landing.py"


def test_the_wall_line_says_whether_the_suite_fits_the_budget() -> None:
    bench = load_tool("bench_landing")
    assert bench.GATE_BUDGET_S == 900.0  # the 15 minutes on 2 cores
    empty = Suite(name="x", source="x.toml", scenarios=(), scenario_specs=())
    fits = SuiteRun(suite=empty, records=(), traces=(), wall_s=899.0, jobs=2)
    over = SuiteRun(suite=empty, records=(), traces=(), wall_s=901.0, jobs=2)
    assert bench.wall_line(fits).endswith("within the 15 min budget")
    assert bench.wall_line(over).endswith("OVER the 15 min budget")
    assert bench.wall_line(fits).startswith("wall 899.0 s (15.0 min) for 0 runs on 2 job(s)")


def test_the_bench_runs_a_suite_file_and_prints_wall_time_and_reference(tmp_path: Path) -> None:
    suite = tmp_path / "one.toml"
    suite.write_text('name = "one"\nscenarios = ["static"]\nseeds = [2]\ndetector = "hsv"\n')
    out = subprocess.run(
        [sys.executable, str(BENCH), "--suite", str(suite), "--jobs", "1", "--budget-s", "0.01"],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    ).stdout
    assert re.search(r"^static\s+1\s", out, re.M), out  # the suite file's one scenario
    assert re.search(r"^wall \d+\.\d s .* for 1 runs on 1 job\(s\), .*OVER the 0 min", out, re.M)
    assert re.search(r"^reference: python 1e6-iteration loop \d+\.\d ms", out, re.M), out
