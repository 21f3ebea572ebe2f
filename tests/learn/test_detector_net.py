"""The CNN's targets, decode and ONNX export: what it learns is what the slot reads."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.detect.onnx_detector import load_onnx_detector
from hil.learn.detector_config import DetectorTrainConfig
from hil.learn.detector_data import INPUT_SIZE
from hil.learn.detector_net import STRIDE, HelipadNet, decode, export_onnx, loss, targets
from hil.learn.detector_train import sidecar_text

IW, IH = INPUT_SIZE
GRID = (IH // STRIDE, IW // STRIDE)


def _perfect_maps(target: torch.Tensor) -> torch.Tensor:
    """Head maps that predict a target exactly (logits from probabilities)."""
    maps = torch.zeros(target.shape[0], 5, *GRID)
    heat = target[:, 0].clamp(1e-6, 1 - 1e-6)
    maps[:, 0] = torch.where(target[:, 0] >= 1, 20.0, torch.log(heat / (1 - heat)) - 20.0)
    # The offset is 3 sigmoid - 1 (cells -1 to 2 from the cell's corner).
    off = ((target[:, 2:4] + 1) / 3).clamp(1e-6, 1 - 1e-6)
    maps[:, 1:3] = torch.log(off / (1 - off))
    maps[:, 3:5] = target[:, 4:6]
    return maps


@st.composite
def boxes(draw):
    w = draw(st.floats(1.5, IW))
    h = draw(st.floats(1.5, IH))
    x0 = draw(st.floats(0.0, IW - w))
    y0 = draw(st.floats(0.0, IH - h))
    return (x0, y0, x0 + w, y0 + h)


@settings(max_examples=40)
@given(boxes())
def test_decoding_the_encoded_target_gives_the_box_back(box):
    rows = decode(_perfect_maps(targets([box], GRID)))[0]
    best = int(rows[:, 4].argmax())
    cx, cy, w, h, obj, cls = (float(v) for v in rows[best])
    assert obj > 0.99
    assert cls == 1.0
    got = (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2)
    assert all(math.isclose(a, b, abs_tol=1e-2) for a, b in zip(got, box, strict=True)), got


def test_a_frame_without_the_target_has_an_empty_heatmap_and_no_mask():
    target = targets([None], GRID)
    assert float(target.abs().sum()) == 0.0


def test_the_loss_is_lower_for_the_right_answer_than_for_a_wrong_one():
    box = (100.0, 50.0, 130.0, 80.0)
    target = targets([box, None], GRID)
    right, _ = loss(_perfect_maps(target), target)
    wrong, _ = loss(_perfect_maps(targets([(10.0, 10.0, 20.0, 20.0), box], GRID)), target)
    assert float(right) < 0.05 < float(wrong)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    torch.manual_seed(0)
    net = HelipadNet((8, 16, 16, 16), 16)
    with torch.no_grad():  # a non-trivial batch-norm, so folding it is exercised
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.2, 0.2)
                m.running_var.uniform_(0.5, 2.0)
    path = tmp_path_factory.mktemp("cnn") / "tiny.onnx"
    export_onnx(net, path, INPUT_SIZE)
    (path.parent / "tiny.onnx.toml").write_text(sidecar_text(DetectorTrainConfig()))
    return net, path


def test_the_exported_graph_loads_in_the_detector_slot_and_matches_torch(exported):
    net, path = exported
    detector = load_onnx_detector(str(path), "cpu")
    assert detector.input_size == INPUT_SIZE
    assert detector.classes == 1
    rng = np.random.default_rng(0)
    frame = rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8)
    tensor, _ = detector.prepare(frame)
    onnx_rows = detector._session.run(None, {"images": tensor})[0]
    with torch.no_grad():
        torch_rows = decode(net(torch.from_numpy(tensor))).numpy()
    assert onnx_rows.shape == (1, GRID[0] * GRID[1], 6)
    np.testing.assert_allclose(onnx_rows, torch_rows, rtol=1e-4, atol=1e-3)
