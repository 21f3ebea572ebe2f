"""The scoring rule of `hil.detect.scoring`: hits, misses, false positives."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from hil.detect.scoring import HIT_IOU, DetectionScore, iou, score_detections

coord = st.floats(-1000.0, 1000.0, allow_nan=False)
size = st.floats(0.01, 500.0, allow_nan=False)
boxes = st.builds(lambda x, y, w, h: (x, y, x + w, y + h), coord, coord, size, size)


@given(boxes, boxes)
def test_iou_is_symmetric_and_between_0_and_1(a, b):
    assert iou(a, b) == iou(b, a)
    assert 0.0 <= iou(a, b) <= 1.0 + 1e-12


@given(boxes)
def test_a_box_overlaps_itself_fully(a):
    assert math.isclose(iou(a, a), 1.0, rel_tol=1e-9)


@given(boxes, st.floats(1.01, 10.0))
def test_a_box_scaled_about_its_centre_has_iou_of_the_area_ratio(a, k):
    cx, cy = (a[0] + a[2]) / 2, (a[1] + a[3]) / 2
    w, h = (a[2] - a[0]) * k / 2, (a[3] - a[1]) * k / 2
    big = (cx - w, cy - h, cx + w, cy + h)
    assert math.isclose(iou(a, big), 1.0 / (k * k), rel_tol=1e-6)


def test_disjoint_boxes_have_no_overlap():
    assert iou((0, 0, 1, 1), (1, 0, 2, 1)) == 0.0
    assert iou((0, 0, 1, 1), (5, 5, 6, 6)) == 0.0


def test_each_kind_of_frame_is_counted_where_it_belongs():
    truth = (10.0, 10.0, 20.0, 20.0)
    score = score_detections(
        [
            (truth, truth),  # hit
            (truth, (10.0, 10.0, 20.0, 14.0)),  # IoU 0.4: a false positive and a miss
            (truth, None),  # miss
            (None, (0.0, 0.0, 5.0, 5.0)),  # a detection without a target
            (None, None),  # a correct rejection
        ]
    )
    assert score == DetectionScore(
        frames=5, with_target=3, detections=3, hits=1, false_positives=2, iou_sum=1.0
    )
    assert score.recall == 1 / 3
    assert score.precision == 1 / 3
    assert score.false_positive_rate == 2 / 5
    assert score.mean_iou == 1.0


def test_the_hit_threshold_is_inclusive():
    truth = (0.0, 0.0, 10.0, 10.0)
    det = (0.0, 0.0, 10.0, 10.0 * HIT_IOU)
    assert iou(truth, det) == HIT_IOU
    assert score_detections([(truth, det)]).hits == 1


def test_rates_of_nothing_are_nan():
    empty = DetectionScore()
    assert math.isnan(empty.recall)
    assert math.isnan(empty.precision)
    assert math.isnan(empty.false_positive_rate)
    assert math.isnan(empty.mean_iou)
