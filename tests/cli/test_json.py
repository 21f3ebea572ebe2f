"""docs/json.md against the real ``--json`` output of each command, run in process.

The commands that need other processes, a network or minutes (``hil up``,
``hil train``, ``hil compress``, ``hil suite``, ``hil record``) are checked where
their own tests already run them (tests/adapters, tests/learn, tests/report,
tests/bus) with the same `check_documented`.
"""

import json
import shutil
from pathlib import Path

import pytest

from hil.cli import main
from hil.jsonout import FORMATS, document
from hil.report.envelope import FORMAT as ENVELOPE_FORMAT
from hil.report.envelope import FORMAT_VERSION as ENVELOPE_VERSION
from hil.results.bridge_report import BRIDGE_FORMAT, BRIDGE_FORMAT_VERSION
from hil.results.file import FORMAT, FORMAT_VERSION

from ..json_contract import check_documented, contracts

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "fixtures/logs/landing.mcap"


def _json(capsys, *argv, code=0):
    assert main(list(argv)) == code
    return json.loads(capsys.readouterr().out)


def test_every_format_hil_writes_is_documented_and_nothing_else():
    documented = contracts()
    assert {name: c.version for name, c in documented.items()} == FORMATS
    assert FORMATS[FORMAT] == FORMAT_VERSION  # the suite file keeps its own constant
    assert FORMATS[ENVELOPE_FORMAT] == ENVELOPE_VERSION  # and so does the envelope file
    assert FORMATS[BRIDGE_FORMAT] == BRIDGE_FORMAT_VERSION  # and the bridge's report


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_each_format_has_one_example_with_exactly_its_keys(name):
    contract = contracts()[name]
    assert len(contract.examples) == 1, f"{name}: one JSON example"
    assert check_documented(contract.examples[0]) == contract
    assert {"format", "format_version"} <= contract.required


def test_the_check_fails_on_an_undocumented_or_a_missing_key():
    example = dict(contracts()["hil-convert"].examples[0])
    with pytest.raises(AssertionError, match=r"not in json\.md"):
        check_documented({**example, "surprise": 1})
    del example["messages"]
    with pytest.raises(AssertionError, match="missing"):
        check_documented(example)
    with pytest.raises(ValueError, match="envelope"):
        document("hil-convert", {"format": "mcap"})


def test_land(capsys, tmp_path):
    # A 0.5 s timeout: every key is there whether or not it landed (null deviation).
    scenario = tmp_path / "short.toml"
    scenario.write_text("[uav]\nstart_m = [-0.6, 0.3, 2.2]\n[run]\ntimeout_s = 0.5\n")
    doc = _json(capsys, "land", "--scenario", str(scenario), "--json", code=1)
    check_documented(doc)
    assert doc["format"] == "hil-land"
    assert doc["deviation_m"] is None


def test_replay_budget_info(capsys):
    replay = _json(capsys, "replay", str(LOG), "--end", "0.5", "--json")
    assert check_documented(replay).name == "hil-replay"
    assert replay["log_format"] == "mcap"
    assert check_documented(_json(capsys, "budget", str(LOG), "--json")).name == "hil-budget"
    info = _json(capsys, "info", str(LOG), "--json")
    assert check_documented(info).name == "hil-info"
    assert info["log_format"] == "mcap"


def test_scenarios(capsys):
    doc = _json(capsys, "scenarios", "--json")
    check_documented(doc)
    assert "linear" in {s["name"] for s in doc["scenarios"]}


def test_convert_and_recover(capsys, tmp_path):
    doc = _json(capsys, "convert", str(LOG), str(tmp_path / "out.bag"), "--json")
    assert check_documented(doc).name == "hil-convert"
    whole = tmp_path / "whole.mcap"
    shutil.copyfile(LOG, whole)
    doc = _json(capsys, "log", "recover", str(whole), str(tmp_path / "fixed.mcap"), "--json")
    assert check_documented(doc).name == "hil-recover"
    assert doc["status"] == "ok"
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(LOG.read_bytes()[: LOG.stat().st_size // 2])
    code = main(["log", "recover", str(cut), str(tmp_path / "fixed2.mcap"), "--json"])
    doc = json.loads(capsys.readouterr().out)
    check_documented(doc)  # the same keys when data was lost
    assert doc["status"] != "ok"
    assert doc["exit_code"] == code != 0
