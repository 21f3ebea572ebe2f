"""Reports a flight-test engineer can read: excursion, reasons in words, the CDF's
body, headers from the seeds flown, docs whose counts match the suite."""

import json
import math
import re

import pytest

from hil.detect.registry import load_detector
from hil.land import run_landing
from hil.report.junit import junit_xml
from hil.report.plots import CDF_MAX_M, CDF_MIN_M, cdf_clip, deviation_cdf_figure
from hil.report.suite_file import load_suite
from hil.report.summary import run_counts
from hil.results import FLY_AWAY_M, LandingResult, is_fly_away, read_results
from hil.sim.scenario import load_scenario

from .conftest import REPO, drop_scenario, make_landing


@pytest.fixture(scope="module")
def red_ground():
    """red-ground with the colour mask: it follows the red clay away (a real fly-away)."""
    return run_landing(load_scenario("red-ground"), 1, detector=load_detector("hsv"))


def test_a_landing_that_chases_red_ground_is_flagged_a_fly_away(red_ground):
    r = red_ground
    assert not r.landed
    assert r.first_seen_s == 0.0  # the detector finds red at once
    assert r.excursion_m > r.first_seen_distance_m + FLY_AWAY_M
    assert r.fly_away
    assert r.excursion_m >= r.end_distance_m > 20.0
    # What the controller followed was not the platform.
    assert r.estimate_error_m > 20.0
    words = r.outcome()
    assert "did not land within 75.0 s (timeout) in TRACKING, following a red object" in words
    assert f"{r.estimate_error_m:.1f} m from the platform" in words
    assert "fly-away" in words
    assert r.miss() == words


def test_a_clean_landing_is_not_a_fly_away():
    r = run_landing(load_scenario("static"), 1, detector=load_detector("hsv"))
    assert r.inside_target
    assert not r.fly_away
    # From the first sight on, the aircraft only closed in.
    assert r.excursion_m == pytest.approx(r.first_seen_distance_m, abs=0.05)
    assert r.end_distance_m == pytest.approx(r.deviation_m, abs=1e-9)
    assert r.estimate_error_m < 0.1


@pytest.mark.parametrize(
    ("excursion", "first", "flagged"),
    [(10.0, 4.0, True), (9.0, 4.0, False), (4.0, 4.0, False), (math.nan, math.nan, False)],
)
def test_the_fly_away_threshold(excursion, first, flagged):
    assert is_fly_away(excursion, first) is flagged


def test_every_failure_has_its_reason_in_words():
    never = make_landing(landed=False, time_s=75.0, target_lost_frames=600, frames_processed=600)
    assert never.outcome() == "did not land within 75.0 s (timeout): never saw the target"
    slow = make_landing(
        landed=False, time_s=75.0, final_phase="DESCEND", estimate_error_m=0.4, end_distance_m=3.1
    )
    assert slow.outcome() == (
        "did not land within 75.0 s (timeout) in DESCEND, following the platform "
        "(estimate 40.0 cm off), the aircraft 3.1 m from it"
    )
    off = make_landing(inside=False, deviation=0.35)
    assert off.miss() == "landed 35.0 cm from the centre, outside the target (on the platform)"
    tarp = make_landing(inside=False, deviation=4.69)
    assert tarp.outcome() == "landed off the platform: 4.7 m from the platform centre"


def test_the_junit_failure_and_the_summary_say_why(red_ground, smoke_suite_path):
    suite = load_suite(smoke_suite_path)
    xml = junit_xml(suite, [red_ground])
    assert "following a red object" in xml
    assert 'name="fly_away" value="True"' in xml


def test_an_old_results_file_without_the_excursion_reads(results_file):
    old = make_landing().to_json()
    for key in ("first_seen_s", "first_seen_distance_m", "excursion_m", "fly_away"):
        del old[key]
    del old["end_distance_m"], old["estimate_error_m"]
    path = results_file([])
    doc = json.loads(path.read_text())
    doc["results"] = [old]
    path.write_text(json.dumps(doc))
    (r,) = read_results(path).records
    assert isinstance(r, LandingResult)
    assert math.isnan(r.excursion_m)
    assert not r.fly_away


def test_the_excursion_reads_back(results_file, red_ground):
    (r,) = read_results(results_file([red_ground])).records
    assert r == red_ground


def test_the_cdf_axis_stops_at_the_body_and_counts_the_runs_beyond(smoke_suite_path):
    suite = load_suite(smoke_suite_path)
    body = [make_landing(seed=i, deviation=0.01 * i) for i in range(1, 21)]
    tarp = [make_landing(seed=30 + i, inside=False, deviation=4.7 + i) for i in range(3)]
    timeout = [make_landing(seed=40, landed=False)]
    clip = cdf_clip(body + tarp + timeout)
    assert clip.limit_m == CDF_MAX_M  # p95 is on the tarp: kept to the platform's corner
    assert clip.beyond == 3
    assert clip.not_landed == 1
    assert clip.note() == "3 runs beyond 71 cm (max 6.7 m); 1 did not land"
    fig = deviation_cdf_figure(suite, body + tarp + timeout)
    (ax,) = fig.axes
    assert ax.get_xlim() == pytest.approx((0.0, 100 * CDF_MAX_M))
    assert ax.get_title().endswith(f"\n{clip.note()}")  # under the title, off the curves
    # The legend is outside the axes: it covers no part of the curves.
    assert ax.get_legend() is None
    assert fig.legends


def test_a_tight_cdf_still_reaches_the_target_corner():
    clip = cdf_clip([make_landing(seed=i, deviation=0.02) for i in range(10)])
    assert clip.limit_m == CDF_MIN_M
    assert clip.beyond == 0
    assert clip.note() == ""


def test_the_header_counts_the_seeds_flown(tmp_path, cli):
    (tmp_path / "drop.toml").write_text(drop_scenario("drop"))
    (tmp_path / "s.toml").write_text(
        'name = "s"\ndescription = "x 10 seeds"\nscenarios = ["drop.toml"]\nseeds = 10\n'
    )
    report = tmp_path / "r.html"
    code, out, _ = cli("suite", tmp_path / "s.toml", "--seeds", "3", "--quiet", "--report", report)
    assert code == 0
    assert out.splitlines()[0].startswith("hil suite s: 1 scenario x 3 seeds = 3 runs,")
    assert "1 scenario × 3 seeds = 3 runs" in report.read_text()


def test_a_run_cut_short_says_what_was_planned(smoke_suite_path):
    suite = load_suite(smoke_suite_path).with_seeds(10)
    records = [make_landing("static", 1), make_landing("static", 2)]
    assert run_counts(suite, records) == "1 scenario x 2 seeds = 2 runs (20 planned)"


def test_no_doc_states_a_stale_item_count():
    suite = load_suite(REPO / "fixtures" / "suites" / "release.toml")
    items = len(suite.scenarios) * len(suite.seeds)
    for doc in [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]:
        for m in re.finditer(r"release\.toml.*?#\s*(\d+) items", doc.read_text()):
            assert int(m.group(1)) == items, f"{doc.name}: {m.group(0)}"
