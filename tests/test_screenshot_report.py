"""tools/screenshot_report.py: its bad input and missing browser (always), and a real
Chromium run where one is installed (Debian's ``chromium``; CI does not install it)."""

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from hil.report.html import render_html
from hil.report.runner import SuiteRun
from hil.report.suite_file import load_suite

from .report.conftest import REPO, make_landing

TOOL = REPO / "tools" / "screenshot_report.py"
CHROMIUM = shutil.which("chromium")


def _tool(*args, path=None):
    env = dict(os.environ)
    if path is not None:
        env["PATH"] = str(path)
    return subprocess.run(
        [sys.executable, TOOL, *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        check=False,
    )


@pytest.fixture
def report(tmp_path):
    suite = load_suite(REPO / "fixtures" / "suites" / "smoke.toml")
    records = (make_landing("static", 1), make_landing("linear", 1, inside=False, deviation=0.5))
    path = tmp_path / "r.html"
    path.write_text(render_html(SuiteRun(suite, records, (None, None), 1.0, 1)))
    return path


def test_without_chromium_it_says_how_to_install_it(tmp_path, report):
    empty = tmp_path / "bin"
    empty.mkdir()
    done = _tool(report, path=empty)
    assert done.returncode == 2
    assert done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert "chromium not found" in line
    assert "apt-get install chromium" in line


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["missing.html"], "no such report: missing.html"),
        (["REPORT", "--widths", "800,wide"], "--widths: not integers"),
        (["REPORT", "--widths", "50"], "--widths: each in [200, 4000] px"),
        (["REPORT", "--height", "99999"], "--height: in [200, 16000] px"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(report, args, words):
    done = _tool(*[str(report) if a == "REPORT" else a for a in args])
    assert done.returncode == 2
    assert words in done.stderr.splitlines()[-1]
    assert "Traceback" not in done.stderr


@pytest.mark.skipif(CHROMIUM is None, reason="needs Debian's chromium (apt-get install chromium)")
def test_it_shoots_the_report_and_finds_what_does_not_fit(tmp_path, report):
    out = tmp_path / "shots"
    done = _tool(report, "--out", out, "--widths", "800", "--check", "--section", "runs")
    assert done.returncode == 0, done.stderr
    shots = [Path(p) for p in done.stdout.splitlines()[:2]]
    assert [p.name for p in shots] == ["r-800.png", "r-800-runs.png"]
    for png in shots:
        width, height = struct.unpack(">II", png.read_bytes()[16:24])
        assert (width, height) == (800, 2000)
    assert done.stdout.splitlines()[2] == "at 800 px: fits"
    # A table too wide for the page is named, and the exit says so.
    wide = tmp_path / "wide.html"
    row = "".join(f"<td>cell {i} of a wide row</td>" for i in range(40))
    wide.write_text(
        f'<html><body><h2 id="runs">Runs</h2><div class="scroll" style="overflow-x:auto">'
        f"<table><tr>{row}</tr></table></div></body></html>"
    )
    done = _tool(wide, "--out", tmp_path, "--widths", "800", "--check")
    assert done.returncode == 1
    assert done.stdout.splitlines()[-1].startswith("at 800 px: runs table ")
