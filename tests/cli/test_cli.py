"""The `hil` command's front door: exit codes and one-line errors (docs/architecture.md §10)."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hil.cli import main
from hil.commands.land import real_time_factor


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0]


@pytest.fixture
def scenario_file(tmp_path):
    def write(text, name="custom.toml"):
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write


@pytest.mark.parametrize(
    ("toml", "fragments"),
    [
        ("[uav]\nstart_m = [1.0, 2.0]\n", ["[uav] start_m", "custom.toml"]),
        ("[uav]\nspeed_mps = 'fast'\n", ["[uav] speed_mps", "'fast'"]),
        ("[uav]\naltitude = 3\n", ["altitude", "custom.toml"]),
        ("[platform]\nmotion = 'teleport'\n", ["[platform] motion", "'teleport'"]),
        ("[platform]\nspeed_mps = -1\n", ["[platform] speed_mps", "-1"]),
        ("[platform]\nwaypoints_m = [[1, 2, 3]]\n", ["[platform] waypoints_m"]),
        ("[wind]\nmean_mps = 'north'\n", ["[wind] mean_mps"]),
        ("[camera]\nprofile = 'gopro'\n", ["[camera] profile", "'gopro'"]),
        ("[render]\njpeg_quality = 101\n", ["[render] jpeg_quality", "101"]),
        ("[render]\nground = 'lava'\n", ["[render] ground", "'lava'"]),
        ("[run]\nseed = -3\n", ["[run] seed", "-3"]),
        ("[run]\ntimeout_s = 0\n", ["[run] timeout_s"]),
        ("[run]\nstart_time = 2024-06-01T10:00:00\n", ["[run] start_time", "no offset"]),
        ("[sky]\ncolour = 'blue'\n", ["sky", "custom.toml"]),
        ("[uav\nstart_m = 1\n", ["custom.toml", "line 1"]),
    ],
)
def test_a_bad_scenario_file_gives_one_line_naming_file_and_key(
    capsys, scenario_file, toml, fragments
):
    path = scenario_file(toml)
    code, out, err = run_cli(capsys, "land", "--scenario", str(path))
    assert out == ""
    assert_one_line_error(code, err, *fragments)


def test_an_unknown_builtin_scenario_lists_the_builtins(capsys):
    code, _, err = run_cli(capsys, "land", "--scenario", "moon-landing")
    assert_one_line_error(code, err, "moon-landing", "linear", "static")


def test_a_missing_scenario_file_is_named(capsys, tmp_path):
    code, _, err = run_cli(capsys, "land", "--scenario", str(tmp_path / "nope.toml"))
    assert_one_line_error(code, err, "nope.toml")


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["land", "--scenario", "linear", "--seed", "minus-one"], "--seed"),
        (["land", "--scenario", "linear", "--seed", "-4"], "--seed"),
        (["land", "--scenario", "linear", "--policy", "ppo-v9"], "ppo-v9"),
        (["land", "--scenario", "linear", "--geometry", "curved"], "--geometry"),
        (["land"], "--scenario"),
        (["fly"], "fly"),
        ([], "command"),
    ],
)
def test_bad_usage_gives_one_line_and_exit_2(capsys, argv, fragment):
    code, _, err = run_cli(capsys, *argv)
    assert_one_line_error(code, err, fragment)


def test_scenarios_lists_every_builtin_with_its_description(capsys):
    code, out, _ = run_cli(capsys, "scenarios", "--json")
    assert code == 0
    names = {item["name"] for item in json.loads(out)["scenarios"]}
    assert {
        "static",
        "linear",
        "circle",
        "random-walk",
        "waypoints",
        "windy",
        "high-altitude",
    } <= names


def test_a_real_process_reports_bad_input_without_a_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[platform]\nspeed_mps = 'fast'\n")
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "land", "--scenario", str(bad)],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1
    assert proc.stderr.startswith("error: scenario ")
    assert "bad.toml" in proc.stderr


@pytest.mark.slow
def test_land_linear_seed_1_lands_inside_the_target(capsys):
    code1, out1, _ = run_cli(capsys, "land", "--scenario", "linear", "--seed", "1", "--json")
    first = json.loads(out1)
    assert code1 == 0
    assert first["inside_target"] is True
    assert first["landed"] is True
    assert first["deviation_m"] < 0.3
    assert len(first["digest"]) == 64
    for key in (
        "scenario",
        "seed",
        "landed",
        "inside_target",
        "on_platform",
        "deviation_m",
        "time_s",
        "frames_processed",
        "target_lost_frames",
        "digest",
    ):
        assert key in first
    assert first["frames_processed"] > 0


def test_the_same_landing_twice_gives_the_same_digest_and_frames(capsys):
    # A short complete landing: the property is the same for any scenario.
    fixture = str(Path(__file__).resolve().parents[2] / "fixtures/scenarios/fixture-hop.toml")
    runs = [run_cli(capsys, "land", "--scenario", fixture, "--json") for _ in range(2)]
    (code1, out1, _), (code2, out2, _) = runs
    first, second = json.loads(out1), json.loads(out2)
    assert code1 == code2 == 0
    assert first["landed"] is True
    assert first["digest"] == second["digest"]
    assert first["frames_processed"] == second["frames_processed"] > 0


@pytest.mark.slow
def test_a_landing_that_times_out_exits_1(capsys, scenario_file):
    path = scenario_file("[uav]\nstart_m = [-5.0, 0.0, 6.0]\n[run]\ntimeout_s = 2.0\n")
    code, out, _ = run_cli(capsys, "land", "--scenario", str(path), "--json")
    result = json.loads(out)
    assert code == 1
    assert result["landed"] is False
    assert result["deviation_m"] is None


@pytest.mark.parametrize(
    ("speed", "text"),
    [(0.28, "0.28x"), (0.004, "0.004x"), (1.0, "1x"), (3.46, "3.5x"), (120.4, "120x")],
)
def test_a_run_slower_than_real_time_is_not_0x(speed, text):
    assert real_time_factor(speed) == text
