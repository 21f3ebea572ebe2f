"""A second stage in the sidecar's ``[refine]``: it re-places the box, and its score decides."""

from __future__ import annotations

import numpy as np
import pytest

from hil.cli import main
from hil.detect import DetectorFileError, load_detector
from hil.detect.letterbox import fit_frame
from hil.detect.onnx_sidecar import parse_detector_sidecar

from .onnx_helpers import constant_detector, encode, window_refiner, write_sidecar

FRAME_W, FRAME_H = 1280, 720
IN_W, IN_H = 96, 64
#: The first stage's box, frame pixels (a 320-pixel square): its window at context
#: 2.5 is x 160-960, y -40-760, so a tenth of it is beyond the frame.
BOX = (400.0, 200.0, 720.0, 520.0)
#: The second stage's box in the window's unit square: 0.1 of the window right.
REFINED = (0.6, 0.5, 0.4, 0.4)


def two_stage(tmp_path, refine_table="", *, first_score=0.8, **refiner):
    fit = fit_frame("letterbox", FRAME_W, FRAME_H, IN_W, IN_H)
    value = encode("yolov8", fit.to_input([BOX]), [first_score], [0], 1, input_w=IN_W, input_h=IN_H)
    path = constant_detector(tmp_path / "first.onnx", value)
    window_refiner(tmp_path / "second.onnx", REFINED, **refiner)
    write_sidecar(
        path,
        '[output]\nlayout = "yolov8"\nscore_threshold = 0.05\n'
        f'[refine]\nmodel = "second.onnx"\n{refine_table}',
    )
    return path


def white():
    return np.full((FRAME_H, FRAME_W, 3), 255, np.uint8)


def test_the_refined_box_is_the_windows_box_in_frame_pixels_scored_by_both_stages(tmp_path):
    det = load_detector(str(two_stage(tmp_path)))
    found = det.detect(white())
    assert found.found
    # Window x 160 + 0.6 x 800 = 640 centre, 320 wide; y -40 + 0.5 x 800 = 360.
    assert (found.xmin, found.ymin, found.xmax, found.ymax) == pytest.approx(
        (480.0, 200.0, 800.0, 520.0), abs=0.5
    )
    # The second stage's score is the frame's share of its window (0.9), times 0.8.
    assert found.confidence == pytest.approx(0.8 * 0.9, abs=0.01)


def test_the_second_stage_turns_down_what_the_first_proposes(tmp_path):
    det = load_detector(str(two_stage(tmp_path)))
    # A black frame: the first stage's constant box stands, the second scores 0.
    assert det.first_stage(np.zeros((FRAME_H, FRAME_W, 3), np.uint8))
    assert not det.detect(np.zeros((FRAME_H, FRAME_W, 3), np.uint8)).found
    # The product must reach the threshold: 0.72 does not reach 0.75.
    stricter = load_detector(str(two_stage(tmp_path, "score_threshold = 0.75\n")))
    assert not stricter.detect(white()).found


def test_a_missing_second_stage_is_one_line_naming_the_sidecar_key(tmp_path):
    path = two_stage(tmp_path)
    (tmp_path / "second.onnx").unlink()
    with pytest.raises(DetectorFileError) as info:
        load_detector(str(path))
    message = str(info.value)
    assert message.startswith(f"detector file {path}.toml: [refine] model: expected an ONNX file")
    assert "second.onnx" in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("graph", "words"),
    [
        ({"input_shape": ["k", 3, 64]}, "input windows: expected one float input [K, 3, 64, 64]"),
        ({"input_shape": ["k", 3, 32, 32]}, "found float [k, 3, 32, 32]"),
        ({"columns": 4}, "output: expected [K, 5] rows score, cx, cy, w, h"),
    ],
    ids=["rank-3", "size-32", "four-columns"],
)
def test_a_second_stage_that_does_not_fit_its_table_fails_at_load(tmp_path, capsys, graph, words):
    path = two_stage(tmp_path, **graph)
    with pytest.raises(DetectorFileError) as info:
        load_detector(str(path))
    assert words in str(info.value)
    assert str(info.value).startswith(f"detector file {tmp_path / 'second.onnx'}: ")
    assert main(["land", "--scenario", "static", "--detector", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: detector file")
    assert len(err.splitlines()) == 1


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ("candidates = 3\n", "[refine] model: expected the second stage's ONNX file"),
        ('model = "m.onnx"\ncontext = 0.5\n', "[refine] context: expected a number in [1, 20]"),
        ('model = "m.onnx"\nwindow = 64\n', "[refine]"),
    ],
)
def test_a_bad_refine_table_is_one_line_naming_the_key(table, words):
    with pytest.raises(DetectorFileError) as info:
        parse_detector_sidecar(f'[output]\nlayout = "plain"\n[refine]\n{table}', "m.onnx.toml")
    assert words in str(info.value)
    assert "\n" not in str(info.value)
