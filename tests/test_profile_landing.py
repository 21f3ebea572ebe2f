"""tools/profile_landing.py: a real profiled landing names the pipeline's real functions."""

from __future__ import annotations

import re

import pytest

from tests.tool_module import load_tool


def test_profile_names_the_landings_functions(capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool("profile_landing")
    assert tool.main(["--scenario", "static", "--detector", "hsv", "--top", "40"]) == 0
    out = capsys.readouterr().out
    cumulative, _, own = out.partition("by own time (tottime)")
    assert "by cumulative time" in cumulative
    # The landing's own call chain: the loop, the runner's step, the renderer, the detector.
    for name in ("run_landing", "step", "render", "detect"):
        assert re.search(rf"\w+\.py:\d+\({name}\)", cumulative), name
    rows = re.findall(r"^\s+\d+(?:/\d+)?\s+[\d.]+\s+[\d.]+\s+[\d.]+\s+[\d.]+\s+(\S.*)$", own, re.M)
    assert len(rows) == 40
    assert "reference: python 1e6-iteration loop" in out


def test_bad_scenario_is_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    tool = load_tool("profile_landing")
    assert tool.main(["--scenario", "no-such-scenario"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert err[0].startswith("profile_landing: ")
    assert "no-such-scenario" in err[0]
