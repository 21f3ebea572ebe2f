"""tools/bench_all.py: one table, every row of issue 35's, each with figure, ratio, goal, met."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.tool_module import load_tool

#: The issue's rows, in its order (hil up in its two modes).
ROWS = (
    "closed loop, warm",
    "render one 1280x720 frame",
    "per decision, outside render + detect",
    "CNN detector, one core",
    "loop over Zenoh",
    "hil up lockstep, start -> first frame",
    "hil up live, start -> first frame",
    "full release suite on 2 cores",
)


@pytest.mark.slow
def test_quick_table_has_every_row_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bench = load_tool("bench_all")
    results = tmp_path / "release.json"
    results.write_text(json.dumps({"wall_s": 420.0, "jobs": 2}), encoding="utf-8")
    assert bench.main(["--quick", "--suite-json", str(results)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["figure", "measured", "ratio", "goal", "met"]
    body = lines[2 : 2 + len(ROWS)]
    for line, name in zip(body, ROWS, strict=True):
        assert line.startswith(name), (line, name)
        assert line.rstrip().endswith(("met", "not met")), line
    assert "7.0 min on 2 jobs" in body[-1]
    refs = [line for line in lines if line.startswith("reference: python 1e6-iteration loop")]
    assert len(refs) == 2  # measured before and after the rows


def test_suite_row_without_results_says_why_it_is_skipped() -> None:
    row = load_tool("bench_all").suite_row(None)
    assert row.measured.startswith("skipped: takes minutes")
    assert row.met == "-"


def test_missing_suite_json_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert load_tool("bench_all").main(["--suite-json", str(tmp_path / "none.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "none.json: no such file" in err[0]
