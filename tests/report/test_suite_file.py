"""Suite files: what they hold, and one-line errors naming the file and the key."""

import textwrap
from pathlib import Path

import pytest

from hil.defaults import DEFAULT_DETECTOR
from hil.report.errors import SuiteError
from hil.report.suite_file import load_suite, parse_suite
from hil.results import Tolerances
from hil.sim.scenario import builtin_scenarios

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def suite_file(tmp_path):
    def write(text, name="s.toml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


def test_the_release_suite_covers_every_builtin_scenario():
    suite = load_suite(REPO / "fixtures" / "suites" / "release.toml")
    assert sorted(s.name for s in suite.scenarios) == builtin_scenarios()
    assert suite.seeds == tuple(range(1, 11))
    assert suite.policy_spec == "baseline"
    # The gate flies the default detector (issue 28), whatever that is.
    assert suite.detector == DEFAULT_DETECTOR == "fused"
    assert suite.tolerances.min_success_rate == 0.9


def test_a_seed_count_means_seeds_one_to_n_and_a_list_is_kept_in_order():
    assert parse_suite('scenarios = ["static"]\nseeds = 3\n').seeds == (1, 2, 3)
    assert parse_suite('scenarios = ["static"]\nseeds = [7, 0, 3]\n').seeds == (7, 0, 3)


def test_defaults_are_ten_seeds_the_baseline_fused_linear_and_default_tolerances():
    suite = parse_suite('scenarios = ["static"]\n', default_name="quick")
    assert suite.name == "quick"
    assert suite.seeds == tuple(range(1, 11))
    assert (suite.policy_spec, suite.detector, suite.geometry) == ("baseline", "fused", "linear")
    assert suite.tolerances == Tolerances()


def test_disabled_branches_are_appended_to_the_policy_spec():
    suite = parse_suite('scenarios = ["static"]\ndisable_branches = ["side", "yaw"]\n')
    assert suite.policy_spec == "baseline:no-yaw,no-side"
    assert suite.with_policy("baseline").policy_spec == "baseline"


def test_jobs_come_in_scenario_order_then_seed_order_with_readable_ids():
    suite = parse_suite('scenarios = ["linear", "static"]\nseeds = [2, 1]\n')
    assert [j.id for j in suite.jobs()] == [
        "linear-seed2",
        "linear-seed1",
        "static-seed2",
        "static-seed1",
    ]
    assert [j.index for j in suite.jobs()] == [0, 1, 2, 3]


def test_scenario_paths_are_relative_to_the_suite_file(tmp_path, monkeypatch, suite_file):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "slow.toml").write_text('name = "slow"\n[platform]\nspeed_mps = 0.1\n')
    path = suite_file('scenarios = ["static", "mine/slow.toml"]\n')
    monkeypatch.chdir("/")
    suite = load_suite(path)
    assert [s.name for s in suite.scenarios] == ["static", "slow"]
    assert suite.scenarios[1].platform.speed_mps == 0.1


@pytest.mark.parametrize(
    ("toml", "fragments"),
    [
        ('scenarios = ["moon"]\n', ["scenarios[0]", "'moon'", "linear"]),
        ('scenarios = ["static", "gone.toml"]\n', ["scenarios[1]", "gone.toml", "no such file"]),
        ('scenarios = ["static", "static"]\n', ["scenarios[1]", "'static'"]),
        ("scenarios = []\n", ["scenarios", "non-empty list"]),
        ('scenarios = "static"\n', ["scenarios", "'static'"]),
        ("seeds = 3\n", ["scenarios", "no scenarios key"]),
        ('scenarios = ["static"]\nseeds = [1, -2]\n', ["seeds", "[1, -2]"]),
        ('scenarios = ["static"]\nseeds = [1, 1]\n', ["seeds", "distinct"]),
        ('scenarios = ["static"]\nseeds = 0\n', ["seeds", "0"]),
        ('scenarios = ["static"]\nseeds = "ten"\n', ["seeds", "'ten'"]),
        ('scenarios = ["static"]\nseeds = [1.5]\n', ["seeds", "1.5"]),
        (
            'scenarios = ["static"]\n[tolerances]\nalpha = "high"\n',
            ["[tolerances] alpha", "'high'"],
        ),
        ('scenarios = ["static"]\n[tolerances]\nalpha = 1.5\n', ["[tolerances] alpha", "(0, 1)"]),
        (
            'scenarios = ["static"]\n[tolerances]\nmax_new_errors = 0.5\n',
            ["[tolerances] max_new_errors", "0.5"],
        ),
        (
            'scenarios = ["static"]\n[tolerances]\nmin_success_rate = true\n',
            ["[tolerances] min_success_rate", "True"],
        ),
        ('scenarios = ["static"]\n[tolerances]\nslack = 1\n', ["[tolerances] slack", "unknown"]),
        ('scenarios = ["static"]\ntolerances = 3\n', ["[tolerances]", "a table"]),
        ('scenarios = ["static"]\nrepeat = 2\n', ["repeat", "unknown key"]),
        ('scenarios = ["static"]\npolicy = "ppo-v9"\n', ["policy", "'ppo-v9'", "baseline"]),
        ('scenarios = ["static"]\ndisable_branches = ["roll"]\n', ["disable_branches", "roll"]),
        ('scenarios = ["static"]\ndetector = "dronet"\n', ["detector", "'dronet'", "'hsv'"]),
        ('scenarios = ["static"]\ngeometry = "curved"\n', ["geometry", "'curved'"]),
        ('scenarios = ["static"\n', ["s.toml", "line"]),
    ],
)
def test_a_bad_suite_gives_one_line_naming_file_and_key(cli, suite_file, toml, fragments):
    path = suite_file(toml)
    code, out, err = cli("suite", path, "--jobs", "1")
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: suite {path}")
    for fragment in fragments:
        assert fragment in lines[0]


def test_a_bad_scenario_inside_a_suite_names_both_files(tmp_path, suite_file):
    (tmp_path / "broken.toml").write_text("[uav]\nspeed_mps = 'fast'\n")
    path = suite_file('scenarios = ["broken.toml"]\n')
    with pytest.raises(SuiteError) as info:
        load_suite(path)
    message = str(info.value)
    assert "s.toml: scenarios[0]" in message
    assert "broken.toml: [uav] speed_mps" in message
    assert "\n" not in message


def test_a_missing_suite_file_is_named(cli, tmp_path):
    code, _, err = cli("suite", tmp_path / "nope.toml")
    assert code == 2
    assert err.startswith("error: suite ")
    assert "nope.toml" in err
    assert "no such file" in err


def test_suite_errors_survive_a_worker_process_by_pickling():
    import pickle

    error = SuiteError("s.toml", "seeds", "a count", -1)
    again = pickle.loads(pickle.dumps(error))
    assert str(again) == str(error)
    assert again.key == "seeds"
