"""The detector registry and its wiring: suites, suite files, launch files, the runner, results."""

from __future__ import annotations

import argparse
import dataclasses

import pytest
from hil_adapters import jetson_runner

from hil.detect import (
    DEFAULT_DETECTOR,
    DetectorSpecError,
    HsvDetector,
    detector_device,
    detector_name,
    detector_names,
    load_detector,
    register_detector,
)
from hil.detect import registry as registry_module
from hil.detect.fused import FusedDetector
from hil.report.errors import SuiteError
from hil.report.runner import run_job
from hil.report.suite_file import parse_suite
from hil.results import LandingResult, RunError
from hil.results.file import record_from_json
from hil.up.launch import parse_launch, with_runner_options

from .onnx_helpers import constant_detector, encode, write_sidecar


@pytest.fixture
def onnx_file(tmp_path):
    value = encode("plain", [[10, 10, 30, 30]], [0.9], [0], 1, input_w=96, input_h=64)
    path = constant_detector(tmp_path / "const.onnx", value)
    write_sidecar(path, '[output]\nlayout = "plain"\n')
    return path


def test_fused_is_the_default_and_hsv_and_cnn_stay_by_name():
    # Issue 28: the CNN's robustness with the colour mask's edge (docs/detectors.md).
    assert DEFAULT_DETECTOR == "fused"
    default = load_detector(DEFAULT_DETECTOR)
    assert isinstance(default, FusedDetector)
    assert (detector_name(default), detector_device(default)[0]) == ("fused", "cpu")
    det = load_detector("hsv")
    assert isinstance(det, HsvDetector)
    assert detector_names() == ["cnn", "fused", "hsv"]
    assert detector_name(det) == "hsv"
    assert detector_device(det) == ("cpu", "OpenCV on the CPU")
    assert detector_name(load_detector("cnn")) == "cnn"


def test_a_registered_detector_loads_by_name_and_names_must_not_be_paths():
    register_detector("test-never", lambda device: HsvDetector())
    try:
        assert "test-never" in detector_names()
        assert isinstance(load_detector("test-never", "cuda"), HsvDetector)
        with pytest.raises(DetectorSpecError, match="a name not registered yet"):
            register_detector("test-never", lambda device: HsvDetector())
    finally:
        registry_module._FACTORIES.pop("test-never")
    for bad in ("", "a/b", "x.onnx"):
        with pytest.raises(DetectorSpecError, match="not a path"):
            register_detector(bad, lambda device: HsvDetector())


def test_an_onnx_detector_is_named_by_its_path_and_its_device(onnx_file):
    det = load_detector(str(onnx_file), "auto")
    assert detector_name(det) == str(onnx_file)
    device, note = detector_device(det)
    assert device in ("cpu", "cuda")
    assert "ExecutionProvider" in note


def test_a_suite_files_onnx_detector_is_relative_to_the_file_and_reaches_every_job(
    onnx_file, tmp_path
):
    text = 'scenarios = ["static"]\nseeds = 2\ndetector = "const.onnx"\n'
    suite = parse_suite(text, "s.toml", base=tmp_path)
    assert suite.detector == str(onnx_file)
    assert {job.detector for job in suite.jobs()} == {str(onnx_file)}
    assert suite.to_json()["detector"] == str(onnx_file)
    with pytest.raises(SuiteError) as info:
        parse_suite('scenarios = ["static"]\ndetector = "dronet"\n', "s.toml", base=tmp_path)
    assert str(info.value) == (
        "suite s.toml: detector: expected one of 'cnn', 'fused', 'hsv', a plugin MODULE:FACTORY "
        "or a PATH.onnx, found 'dronet'"
    )
    (tmp_path / "gone.onnx.toml").write_text('[output]\nlayout = "plain"\n')
    with pytest.raises(SuiteError) as info:
        parse_suite('scenarios = ["static"]\ndetector = "gone.onnx"\n', "s.toml", base=tmp_path)
    assert str(info.value).startswith(
        f"suite s.toml: detector: expected a detector that loads, found detector file "
        f"{tmp_path / 'gone.onnx'}: expected an ONNX file, found no such file"
    )
    with pytest.raises(DetectorSpecError):
        suite.with_detector("dronet")
    assert suite.with_detector("cnn").detector == "cnn"
    assert suite.with_detector("hsv").detector == "hsv"


def test_a_suite_job_runs_its_detector_and_its_record_names_it(onnx_file, tmp_path):
    suite = parse_suite(
        'scenarios = ["static"]\nseeds = [1]\ndetector = "const.onnx"\n', "s.toml", base=tmp_path
    )
    job = suite.jobs()[0]
    short = dataclasses.replace(job.scenario, timeout_s=0.5)
    record, _ = run_job(dataclasses.replace(job, scenario=short))
    assert not isinstance(record, RunError), record
    assert record.detector == str(onnx_file)
    assert record.frames_processed > 0


def test_results_written_before_the_detector_field_still_read_as_hsv():
    result = LandingResult(
        "static", 1, "baseline", "linear", True, True, True, 0.1, 0.0, 0.0, 5.0, 40, 0, 0,
        "LANDED", "ab", 1.0,
    )  # fmt: skip
    raw = result.to_json()
    assert raw["detector"] == "hsv"
    del raw["detector"]
    assert record_from_json("old.json", 0, raw) == result


def test_the_launch_file_and_the_command_line_give_the_runner_its_detector_and_device():
    launch = parse_launch('[nodes.jetson_runner]\ndetector = "a.onnx"\ndevice = "cpu"\n')
    assert launch.nodes["jetson_runner"].values == {"detector": "a.onnx", "device": "cpu"}
    later = with_runner_options(launch, detector="b.onnx", device="cuda")
    # The command line's win over the launch file's.
    assert later.nodes["jetson_runner"].values == {"detector": "b.onnx", "device": "cuda"}
    assert later.node_options("jetson_runner")[-4:] == ["--detector", "b.onnx", "--device", "cuda"]
    assert with_runner_options(launch) is launch
    parser = argparse.ArgumentParser()
    jetson_runner.add_arguments(parser)
    args = parser.parse_args(["--scenario", "static", *later.node_options("jetson_runner")])
    config = jetson_runner.config_from_args(args)
    assert (config.detector, config.device) == ("b.onnx", "cuda")
    default = jetson_runner.config_from_args(parser.parse_args(["--scenario", "static"]))
    assert (default.detector, default.device) == ("fused", "auto")
