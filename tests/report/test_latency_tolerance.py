"""``hil budget LOG --tolerance ENVELOPE.json``: the p99 end to end against the latency
the landings tolerate (hil.report.latency_tolerance, docs/budget.md).

A tiny envelope (no latency and 2 s of it, at 8 FPS, one seed) is flown once for the
module; the tolerance rule is then checked on its cells rearranged.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from hil.cli import main
from hil.report.envelope import Axis, EnvelopeResults, read_envelope
from hil.report.latency_tolerance import (
    FPS_KEY,
    LATENCY_KEY,
    judge_tolerance,
    latency_tolerance,
)

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "fixtures" / "logs" / "landing.mcap"  # p99 end to end about 20 ms
MS = 1_000_000

SCENARIO = '[platform]\nmotion = "static"\n[run]\nseed = 0\ntimeout_s = 30.0\n'
ENVELOPE = f"""scenario = "s.toml"
seeds = 1
[x]
key = "{LATENCY_KEY}"
values = [0, 2000]
[y]
key = "{FPS_KEY}"
values = [8]
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny envelope's results file: it lands without latency, not with 2 s."""
    where = tmp_path_factory.mktemp("tiny")
    (where / "s.toml").write_text(SCENARIO)
    (where / "e.toml").write_text(ENVELOPE)
    out = where / "e.json"
    assert main(["envelope", str(where / "e.toml"), "--quiet", "--json", str(out)]) == 0
    return out


def _cell(results: EnvelopeResults, ms: float) -> tuple:
    return results.cells[(ms, 8.0)]


def test_hil_budget_prints_the_margin_against_the_tolerated_latency(
    tiny: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    capsys.readouterr()
    results = read_envelope(tiny)
    inside = [sum(r.inside_target for r in _cell(results, ms)) for ms in (0.0, 2000.0)]
    assert inside == [1, 0]  # the premise: what the tolerance is measured from
    code = main(["budget", str(LOG), "--tolerance", str(tiny), "--json"])
    doc = json.loads(capsys.readouterr().out)
    tol = doc["tolerance"]
    assert tol["tolerated_ms"] == 0.0  # the last latency before the first below 90 %
    assert tol["floor"] == 0.9
    assert tol["margin_ms"] == pytest.approx(0.0 - doc["e2e"]["p99_ms"])
    assert tol["passed"] is False  # p99 > 0 ms: not below what is tolerated
    assert doc["pass"] is False
    assert code == 1
    main(["budget", str(LOG), "--tolerance", str(tiny)])
    out = capsys.readouterr().out
    assert "0 ms 1/1, 2000 ms 0/1" in out
    assert "margin -" in out
    assert "verdict FAIL: p99 end to end not below the tolerated latency" in out


def test_the_first_cell_below_the_floor_ends_the_tolerance(tiny: Path) -> None:
    results = read_envelope(tiny)
    good, bad = _cell(results, 0.0), _cell(results, 2000.0)

    def row(*cells: tuple) -> EnvelopeResults:
        values = tuple(100.0 * k for k in range(len(cells)))
        return dataclasses.replace(
            results,
            x=Axis(LATENCY_KEY, values),
            cells={(v, 8.0): c for v, c in zip(values, cells, strict=True)},
        )

    # A lucky cell past a failing one does not count.
    t = latency_tolerance(row(good, good, bad, good), 8)
    assert (t.tolerated_ms, t.beyond) == (100.0, False)
    assert judge_tolerance(t, 40 * MS).margin_ms == pytest.approx(60.0)
    assert judge_tolerance(t, 40 * MS).passed
    assert not judge_tolerance(t, 100 * MS).passed  # p99 < tolerated, strictly
    t = latency_tolerance(row(good, good), 8)
    assert (t.tolerated_ms, t.beyond) == (100.0, True)  # at least the largest swept
    t = latency_tolerance(row(bad, good), 8)
    assert t.tolerated_ms is None
    assert not judge_tolerance(t, 0).passed
    # The envelope's own floor, when it sets one: 1 of 2 inside holds 50 %.
    half = dataclasses.replace(results.tolerances, min_success_rate=0.5)
    mixed = (*good, *bad)
    t = latency_tolerance(dataclasses.replace(row(mixed, bad), tolerances=half), 8)
    assert (t.inside, t.runs, t.tolerated_ms) == ((1, 0), (2, 1), 0.0)


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--fps", "5"], "no cells at 5 FPS (it sweeps 8 FPS)"),
        ([], "expected an envelope over"),
        ([], "expected JSON"),
        ([], "No such file"),
    ],
)
def test_a_bad_tolerance_file_is_one_line_exit_2_before_the_log_is_read(
    tiny: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
    fragment: str,
) -> None:
    if fragment.startswith("expected an envelope"):
        doc = json.loads(tiny.read_text())
        doc["envelope"]["y"] = {"key": "[wind] gust_mps", "values": [8.0], "unit": "m/s"}
        for cell in doc["cells"]:
            cell["y"] = 8.0
        path = tmp_path / "other.json"
        path.write_text(json.dumps(doc))
    elif fragment == "expected JSON":
        path = ROOT / "fixtures" / "envelopes" / "latency-fps.toml"
    elif fragment == "No such file":
        path = tmp_path / "absent.json"
    else:
        path = tiny
    capsys.readouterr()
    # A log that is not one: the tolerance file is refused first, before any log work.
    code = main(["budget", str(tmp_path / "no.mcap"), "--tolerance", str(path), *extra])
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert fragment in err


def test_the_shipped_envelope_sweeps_latency_against_fps_with_the_release_floor() -> None:
    from hil.report.envelope import load_envelope

    envelope = load_envelope(ROOT / "fixtures" / "envelopes" / "latency-fps.toml")
    assert (envelope.x.key, envelope.y.key) == (LATENCY_KEY, FPS_KEY)
    assert 8 in envelope.y.values
    assert envelope.tolerances.min_success_rate == 0.9
