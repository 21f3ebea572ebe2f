"""Each output layout decodes the boxes we encoded in it; shapes as the exporters write them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.detect.layouts import LAYOUTS, check_output_shape, decode, decode_detections
from hil.detect.letterbox import fit_frame

from .onnx_helpers import encode

IW, IH = 320, 192


@st.composite
def encoded(draw):
    """Random boxes, scores and classes, encoded in a random layout."""
    layout = draw(st.sampled_from(sorted(LAYOUTS)))
    n_classes = draw(st.integers(1, 5))
    n = draw(st.integers(0, 10))
    corners = draw(
        st.lists(st.tuples(st.floats(0, IW), st.floats(0, IH)), min_size=2 * n, max_size=2 * n)
    )
    pts = np.asarray(corners, np.float64).reshape(n, 2, 2)
    lo, hi = pts.min(axis=1), pts.max(axis=1) + 0.5  # every box has an area
    boxes = np.column_stack([lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]])
    scores = np.asarray(draw(st.lists(st.floats(0.01, 1.0), min_size=n, max_size=n)))
    classes = np.asarray(
        draw(st.lists(st.integers(0, n_classes - 1), min_size=n, max_size=n)), np.int64
    )
    normalized = draw(st.booleans())
    out = encode(
        layout, boxes, scores, classes, n_classes, input_w=IW, input_h=IH, normalized=normalized
    )
    return layout, out, boxes, scores, classes, "normalized" if normalized else "pixels"


@settings(max_examples=150, deadline=None)
@given(encoded())
def test_every_layout_decodes_back_the_boxes_scores_and_classes_encoded_in_it(case):
    layout, out, boxes, scores, classes, coordinates = case
    cands = decode(layout, out, IW, IH, coordinates)
    np.testing.assert_allclose(cands.boxes, boxes, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(cands.scores, scores, rtol=1e-9)
    assert cands.classes.tolist() == classes.tolist()


@settings(max_examples=80, deadline=None)
@given(encoded(), st.sampled_from(["letterbox", "stretch"]))
def test_the_helipad_boxes_come_back_in_frame_pixels_best_first_above_the_threshold(case, resize):
    layout, out, boxes, _, classes, coordinates = case
    # The scores as the layout yields them (yolov5's objectness x class product can
    # round just below the threshold the encoded score sits on).
    scores = decode(layout, out, IW, IH, coordinates).scores
    fit = fit_frame(resize, 1280, 720, IW, IH)
    found = decode_detections(
        layout,
        out,
        fit,
        class_index=0,
        score_threshold=0.3,
        iou_threshold=1.0,  # keep every box: the mapping is what is checked here
        coordinates=coordinates,
    )
    mine = (classes == 0) & (scores >= 0.3)
    expected = np.clip(fit.to_frame(boxes[mine]), 0, [1280, 720, 1280, 720])
    area = (expected[:, 2] > expected[:, 0]) & (expected[:, 3] > expected[:, 1])
    expected, want_scores = expected[area], scores[mine][area]
    order = np.argsort(-want_scores, kind="stable")
    got = np.array([[d.xmin, d.ymin, d.xmax, d.ymax] for d in found]).reshape(-1, 4)
    np.testing.assert_allclose(got, expected[order], rtol=1e-9, atol=1e-6)
    assert [d.confidence for d in found] == pytest.approx(want_scores[order].tolist())


def test_a_box_whose_best_class_is_another_does_not_count_for_the_helipad():
    # yolov8, two classes: class 1 beats class 0 on the only box.
    out = encode("yolov8", [[10, 10, 50, 50]], [0.9], [1], 2, input_w=IW, input_h=IH)
    fit = fit_frame("stretch", IW, IH, IW, IH)
    kwargs = {"score_threshold": 0.1, "iou_threshold": 0.5}
    assert decode_detections("yolov8", out, fit, class_index=0, **kwargs) == []
    assert len(decode_detections("yolov8", out, fit, class_index=1, **kwargs)) == 1


def test_yolov5_multiplies_objectness_by_the_class_probability():
    row = np.array([[[100.0, 50.0, 20.0, 10.0, 0.5, 0.8]]])  # [1, 1, 5 + 1]
    cands = decode("yolov5", row, IW, IH)
    assert cands.scores.tolist() == [pytest.approx(0.4)]
    np.testing.assert_allclose(cands.boxes, [[90.0, 45.0, 110.0, 55.0]])


def test_rows_with_a_nan_or_an_infinity_are_left_out():
    rows = np.array(
        [[0, 0, 10, 10, 0.9, 0], [np.nan, 0, 10, 10, 0.9, 0], [0, 0, 10, 10, np.inf, 0]]
    )
    assert len(decode("plain", rows, IW, IH).boxes) == 1


@pytest.mark.parametrize(
    ("layout", "shape", "problem", "classes"),
    [
        ("yolov8", [1, 84, 8400], None, 80),  # YOLOv8n COCO, 640 x 640
        ("yolov8", [1, 5, 2100], None, 1),  # one class, 320 x 320
        ("yolov8", ["batch", 84, "anchors"], None, 80),
        ("yolov8", [1, 4, 8400], "4 values a box, no class", None),
        ("yolov8", [84, 8400], "rank 2", None),
        ("yolov5", [1, 25200, 85], None, 80),  # YOLOv5s COCO
        ("yolov5", [2, 25200, 85], "batch 2", None),
        ("darknet", [10647, 85], None, 80),  # YOLOv3 416 through OpenCV
        ("darknet", [1, 10647, 85], "rank 3", None),
        ("plain", [300, 6], None, None),
        ("plain", [1, 300, 6], None, None),  # Ultralytics end-to-end exports
        ("plain", [1, 300, 7], "rows of 7 values", None),
        ("plain", [None, 6], None, None),
    ],
)
def test_output_shapes_as_exporters_write_them_fit_their_layout(layout, shape, problem, classes):
    assert check_output_shape(layout, shape) == (problem, classes)


def test_decoding_an_output_of_the_wrong_shape_is_refused():
    with pytest.raises(ValueError, match=r"is not yolov8 \[1, 4 \+ C, A\]: rank 2"):
        decode("yolov8", np.zeros((6, 10)), IW, IH)


def test_the_worked_example_of_docs_detectors_md_decodes_as_the_docs_say():
    # YOLOv8n, one class, 320 x 320; a 1280 x 720 frame; one column of [1, 5, 2100].
    out = np.zeros((1, 5, 2100))
    out[0, :, 7] = [160, 90, 40, 40, 0.91]
    fit = fit_frame("letterbox", 1280, 720, 320, 320)
    assert (fit.scaled_w, fit.scaled_h, fit.top, fit.bottom) == (320, 180, 70, 70)
    (found,) = decode_detections(
        "yolov8", out, fit, class_index=0, score_threshold=0.25, iou_threshold=0.45
    )
    assert (found.xmin, found.ymin, found.xmax, found.ymax) == (560, 0, 720, 160)
    assert found.confidence == pytest.approx(0.91)
