"""The second stage: its labels, its windows, its loss and export, and the config's table."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hil.detect.crop import Window, WindowSettings, window_of
from hil.detect.letterbox import fit_frame
from hil.detect.onnx_sidecar import parse_detector_sidecar
from hil.learn.detector_config import (
    DetectorTrainConfigError,
    detector_config_to_dict,
    parse_detector_train_config,
)
from hil.learn.detector_data import INPUT_SIZE, DataConfig
from hil.learn.refine_data import (
    KIND_CANDIDATE,
    KIND_JITTER,
    KIND_RANDOM,
    is_positive,
    mine_windows,
)
from hil.learn.refine_net import RefineNet, decode_refined, export_refiner, refine_loss

from ..detect.onnx_helpers import constant_detector, encode, write_sidecar

TRUTH = (600.0, 300.0, 640.0, 330.0)


def test_a_window_is_positive_when_the_target_sits_in_its_middle_at_a_fair_size():
    centred = window_of(TRUTH, 2.5, 32)
    assert is_positive(centred, TRUTH)
    assert not is_positive(centred, None)
    off = Window(centred.x + int(0.3 * centred.side), centred.y, centred.side)
    assert not is_positive(off, TRUTH)  # the centre at 0.2 of the window
    assert not is_positive(Window(0, 0, 2000), TRUTH)  # a 2 % speck in a huge window
    assert not is_positive(Window(610, 305, 20), TRUTH)  # a window inside the target


@pytest.fixture(scope="module")
def first_stage(tmp_path_factory):
    """A first stage that always proposes the same two boxes (one scoring 0.6)."""
    iw, ih = INPUT_SIZE
    fit = fit_frame("stretch", 1280, 720, iw, ih)
    boxes = fit.to_input([(100.0, 100.0, 160.0, 150.0), (900.0, 500.0, 940.0, 540.0)])
    value = encode("yolov5", boxes, [0.6, 0.3], [0, 0], 1, input_w=iw, input_h=ih)
    path = constant_detector(
        tmp_path_factory.mktemp("first") / "first.onnx", value, input_shape=(1, 3, ih, iw)
    )
    write_sidecar(
        path,
        f'[input]\nwidth = {iw}\nheight = {ih}\nresize = "stretch"\n'
        '[output]\nlayout = "yolov5"\nscore_threshold = 0.05\n',
    )
    return str(path)


def test_windows_are_cut_round_candidates_shifted_truths_and_anywhere_the_same_in_any_processes(
    first_stage,
):
    data = DataConfig(grounds=("grass",), texture_seeds=1, negative_share=0.3)
    settings = WindowSettings(size=32, candidates=1)
    one = mine_windows(first_stage, 0, 2, 6, 1, data, settings, chunk=3)
    two = mine_windows(first_stage, 0, 2, 6, 2, data, settings, chunk=3)
    np.testing.assert_array_equal(one.crops, two.crops)
    np.testing.assert_array_equal(one.labels, two.labels)
    assert one.truths == two.truths
    assert len(one.truths) == 6
    with_target = [f for f, t in enumerate(one.truths) if t is not None]
    for frame in range(6):
        kinds = list(one.kinds[one.frame_of == frame])
        # candidates=1: the best candidate only, two shifted truths where there is one.
        jitters = 2 if frame in with_target else 0
        assert kinds == [KIND_CANDIDATE] + [KIND_JITTER] * jitters + [KIND_RANDOM]
        (k,) = one.candidates_of(frame)
        assert one.scores[k] == pytest.approx(0.6, abs=1e-4)
        assert tuple(one.windows[k]) == (55, 50, 150)  # round the 60 x 50 box, 2.5 x
    assert one.crops.shape[1:] == (32, 32, 3)
    jittered = one.labels[one.kinds == KIND_JITTER]
    assert len(jittered)
    assert jittered.mean() > 0.5
    for k in np.flatnonzero(one.labels > 0):
        x0, y0, x1, y1 = one.boxes[k]
        assert 0.25 <= (x0 + x1) / 2 <= 0.75
        assert 0.25 <= (y0 + y1) / 2 <= 0.75


def test_the_loss_is_lower_for_the_right_box_and_score_than_for_wrong_ones():
    boxes = torch.tensor([[0.3, 0.3, 0.7, 0.6], [0.0, 0.0, 0.0, 0.0]])
    labels = torch.tensor([1.0, 0.0])
    right = torch.tensor([[8.0, 0.0, -0.05, np.log(0.4), np.log(0.3)], [-8.0, 0, 0, 0, 0]])
    wrong = torch.tensor([[-8.0, 0.3, 0.2, np.log(0.1), np.log(0.9)], [8.0, 0, 0, 0, 0]])
    low, parts = refine_loss(right, labels, boxes)
    high, _ = refine_loss(wrong, labels, boxes)
    assert float(low) < 0.01 < 1.0 < float(high)
    assert set(parts) == {"bce", "l1", "giou"}
    # No positive window: the score alone, and no NaN from an empty box term.
    only, _ = refine_loss(right[1:], labels[1:], boxes[1:])
    assert torch.isfinite(only)
    assert float(only) < 0.01


def test_the_exported_second_stage_loads_in_the_sidecar_and_matches_torch(tmp_path):
    torch.manual_seed(0)
    net = RefineNet(32).eval()
    path = tmp_path / "m.refine.onnx"
    export_refiner(net, path)
    from hil.detect.onnx_sidecar import DetectorSidecar
    from hil.detect.refine import load_refiner

    sidecar = parse_detector_sidecar(
        '[input]\nchannels = "bgr"\n[output]\nlayout = "yolov5"\n'
        '[refine]\nmodel = "m.refine.onnx"\nsize = 32\ncandidates = 2\n',
        str(tmp_path / "m.onnx.toml"),
    )
    assert isinstance(sidecar, DetectorSidecar)
    refiner = load_refiner(sidecar, ["CPUExecutionProvider"])
    windows = np.random.default_rng(0).integers(0, 256, (2, 32, 32, 3), dtype=np.uint8)
    rows = refiner.run(windows)
    with torch.no_grad():
        x = torch.from_numpy(windows).permute(0, 3, 1, 2).float() / 255.0
        want = decode_refined(net(x)).numpy()
    np.testing.assert_allclose(rows, want, rtol=1e-4, atol=1e-4)
    assert ((rows[:, 0] >= 0) & (rows[:, 0] <= 1)).all()
    assert (rows[:, 3:] > 0).all()


def test_the_training_configs_refine_table_is_checked_and_recorded():
    config = parse_detector_train_config("[refine]\nframes = 100\nsize = 32\n", "t.toml")
    assert config.refine is not None
    assert (config.refine.frames, config.refine.window.size) == (100, 32)
    recorded = detector_config_to_dict(config)["refine"]
    assert (recorded["frames"], recorded["size"], recorded["candidates"]) == (100, 32, 3)
    assert parse_detector_train_config("", "t.toml").refine is None
    assert "refine" not in detector_config_to_dict(parse_detector_train_config("", "t.toml"))
    for text, words in (
        ("[refine]\nsize = 40\n", "[refine] size: expected a multiple of 16 pixels, found 40"),
        ("[refine]\nepochs = 0\n", "[refine] epochs"),
        ("[refine]\nwindows = 3\n", "[refine]"),
    ):
        with pytest.raises(DetectorTrainConfigError) as info:
            parse_detector_train_config(text, "t.toml")
        assert words in str(info.value)
        assert "\n" not in str(info.value)
