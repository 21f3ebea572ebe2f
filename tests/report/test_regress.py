"""hil regress: a worse candidate fails naming the metric; an unchanged one passes."""

import dataclasses

import pytest

from hil.report.regress import compare, format_comparison
from hil.results import Tolerances

SCENARIOS = ("static", "linear", "circle", "windy")


@pytest.fixture
def baseline(landing):
    """20 good landings: deviations 2-6 cm, about 20 s each."""
    return [
        landing(name, seed, deviation=0.02 + 0.01 * ((seed + i) % 5), time_s=20.0 + seed % 3)
        for i, name in enumerate(SCENARIOS)
        for seed in range(1, 6)
    ]


def test_an_unchanged_candidate_passes_with_exit_0_and_every_digest_unchanged(
    cli, results_file, baseline
):
    code, out, _ = cli("regress", "--baseline", results_file(baseline), results_file(baseline))
    assert code == 0, out
    assert "digests: 20 unchanged, 0 changed" in out
    assert out.rstrip().endswith("verdict: no regression beyond the tolerances")


def test_a_candidate_that_misses_more_often_fails_with_exit_1_naming_success_rate(
    cli, results_file, baseline, landing
):
    candidate = [
        dataclasses.replace(r, inside_target=False, deviation_m=0.45, digest="new")
        if r.seed <= 2
        else r
        for r in baseline
    ]
    code, out, _ = cli("regress", "--baseline", results_file(baseline), results_file(candidate))
    assert code == 1
    assert "verdict: REGRESSION in success_rate" in out
    assert "Fisher exact" in out
    assert "digests: 12 unchanged, 8 changed" in out
    assert "static-seed1: inside -> outside" in out


def test_larger_deviations_fail_naming_the_deviation_metric(results_file, baseline, cli):
    candidate = [dataclasses.replace(r, deviation_m=r.deviation_m + 0.08) for r in baseline]
    code, out, _ = cli("regress", "--baseline", results_file(baseline), results_file(candidate))
    assert code == 1
    assert "REGRESSION in mean_deviation_m" in out
    assert "Mann-Whitney U" in out


def test_slower_landings_fail_naming_the_time_metric(baseline):
    candidate = [dataclasses.replace(r, time_s=r.time_s + 10.0) for r in baseline]
    cmp = compare(baseline, candidate, Tolerances())
    assert [m.metric for m in cmp.regressions] == ["mean_time_s"]


def test_new_errors_fail_naming_errors(baseline, run_error):
    candidate = [*baseline[:-1], run_error("windy", 5)]
    cmp = compare(baseline, candidate, Tolerances())
    assert "errors" in [m.metric for m in cmp.regressions]
    assert cmp.digests_changed == ("windy-seed5",)


def test_a_worse_but_insignificant_difference_is_reported_but_not_flagged(landing):
    base = [landing("static", s) for s in range(1, 4)]
    cand = [*base[:2], landing("static", 3, inside=False, deviation=0.4)]
    cmp = compare(base, cand, Tolerances())
    assert not cmp.regressed
    success = cmp.metrics[0]
    assert success.metric == "success_rate"
    assert success.worse_by == pytest.approx(1 / 3)
    assert success.p_value == pytest.approx(0.5)
    assert "worse, not significant at 0.05" in format_comparison(cmp, "a", "b")


def test_a_better_candidate_passes(baseline):
    candidate = [dataclasses.replace(r, deviation_m=r.deviation_m / 2) for r in baseline]
    cmp = compare(baseline, candidate, Tolerances())
    assert not cmp.regressed
    assert cmp.metrics[1].worse_by < 0


def test_tolerances_come_from_the_candidate_and_the_command_line_overrides_them(
    cli, results_file, baseline
):
    candidate = [dataclasses.replace(r, deviation_m=r.deviation_m + 0.08) for r in baseline]
    loose = Tolerances(max_deviation_increase_m=0.10)
    base_path, cand_path = results_file(baseline), results_file(candidate, loose)
    assert cli("regress", "--baseline", base_path, cand_path)[0] == 0
    code, out, _ = cli(
        "regress", "--baseline", base_path, cand_path, "--max-deviation-increase", "0.05"
    )
    assert code == 1
    assert "mean_deviation_m" in out.splitlines()[-1]


def test_runs_present_on_one_side_only_are_counted(baseline):
    cmp = compare(baseline, baseline[:-2], Tolerances())
    assert cmp.only_in_baseline == ("windy-seed4", "windy-seed5")
    assert cmp.digests_unchanged == 18


def test_runs_missing_from_one_side_are_listed_and_fail_unless_allowed(cli, results_file, baseline):
    """Issue 33: two suites of different runs said "no regression" with runs missing."""
    fewer = [r for r in baseline if r.scenario != "windy"] + [
        dataclasses.replace(baseline[0], seed=9)
    ]
    base, cand = results_file(baseline), results_file(fewer)
    code, out, _ = cli("regress", "--baseline", base, cand)
    assert code == 1, out
    assert "only in baseline (5 runs): windy-seed1, windy-seed2" in out
    assert "only in candidate (1 runs): static-seed9" in out
    assert out.rstrip().splitlines()[-1].startswith("verdict: INCOMPLETE: 6 runs missing")
    code, out, _ = cli("regress", "--baseline", base, cand, "--allow-missing")
    assert code == 0, out
    assert "6 runs missing from one side allowed" in out.splitlines()[-1]
    assert "only in baseline (5 runs)" in out  # still listed


@pytest.mark.parametrize(
    ("overrides", "fragments"),
    [
        ({"format_version": 2}, ["format_version", "expected 1", "found 2"]),
        ({"format": "hil-bench"}, ["format", "'hil-bench'"]),
        ({"results": {"a": 1}}, ["results", "a list"]),
        ({"results": [{"scenario": "static"}]}, ["results[0]", "no such key"]),
    ],
)
def test_a_baseline_of_another_format_is_a_one_line_error_exit_2(
    cli, results_file, baseline, overrides, fragments
):
    bad = results_file(baseline, **overrides)
    code, out, err = cli("regress", "--baseline", bad, results_file(baseline))
    assert code == 2
    assert out == ""
    line = err.strip()
    assert "\n" not in line
    assert line.startswith(f"error: results {bad}: ")
    for fragment in fragments:
        assert fragment in line


def test_a_baseline_that_is_not_json_is_a_one_line_error(cli, tmp_path, results_file, baseline):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    code, _, err = cli("regress", "--baseline", bad, results_file(baseline))
    assert code == 2
    assert err.startswith(f"error: results {bad}: line 1")


def test_hil_suite_checks_its_baseline_before_running_anything(cli, tmp_path, results_file):
    suite = tmp_path / "s.toml"
    suite.write_text('scenarios = ["static"]\nseeds = 100\n')
    code, out, err = cli("suite", suite, "--baseline", results_file([], format_version=9))
    assert code == 2
    assert out == ""
    assert "format_version" in err


def test_hil_suite_against_a_baseline_fails_naming_the_metric(
    cli, tmp_path, results_file, monkeypatch, landing
):
    import hil.report.runner as runner_module

    def fake(scenario, seed=None, policy=None, **kwargs):
        return landing(scenario.name, seed, inside=seed > 6, deviation=0.4 if seed <= 6 else 0.05)

    monkeypatch.setattr(runner_module, "run_landing", fake)
    suite = tmp_path / "s.toml"
    suite.write_text('scenarios = ["static"]\nseeds = 10\n')
    base = results_file([landing("static", s) for s in range(1, 11)])
    code, out, _ = cli("suite", suite, "--jobs", "1", "--quiet", "--baseline", base)
    assert code == 1
    assert "REGRESSION in success_rate, mean_deviation_m" in out
    assert out.rstrip().endswith(
        "verdict: FAIL: regression in success_rate; regression in mean_deviation_m"
    )


def with_first_record(change):
    """A results document whose first record is changed by ``change(record) -> value``."""

    def make(landing):
        record = landing("static", 1).to_json()
        return {"results": [change(record)]}

    return make


@pytest.mark.parametrize(
    ("make", "fragments"),
    [
        (lambda _: {"suite": []}, ["suite: expected an object"]),
        (lambda _: {"suite": {"tolerances": {"min_success_rate": "high"}}}, ["min_success_rate"]),
        (with_first_record(lambda r: 5), ["results[0]: expected an object, found 5"]),
        (with_first_record(lambda r: {"scenario": "static", "error": "x"}), ["an error record"]),
        (with_first_record(lambda r: {**r, "seed": "1"}), ["results[0].seed", "right type"]),
        (with_first_record(lambda r: {**r, "landed": 1}), ["results[0].landed"]),
        (with_first_record(lambda r: {**r, "deviation_m": "far"}), ["results[0].deviation_m"]),
        (with_first_record(lambda r: {**r, "digest": 7}), ["results[0].digest"]),
    ],
)
def test_a_results_file_with_a_bad_record_or_section_is_a_one_line_error_naming_it(
    cli, results_file, landing, make, fragments
):
    bad = results_file([landing("static", 1)], **make(landing))
    code, out, err = cli("regress", "--baseline", bad, bad)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert err.startswith(f"error: results {bad}: ")
    for fragment in fragments:
        assert fragment in err


@pytest.mark.parametrize(
    ("content", "fragment"),
    [(b"[1, 2]", "expected a 'hil-suite' object, found 'list'"), (b'{"a": "\xff"}', "UTF-8")],
)
def test_a_results_file_that_is_not_a_results_object_is_a_one_line_error(
    cli, tmp_path, content, fragment
):
    bad = tmp_path / "bad.json"
    bad.write_bytes(content)
    code, _, err = cli("regress", "--baseline", bad, bad)
    assert code == 2
    assert err.count("\n") == 1
    assert fragment in err
