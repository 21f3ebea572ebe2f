"""The ONNX detector's sidecar: what it says, its defaults, and its one-line errors."""

from __future__ import annotations

import pytest

from hil.detect.errors import DetectorFileError
from hil.detect.onnx_sidecar import (
    InputSettings,
    parse_detector_sidecar,
    read_detector_sidecar,
    sidecar_path,
)

FULL = """
[input]
width = 320
height = 192
layout = "nhwc"
channels = "bgr"
scale = 1.0
mean = [103.5, 116.3, 123.7]
std = [57.4, 57.1, 58.4]
resize = "stretch"
interpolation = "pyramid"
pad = 0

[output]
layout = "yolov5"
name = "output"
coordinates = "normalized"
class_index = 3
score_threshold = 0.4
iou_threshold = 0.6
"""


def test_a_complete_sidecar_says_every_setting():
    sc = parse_detector_sidecar(FULL, "d.onnx.toml")
    i, o = sc.input, sc.output
    assert (i.width, i.height, i.layout, i.channels, i.resize, i.pad) == (
        320,
        192,
        "nhwc",
        "bgr",
        "stretch",
        0,
    )
    assert (i.scale, i.mean, i.std) == (1.0, (103.5, 116.3, 123.7), (57.4, 57.1, 58.4))
    assert i.interpolation == "pyramid"
    assert (o.layout, o.name, o.coordinates, o.class_index) == ("yolov5", "output", "normalized", 3)
    assert (o.score_threshold, o.iou_threshold) == (0.4, 0.6)
    assert sc.source == "d.onnx.toml"


def test_only_the_layout_is_required_and_the_rest_are_ultralytics_defaults():
    sc = parse_detector_sidecar('[output]\nlayout = "yolov8"\n')
    assert sc.input == InputSettings()
    assert (sc.input.channels, sc.input.resize, sc.input.pad) == ("rgb", "letterbox", 114)
    assert sc.input.interpolation == "linear"
    assert sc.input.scale == pytest.approx(1 / 255)
    assert (sc.output.class_index, sc.output.coordinates, sc.output.name) == (0, None, None)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            '[output]\nlayout = "yolov7"\n',
            "detector file s.toml: [output] layout: expected one of 'darknet', 'yolov5', "
            "'yolov8', 'plain', found 'yolov7'",
        ),
        (
            "[input]\nwidth = 320\n",
            "detector file s.toml: [output] layout: expected one of 'darknet', 'yolov5', "
            "'yolov8', 'plain', found no layout (the graph's shape alone does not say it)",
        ),
        (
            '[output]\nlayout = "plain"\nclass = 0\n',
            "detector file s.toml: [output] class: expected one of the keys layout, name, "
            "coordinates, class_index, score_threshold, iou_threshold, found unknown key 'class'",
        ),
        (
            '[model]\nx = 1\n[output]\nlayout = "plain"\n',
            "detector file s.toml: [model]: expected the sections [input], [output] and "
            "[refine], found unknown section [model]",
        ),
        (
            '[input]\nstd = [1.0, 0.0, 1.0]\n[output]\nlayout = "plain"\n',
            "detector file s.toml: [input] std: expected a list of 3 finite numbers, none of "
            "them 0, found [1.0, 0.0, 1.0]",
        ),
        (
            '[input]\ninterpolation = "area"\n[output]\nlayout = "plain"\n',
            "detector file s.toml: [input] interpolation: expected one of 'linear', 'pyramid', "
            "found 'area'",
        ),
        (
            '[input]\npad = 300\n[output]\nlayout = "plain"\n',
            "detector file s.toml: [input] pad: expected an integer in [0, 255], found 300",
        ),
        (
            '[output]\nlayout = "plain"\nclass_index = -1\n',
            "detector file s.toml: [output] class_index: expected an integer >= 0, found -1",
        ),
        (
            '[output]\nlayout = "plain"\nscore_threshold = 1.5\n',
            "detector file s.toml: [output] score_threshold: expected a number in [0, 1], "
            "found 1.5",
        ),
    ],
)
def test_a_bad_sidecar_is_one_line_naming_the_file_and_the_key(text, message):
    with pytest.raises(DetectorFileError) as info:
        parse_detector_sidecar(text, "s.toml")
    assert str(info.value) == message


def test_a_sidecar_that_is_not_toml_names_the_file(tmp_path):
    with pytest.raises(DetectorFileError, match=r"^detector file s\.toml"):
        parse_detector_sidecar("[output\n", "s.toml")


def test_an_onnx_file_without_its_sidecar_says_where_the_sidecar_should_be(tmp_path):
    onnx = tmp_path / "d.onnx"
    assert sidecar_path(onnx) == tmp_path / "d.onnx.toml"
    with pytest.raises(DetectorFileError) as info:
        read_detector_sidecar(onnx)
    assert str(info.value).startswith(f"detector file {tmp_path / 'd.onnx.toml'}: expected")
    assert str(info.value).endswith("found no such file")
