"""An ONNX detector built by the test flies real landings: in process, replayed, over Zenoh."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from hil.cli import main
from hil.log.reader import open_log

from .onnx_helpers import red_detector

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def red(tmp_path_factory):
    """The hand-set red-pixel detector in the YOLOv8 layout (a third-party layout)."""
    return red_detector(tmp_path_factory.mktemp("det") / "red.onnx")


def hil_json(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out.strip() else None), err


@pytest.fixture(scope="module")
def landed(red, tmp_path_factory):
    """``hil land --detector red.onnx --record``: its exit code, JSON and log."""
    log = tmp_path_factory.mktemp("rec") / "onnx.mcap"
    argv = ["land", "--scenario", SCENARIO, "--detector", red, "--record", log, "--json"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):  # capsys is per test, this run is per module
        code = main([str(a) for a in argv])
    return code, json.loads(out.getvalue()), log


def test_hil_land_with_the_onnx_detector_lands_inside_and_replay_reads_the_detector_back(
    red, landed, capsys
):
    code, land, log = landed
    assert code == 0
    assert land["inside_target"]
    assert land["detector"] == str(red)
    with open_log(log) as reader:
        meta = reader.metadata["hil"]
    assert (meta["detector"], meta["detector_device"]) == (str(red), "cpu")
    code, again, _ = hil_json(capsys, "replay", log, "--json")
    assert code == 0
    assert again["detector"] == str(red)
    assert again["divergent_frames"] == 0
    assert again["digest"] == land["digest"]
    # --detector overrides the recording's: HSV's boxes differ, so do the outputs.
    code, hsv, _ = hil_json(capsys, "replay", log, "--detector", "hsv", "--json")
    assert code == 0
    assert hsv["detector"] == "hsv"
    assert hsv["divergent_frames"] > 0
    assert hsv["digest"] != land["digest"]


def test_hil_up_in_lockstep_with_the_onnx_detector_gives_the_in_process_digest(red, landed, capsys):
    pytest.importorskip("zenoh")
    code, up, err = hil_json(
        capsys, "up", "--lockstep", "--scenario", SCENARIO, "--detector", red, "--json"
    )
    assert code == 0, err
    # The runner process built the same detector from the spec: the same outputs.
    assert up["digest"] == landed[1]["digest"]
    assert (up["detector"], up["detector_device"]) == (str(red), "cpu")


def test_a_live_hil_up_run_with_the_onnx_detector_is_judged_by_hil_budget(red, tmp_path, capsys):
    pytest.importorskip("zenoh")
    short = tmp_path / "short.toml"
    short.write_text(SCENARIO.read_text().replace("timeout_s = 20.0", "timeout_s = 3.0"))
    code, report, err = hil_json(
        capsys, "budget", "--live", "--scenario", short, "--detector", red, "--device", "cpu",
        "--json",
    )  # fmt: skip
    assert code in (0, 1), err  # the verdict is measured here, not judged (tools/bench_*.py)
    assert {"transport", "decode", "detect", "control"} <= set(report["stages"])
    assert report["e2e"]["count"] > 0
    assert report["skipped_messages"] == 0
    # The log says which detector ran, and where: the stage timings name stages only.
    assert report["detector"]["detector"] == str(red)
    assert report["detector"]["device"] == "cpu"
