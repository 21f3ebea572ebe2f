"""The target centre's row from its colour mask's side corners (`Detection.centre_row`).

Where the helipad overfills the view along v its box says nothing about where its
centre row is; the mask's leftmost and rightmost pixels still do (a square is
symmetric about its centre, so they are opposite corners).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel
from hil.detect import HsvDetector
from hil.detect.fused import FusedDetector
from hil.detect.hsv import extreme_rows_centre
from hil.detect.protocol import Detection
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose

W, H = 240, 80
SHIFT = 4  # fillConvexPoly's sub-pixel bits


def square_mask(cx: float, cy: float, side: float, heading_deg: float) -> np.ndarray:
    """A filled square (OpenCV's pixel-centre coordinates), clipped to a W x H frame."""
    a = math.radians(heading_deg)
    c, s = math.cos(a), math.sin(a)
    corners = [(sx * side / 2, sy * side / 2) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]
    mask = np.zeros((H, W), np.uint8)
    poly = np.round(np.array(pts) * (1 << SHIFT)).astype(np.int32)
    cv2.fillConvexPoly(mask, poly, 255, lineType=cv2.LINE_8, shift=SHIFT)
    return mask


def outline(mask: np.ndarray) -> np.ndarray:
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    return np.vstack(contours).reshape(-1, 2)


def side_corners(cx, cy, side, heading_deg):
    """The leftmost and rightmost corners ``(u, v)`` of the square."""
    a = math.radians(heading_deg)
    c, s = math.cos(a), math.sin(a)
    corners = [(sx * side / 2, sy * side / 2) for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    pts = sorted((cx + c * x - s * y, cy + s * x + c * y) for x, y in corners)
    return pts[0], pts[-1]


# A square cut by the top and the bottom of the frame (it overfills v), its u whole.
overfilled = st.tuples(
    st.floats(90, 150),  # cx
    st.floats(34, 46),  # cy
    st.floats(96, 120),  # side
    st.floats(-180, 180),  # heading
)


@given(overfilled)
@settings(max_examples=300, deadline=None)
def test_a_measured_centre_row_is_the_squares_at_any_heading(square):
    cx, cy, side, heading = square
    mask = square_mask(cx, cy, side, heading)
    assert mask[0].any()  # cut at both v borders
    assert mask[-1].any()
    u_whole = not mask[:, 0].any() and not mask[:, -1].any()
    row = extreme_rows_centre(outline(mask), W, H)
    if row is None or not u_whole:
        return
    # Detection's convention: pixel j spans [j, j+1), so OpenCV's row y is y + 0.5.
    # Within 1.5 px: each corner's rows are whole pixels, and where the corner lies
    # inside its pixel is lost (3 000 random squares: at most 1.1 px, mean 0.26).
    assert row == pytest.approx(cy + 0.5, abs=1.5)


@given(overfilled)
@settings(max_examples=300, deadline=None)
def test_a_turned_square_with_its_side_corners_in_view_is_measured(square):
    cx, cy, side, heading = square
    turn = (heading % 90.0) - 45.0  # 0: a diamond
    left, right = side_corners(cx, cy, side, heading)
    inside = all(8 <= p[0] <= W - 9 and 8 <= p[1] <= H - 9 for p in (left, right))
    if abs(turn) > 15.0 or not inside:
        return
    row = extreme_rows_centre(outline(square_mask(cx, cy, side, heading)), W, H)
    assert row is not None
    assert row == pytest.approx(cy + 0.5, abs=1.5)


@pytest.mark.parametrize("heading", [0.0, 90.0, 3.0])
def test_a_square_seen_squarely_and_cut_along_v_gives_no_row(heading):
    # Its extreme columns are its sides, cut by the frame: their middle is the frame's.
    mask = square_mask(120, 40, 110, heading)
    assert extreme_rows_centre(outline(mask), W, H) is None


def test_a_square_cut_by_a_side_of_the_frame_gives_no_row():
    mask = square_mask(40, 40, 100, 45.0)  # its left corner is outside
    assert mask[:, 0].any()
    assert extreme_rows_centre(outline(mask), W, H) is None


def test_a_whole_square_gives_its_centre_row():
    mask = square_mask(120.25, 39.5, 40, 30.0)
    row = extreme_rows_centre(outline(mask), W, H)
    assert row == pytest.approx(40.0, abs=0.75)
    assert extreme_rows_centre(np.zeros((0, 2), np.int32), W, H) is None


P = MAVIC_AIR_LIVE


def low_shot(alt, u, v, heading, yaw=20.0):
    """A render from ``alt`` metres straight down with the pad's centre at pixel (u, v)."""
    pos = (1.0, 2.0, alt)
    g = ground_point_of_pixel(P, pos, yaw, -90.0, u, v)
    assert g is not None
    frame = Renderer(P, RenderOptions(), seed=1).render(
        pos, yaw, -90.0, PlatformPose(g[0], g[1], heading), np.random.default_rng(0)
    )
    return frame


@pytest.mark.parametrize(("v", "turn"), [(360.0, 45.0), (330.0, 40.0), (390.0, 50.0)])
def test_hsv_measures_the_centre_row_of_a_pad_overfilling_the_view(v, turn):
    # 0.85 m above a pad turned about 45 degrees to the camera: cut at the top and
    # the bottom of the view, its side corners inside it.
    frame = low_shot(0.85, 640.0, v, 20.0 + turn)
    det = HsvDetector().detect(frame)
    assert det.found
    assert det.ymin <= 2  # the box says nothing along v
    assert det.ymax >= P.height - 2
    assert det.xmin > 2
    assert det.xmax < P.width - 2
    assert det.centre_row is not None
    assert det.centre_row == pytest.approx(v, abs=4.0)


def test_hsv_gives_no_row_for_a_pad_seen_squarely_and_overfilling_the_view():
    det = HsvDetector().detect(low_shot(0.6, 640.0, 360.0, 20.0))
    assert det.found
    assert det.centre_row is None


class _Box:
    """A proposer that finds the given box (the CNN's part, without the CNN)."""

    def __init__(self, box):
        self.box = box

    def detect(self, frame):
        return Detection(True, *self.box, confidence=0.9)


def test_fused_carries_the_masks_centre_row_in_frame_pixels():
    frame = low_shot(0.95, 640.0, 330.0, 65.0)
    hsv = HsvDetector().detect(frame)
    fused = FusedDetector(_Box((hsv.xmin - 10, 0.0, hsv.xmax + 10, float(P.height))))
    det = fused.detect(frame)
    assert fused.last_source == "mask"
    assert det.centre_row == pytest.approx(hsv.centre_row, abs=1.0)
    # The proposer's box alone (the mask not taken) has no mask row.
    tiny = FusedDetector(_Box((600.0, 300.0, 640.0, 340.0)))
    assert tiny.detect(frame).centre_row is None
