"""``hil envelope``: a 2 x 2 grid of real landings, its cells, intervals, heatmaps and
the cell-by-cell ``hil regress``; bad grid keys and values are one line, exit 2."""

import json
import struct

import pytest

from hil.report.envelope import load_envelope
from hil.results import wilson_interval
from hil.sim.errors import ScenarioError
from hil.sim.scenario import SWEEP_KEYS, load_scenario, override_scenario

from ..json_contract import check_documented
from .conftest import call_cli, drop_scenario

#: Columns: the start 0 or 45 cm north of the centre; rows: two brightnesses.
#: alpha 0.2: with 2 seeds, 2/2 -> 0/2 has Fisher's p = 1/6.
ENVELOPE = """scenario = "{scenario}"
seeds = 2
[x]
key = "[uav] start_m y"
values = [0.0, 0.45]
[y]
key = "[render] brightness"
from = 1.0
to = 1.5
steps = 2
[tolerances]
alpha = 0.2
max_deviation_increase_m = 1.0
"""


def write_envelope(directory, name, east):
    (directory / f"{name}.toml").write_text(drop_scenario("drop", east=east))
    path = directory / f"{name}-envelope.toml"
    path.write_text(ENVELOPE.format(scenario=f"{name}.toml"))
    return path


@pytest.fixture(scope="session")
def base_run(tmp_path_factory):
    """``hil envelope`` on the 2 x 2 grid, 2 seeds, --jobs 2, every output (8 landings)."""
    out = tmp_path_factory.mktemp("envelope")
    path = write_envelope(out, "drop", 0.0)
    files = {"json": out / "a.json", "png": out / "a.png", "report": out / "a.html"}
    code, stdout, stderr = call_cli(
        "envelope", path, "--jobs", "2", *[x for k, p in files.items() for x in (f"--{k}", p)]
    )
    return code, stdout, stderr, files, out


def test_every_cell_has_its_runs_success_rate_with_wilson_interval_and_deviation_interval(
    base_run,
):
    code, stdout, _, files, _ = base_run
    assert code == 0, stdout
    doc = json.loads(files["json"].read_text())
    assert (doc["format"], doc["format_version"]) == ("hil-envelope", 1)
    check_documented(doc)  # docs/json.md's hil-envelope
    assert doc["envelope"]["x"] == {"key": "[uav] start_m y", "values": [0.0, 0.45], "unit": "m"}
    assert doc["envelope"]["y"]["values"] == [1.0, 1.5]
    cells = {(c["x"], c["y"]): c for c in doc["cells"]}
    assert set(cells) == {(0.0, 1.0), (0.45, 1.0), (0.0, 1.5), (0.45, 1.5)}
    for (x, _), cell in cells.items():
        assert cell["runs"] == 2
        assert cell["inside_target"] == (2 if x == 0.0 else 0)
        assert cell["ci95"] == list(wilson_interval(cell["inside_target"], 2))
        lo, hi = cell["deviation_ci95"]
        assert lo <= cell["mean_deviation_m"] <= hi
        assert (cell["mean_deviation_m"] > 0.3) == (x == 0.45)
    assert len(doc["results"]) == 8
    assert [r["scenario"] for r in doc["results"][:2]] == ["drop@start_m.y=0,brightness=1"] * 2
    assert "[render] brightness \\ [uav] start_m y" in stdout
    assert stdout.strip().endswith("verdict: DONE")


def test_the_heatmap_png_and_the_html_page_are_written(base_run):
    _, _, _, files, _ = base_run
    png = files["png"].read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert width > 600
    assert height > 300
    page = files["report"].read_text()
    assert "data:image/png;base64," in page
    assert page.count("<tr><td>") == 4  # one row per cell


def test_regress_names_the_cells_that_got_worse(base_run, cli):
    _, _, _, files, out = base_run
    # The candidate starts 40 cm east on purpose: the cells over the centre now miss.
    worse = write_envelope(out, "drop-east", 0.4)
    code, stdout, _ = cli(
        "envelope",
        worse,
        "--jobs",
        "1",
        "--quiet",
        "--json",
        out / "b.json",
        "--baseline",
        files["json"],
    )
    assert code == 1
    assert "REGRESSION in 2 cell(s)" in stdout
    assert stdout.strip().endswith("verdict: FAIL: 2 cell(s) worse than the baseline")
    code, stdout, _ = cli("regress", "--baseline", files["json"], out / "b.json")
    assert code == 1
    verdict = stdout.strip().splitlines()[-1]
    assert verdict == (
        "verdict: REGRESSION in 2 cell(s): start_m.y=0, brightness=1; start_m.y=0, brightness=1.5"
    )
    code, stdout, _ = cli("regress", "--baseline", files["json"], files["json"])
    assert code == 0
    assert stdout.strip().endswith("verdict: no cell worse beyond the tolerances")


def test_an_envelope_and_a_suite_results_file_are_not_compared(
    base_run, cli, results_file, landing
):
    _, _, _, files, _ = base_run
    code, out, err = cli("regress", "--baseline", files["json"], results_file([landing()]))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "format: expected 'hil-envelope', found 'hil-suite'" in err


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ('key = "[uav] start_m y"', 'key = "[platform] speed"'),
            "[x] key: expected a scenario number, one of '[uav] start_m x'",
        ),
        (('key = "[uav] start_m y"', 'key = "[run] seed"'), "[x] key: expected a scenario number"),
        (
            ("values = [0.0, 0.45]", "values = [0.0, 2500.0]"),
            "[x] values[1]: expected a number in [-2000, 2000] m ([uav] start_m y), found 2500.0",
        ),
        (
            ("to = 1.5", "to = 2.5"),
            "[y] to: expected a number in [0.3, 2] ([render] brightness), found 2.5",
        ),
        (("steps = 2", "steps = 0"), "[y] steps: expected an integer in [1, 100] values"),
        (
            ('key = "[render] brightness"', 'key = "[uav] start_m y"'),
            "[y] key: expected a key other than [x]'s ([uav] start_m y)",
        ),
        (("seeds = 2", "seeds = 2\nspeed = 3"), "speed: expected one of the keys"),
        (("values = [0.0, 0.45]", "values = [0.0, 0.0]"), "[x] values: expected distinct values"),
    ],
)
def test_a_bad_grid_key_or_value_is_one_line_exit_2(tmp_path, cli, change, message):
    path = write_envelope(tmp_path, "drop", 0.0)
    old, new = change
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    code, out, err = cli("envelope", path, "--quiet")
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith(f"error: envelope {path}: ")
    assert message in err


def test_an_integer_key_takes_integer_values(tmp_path, cli):
    path = write_envelope(tmp_path, "drop", 0.0)
    text = path.read_text().replace('key = "[render] brightness"', 'key = "[render] jpeg_quality"')
    path.write_text(text.replace("from = 1.0\nto = 1.5", "from = 10\nto = 90"))
    envelope = load_envelope(path)
    assert envelope.y.values == (10, 90)
    assert all(isinstance(v, int) for v in envelope.y.values)
    path.write_text(text.replace("from = 1.0\nto = 1.5\nsteps = 2", "values = [40.5]"))
    code, _, err = cli("envelope", path)
    assert code == 2
    assert "[y] values[0]: expected an integer in [0, 100] ([render] jpeg_quality)" in err


def test_override_sets_one_number_as_the_scenario_file_would():
    linear = load_scenario("linear")
    assert override_scenario(linear, "[uav] start_m z", 3.0).uav.start_m[2] == 3.0
    assert override_scenario(linear, "[wind] mean_mps north", 2.0).wind.mean_mps == (0.0, 2.0)
    assert override_scenario(linear, "[platform] speed_mps", 1.2).platform.speed_mps == 1.2
    assert override_scenario(linear, "[run] timeout_s", 5.0).timeout_s == 5.0
    assert "[run] seed" not in SWEEP_KEYS
    expected = r"\[wind\] gust_mps: expected a number in \[0, 20\] m/s"
    with pytest.raises(ScenarioError, match=expected):
        override_scenario(linear, "[wind] gust_mps", 25.0)


def test_the_docs_show_the_counts_bounds_and_every_sweep_key():
    from hil.report.envelope import ENVELOPE_BOUNDS
    from hil.tomltable import bounds_table

    from .conftest import REPO

    page = (REPO / "docs" / "envelope.md").read_text(encoding="utf-8")
    assert bounds_table(ENVELOPE_BOUNDS) in page
    assert ", ".join(f"`{key}`" for key in SWEEP_KEYS) in page
