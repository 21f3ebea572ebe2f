"""``--detector cnn``: the shipped CNN finds the helipad where colour alone is fooled."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from hil.cli import main
from hil.detect import load_detector
from hil.detect.cnn import SHIPPED_CNN
from hil.detect.registry import detector_device, detector_name
from hil.detect.scoring import iou, score_detections
from hil.learn.detector_data import draw_spec, render_spec

from .held_out_frames import HELD_OUT, hsv_fooled
from .held_out_frames import box as _box

SCENARIO = Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "fixture-hop.toml"


@pytest.fixture(scope="module")
def cnn():
    return load_detector("cnn")


def test_the_shipped_cnn_loads_from_its_file_and_says_what_it_is(cnn):
    assert SHIPPED_CNN.is_file()
    assert (SHIPPED_CNN.parent / "cnn.onnx.toml").is_file()
    # Two stages: the sidecar names the second, shipped beside it.
    assert cnn.refiner is not None
    assert cnn.refiner.source == str(SHIPPED_CNN.parent / "cnn.refine.onnx")
    assert detector_name(cnn) == "cnn"
    assert detector_device(cnn)[0] == "cpu"
    assert cnn.input_size == (320, 192)


def test_on_held_out_renders_up_to_20_m_it_finds_the_target_and_nothing_else(cnn):
    rng = np.random.default_rng(20261223)
    pairs = []
    while len(pairs) < 40:
        spec = draw_spec(rng, HELD_OUT)
        if spec.altitude_m > 20.0:
            continue
        frame, truth = render_spec(spec)
        pairs.append((truth, _box(cnn.detect(frame))))
    score = score_detections(pairs)
    assert score.with_target >= 30
    # The goals up to 20 m: recall >= 95%, false positives <= 1% of frames
    # (here at most one of the 40).
    assert score.recall >= 0.95, score
    assert score.false_positive_rate <= 1 / 40, score


def test_beside_a_red_tarp_and_car_the_cnn_takes_the_helipad_where_hsv_takes_a_distractor(cnn):
    """Frames where HSV's box is a distractor's: the CNN's box is the target's."""
    frames = list(itertools.islice(hsv_fooled(5, (3.0, 15.0), tries=200), 8))
    assert len(frames) == 8
    right = 0
    for frame, truth in frames:
        c = _box(cnn.detect(frame))
        right += c is not None and iou(c, truth) >= 0.5
    assert right >= 6, (right, len(frames))


def test_hil_land_with_the_cnn_lands_and_replay_loads_it_back(tmp_path, capsys):
    log = tmp_path / "cnn.mcap"
    code = main(
        ["land", "--scenario", str(SCENARIO), "--detector", "cnn", "--record", str(log),
         "--json"]
    )  # fmt: skip
    landed = json.loads(capsys.readouterr().out)
    assert code == 0, landed
    assert landed["detector"] == "cnn"
    assert landed["inside_target"]
    assert main(["replay", str(log), "--json"]) == 0
    replayed = json.loads(capsys.readouterr().out)
    assert replayed["detector"] == "cnn"
    assert replayed["divergent_frames"] == 0
    assert replayed["digest"] == landed["digest"]
