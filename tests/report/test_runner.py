"""The suite runner: parallel, ordered, and a crashing run is an error record."""

import json

import pytest

import hil.report.runner as runner_module
from hil.report.runner import run_suite
from hil.report.suite_file import parse_suite
from hil.report.summary import format_suite_summary, suite_verdict
from hil.results import RunError, read_results

from ..json_contract import check_documented


def test_the_smoke_suite_passes_and_prints_the_paper_table_and_totals(smoke_cli_run):
    assert smoke_cli_run.code == 0, smoke_cli_run.out
    out = smoke_cli_run.out
    assert "## static: 2/2 inside the target" in out
    assert "Average distance from the center" in out
    assert "Landings inside target" in out
    assert "95% CI" in out
    assert "median" in out
    assert "p95" in out
    assert "mean time to land" in out
    assert "target-lost frames" in out
    assert out.rstrip().endswith("verdict: PASS")


def test_progress_goes_to_stderr_one_line_per_run_when_not_a_terminal(smoke_cli_run):
    lines = smoke_cli_run.err.strip().splitlines()
    assert len(lines) == 4
    assert lines[-1].startswith("[4/4] ")


def test_the_json_holds_the_totals_and_one_land_record_per_run_in_job_order(smoke_cli_run):
    doc = json.loads(smoke_cli_run.json_path.read_text())
    check_documented(doc)
    assert (doc["format"], doc["format_version"]) == ("hil-suite", 1)
    assert doc["suite"]["name"] == "smoke"
    assert doc["totals"]["runs"] == 4
    assert doc["totals"]["errors"] == 0
    assert set(doc["scenarios"]) == {"static", "linear"}
    ids = [(r["scenario"], r["seed"]) for r in doc["results"]]
    assert ids == [("static", 1), ("static", 2), ("linear", 1), ("linear", 2)]
    for record in doc["results"]:
        assert len(record["digest"]) == 64
        assert {"landed", "inside_target", "deviation_m", "time_s", "wall_s"} <= set(record)


def test_one_job_and_two_jobs_give_the_same_per_run_digests(smoke_cli_run, smoke_one_job_json):
    two_jobs = read_results(smoke_cli_run.json_path).records
    one_job = read_results(smoke_one_job_json).records
    assert len(one_job) == 4
    assert [(r.scenario, r.seed, r.digest) for r in one_job] == [
        (r.scenario, r.seed, r.digest) for r in two_jobs
    ]


@pytest.fixture
def flaky_run_landing(monkeypatch, landing):
    """run_landing that raises for seed 2 and returns a synthetic landing otherwise."""

    def fake(scenario, seed=None, policy=None, **kwargs):
        if seed == 2:
            raise RuntimeError("the detector fell over")
        return landing(scenario.name, seed)

    monkeypatch.setattr(runner_module, "run_landing", fake)


@pytest.mark.usefixtures("flaky_run_landing")
def test_a_run_that_raises_is_an_error_record_and_the_suite_goes_on():
    suite = parse_suite('scenarios = ["static", "linear"]\nseeds = 3\n')
    run = run_suite(suite, jobs=1)
    assert len(run.records) == 6
    errors = [r for r in run.records if isinstance(r, RunError)]
    assert [(e.scenario, e.seed) for e in errors] == [("static", 2), ("linear", 2)]
    assert errors[0].error == "RuntimeError: the detector fell over"
    assert "Traceback" in errors[0].detail
    assert errors[0].to_json()["error"] == errors[0].error
    summary = format_suite_summary(run)
    assert "error static-seed2: RuntimeError: the detector fell over" in summary
    assert "runs 6 (2 errors)" in summary
    assert suite_verdict(run.records, suite.tolerances) == ["errors: 2 run(s) raised"]


def test_hil_suite_exits_1_when_a_run_raised_and_writes_the_error_record(
    cli, tmp_path, crashing_policy
):
    path = tmp_path / "s.toml"
    path.write_text(f'scenarios = ["static"]\nseeds = 2\npolicy = "{crashing_policy}"\n')
    code, out, _ = cli("suite", path, "--jobs", "1", "--json", tmp_path / "r.json", "--quiet")
    assert code == 1
    assert "verdict: FAIL: errors: 2 run(s) raised" in out
    records = read_results(tmp_path / "r.json").records
    assert [(r.scenario, r.seed) for r in records] == [("static", 1), ("static", 2)]
    for record in records:
        assert isinstance(record, RunError)
        assert record.error == "RuntimeError: the network fell over"
        assert "in act" in record.detail  # the traceback down to the policy


def test_a_success_rate_below_the_floor_fails_the_suite(landing):
    suite = parse_suite('scenarios = ["static"]\n[tolerances]\nmin_success_rate = 0.75\n')
    records = [landing(seed=s, inside=s != 1) for s in range(1, 5)]
    assert suite_verdict(records, suite.tolerances) == []
    records[1] = landing(seed=2, inside=False)
    (reason,) = suite_verdict(records, suite.tolerances)
    assert reason.startswith("success_rate: 50.0% is below min_success_rate 75.0%")


def test_seeds_and_policy_can_be_overridden_on_the_command_line(cli, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('scenarios = ["short.toml"]\nseeds = [9]\n')
    (tmp_path / "short.toml").write_text('name = "short"\n[run]\ntimeout_s = 0.5\n')
    out = tmp_path / "r.json"
    argv = ("--seeds", "2", "--policy", "baseline:no-yaw", "--jobs", "1", "--json", out)
    cli("suite", path, *argv, "--quiet")
    records = read_results(out).records
    assert [(r.scenario, r.seed, r.policy) for r in records] == [
        ("short", 1, "baseline:no-yaw"),
        ("short", 2, "baseline:no-yaw"),
    ]
    assert all(r.frames_processed > 0 and not r.landed for r in records)  # flown, briefly
