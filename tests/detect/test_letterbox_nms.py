"""The letterbox fit and NMS: properties over random sizes, boxes and scores."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.detect.letterbox import fit_frame
from hil.detect.nms import box_iou, nms

sizes = st.integers(1, 4000)
resizes = st.sampled_from(["letterbox", "stretch"])


@st.composite
def boxes_in(draw, width, height, n_min=0, n_max=12):
    n = draw(st.integers(n_min, n_max))
    xs = draw(st.lists(st.floats(0, width), min_size=2 * n, max_size=2 * n))
    ys = draw(st.lists(st.floats(0, height), min_size=2 * n, max_size=2 * n))
    x = np.sort(np.asarray(xs, np.float64).reshape(n, 2), axis=1)
    y = np.sort(np.asarray(ys, np.float64).reshape(n, 2), axis=1)
    return np.column_stack([x[:, 0], y[:, 0], x[:, 1], y[:, 1]])


@settings(max_examples=80, deadline=None)
@given(sizes, sizes, sizes, sizes, resizes, st.data())
def test_a_box_mapped_to_the_input_and_back_is_the_same_box(fw, fh, iw, ih, resize, data):
    fit = fit_frame(resize, fw, fh, iw, ih)
    boxes = data.draw(boxes_in(fw, fh))
    back = fit.to_frame(fit.to_input(boxes))
    np.testing.assert_allclose(back, boxes, rtol=1e-9, atol=1e-9 * max(fw, fh))


@settings(max_examples=100, deadline=None)
@given(sizes, sizes, sizes, sizes)
def test_the_letterboxed_frame_fills_one_axis_is_centred_and_keeps_its_aspect(fw, fh, iw, ih):
    fit = fit_frame("letterbox", fw, fh, iw, ih)
    assert fit.left >= 0
    assert fit.right >= 0
    assert fit.top >= 0
    assert fit.bottom >= 0
    assert fit.left + fit.scaled_w + fit.right == iw
    assert fit.top + fit.scaled_h + fit.bottom == ih
    # Fills the axis that binds (within the rounding of the other's size).
    assert fit.scaled_w == iw or fit.scaled_h == ih or abs(fit.scaled_w - fw * ih / fh) <= 1
    # Centred: the two paddings of an axis differ by at most one pixel.
    assert abs(fit.left - fit.right) <= 1
    assert abs(fit.top - fit.bottom) <= 1
    # Both axes scaled by r, each up to half a pixel of rounding.
    r = min(iw / fw, ih / fh)
    assert abs(fit.scaled_w - fw * r) <= 0.5 + 1e-9 or fit.scaled_w in (1, iw)
    assert abs(fit.scaled_h - fh * r) <= 0.5 + 1e-9 or fit.scaled_h in (1, ih)


@settings(max_examples=100, deadline=None)
@given(sizes, sizes, sizes, sizes)
def test_the_frame_corners_map_to_the_corners_of_its_place_in_the_input(fw, fh, iw, ih):
    for resize in ("letterbox", "stretch"):
        fit = fit_frame(resize, fw, fh, iw, ih)
        corners = fit.to_input([[0, 0, fw, fh]])[0]
        expected = [fit.left, fit.top, fit.left + fit.scaled_w, fit.top + fit.scaled_h]
        np.testing.assert_allclose(corners, expected, atol=1e-9 * max(iw, ih))
        if resize == "stretch":
            assert expected == [0, 0, iw, ih]


def test_a_720p_frame_letterboxed_to_640_square_is_360_rows_and_140_of_padding_each_side():
    fit = fit_frame("letterbox", 1280, 720, 640, 640)
    assert (fit.scaled_w, fit.scaled_h, fit.left, fit.top, fit.bottom) == (640, 360, 0, 140, 140)
    # An odd padding: YOLOv5 puts the smaller half above (round(dh - 0.1)).
    odd = fit_frame("letterbox", 100, 99, 100, 100)
    assert (odd.scaled_h, odd.top, odd.bottom) == (99, 0, 1)


def test_an_unknown_resize_mode_is_refused():
    with pytest.raises(ValueError, match="letterbox or stretch"):
        fit_frame("crop", 10, 10, 10, 10)


scores_st = st.floats(0.0, 1.0)


@st.composite
def scored_boxes(draw):
    boxes = draw(boxes_in(200.0, 100.0, 0, 15))
    scores = draw(st.lists(scores_st, min_size=len(boxes), max_size=len(boxes)))
    # Ties in score happen in real outputs (saturated sigmoids): draw some.
    if scores and draw(st.booleans()):
        scores[-1] = scores[0]
    return boxes, np.asarray(scores, np.float64)


@settings(max_examples=100, deadline=None)
@given(scored_boxes(), st.floats(0.0, 1.0))
def test_nms_keeps_the_best_box_and_no_two_kept_boxes_overlap_past_the_threshold(data, thr):
    boxes, scores = data
    keep = nms(boxes, scores, thr)
    if len(boxes) == 0:
        assert keep.size == 0
        return
    assert scores[keep[0]] == scores.max()
    assert list(scores[keep]) == sorted(scores[keep], reverse=True)
    for i, a in enumerate(keep):
        assert (box_iou(boxes[a], boxes[keep[i + 1 :]]) <= thr).all()


@settings(max_examples=100, deadline=None)
@given(scored_boxes(), st.floats(0.0, 1.0))
def test_every_box_nms_drops_overlaps_a_kept_box_scoring_at_least_as_much(data, thr):
    boxes, scores = data
    keep = set(nms(boxes, scores, thr).tolist())
    for j in set(range(len(boxes))) - keep:
        kept = sorted(keep)
        overlaps = box_iou(boxes[j], boxes[kept]) > thr
        assert any(o and scores[k] >= scores[j] for o, k in zip(overlaps, kept, strict=True))


@settings(max_examples=80, deadline=None)
@given(scored_boxes(), st.floats(0.0, 1.0))
def test_nms_of_what_nms_kept_keeps_it_all_and_a_threshold_of_one_keeps_everything(data, thr):
    boxes, scores = data
    keep = nms(boxes, scores, thr)
    again = nms(boxes[keep], scores[keep], thr)
    assert again.tolist() == list(range(len(keep)))
    assert sorted(nms(boxes, scores, 1.0).tolist()) == list(range(len(boxes)))


@settings(max_examples=80, deadline=None)
@given(boxes_in(50.0, 50.0, 2, 2))
def test_iou_is_symmetric_in_0_1_and_1_for_a_box_with_itself(pair):
    a, b = pair
    ab, ba = box_iou(a, b[None])[0], box_iou(b, a[None])[0]
    assert ab == pytest.approx(ba)
    assert 0.0 <= ab <= 1.0
    area = (a[2] - a[0]) * (a[3] - a[1])
    assert box_iou(a, a[None])[0] == (1.0 if area > 0 else 0.0)


def test_iou_of_two_known_boxes():
    # 10x10 boxes overlapping by 5x10: 50 / (100 + 100 - 50).
    assert box_iou([0, 0, 10, 10], [[5, 0, 15, 10]])[0] == pytest.approx(1 / 3)
