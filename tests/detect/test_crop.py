"""The second stage's windows: centred on the candidate, exact frame pixels, black beyond."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.detect.crop import Window, crop, window_of

coord = st.floats(-500.0, 2000.0, allow_nan=False)
size = st.floats(0.5, 900.0, allow_nan=False)


@given(coord, coord, size, size, st.floats(1.0, 6.0), st.integers(1, 64))
def test_the_window_is_centred_on_the_box_and_context_times_its_longer_side(
    x, y, w, h, context, min_side
):
    win = window_of((x, y, x + w, y + h), context, min_side)
    assert win.side >= min_side
    assert win.side >= context * max(w, h) - 1e-6
    assert win.side < max(min_side, context * max(w, h)) + 1.0
    # Centred to the pixel: the corner is rounded, nothing else.
    assert abs(win.x + win.side / 2 - (x + w / 2)) <= 0.5 + 1e-9
    assert abs(win.y + win.side / 2 - (y + h / 2)) <= 0.5 + 1e-9


@given(st.integers(-3000, 3000), st.integers(-3000, 3000), st.integers(1, 4000), coord, coord)
def test_unit_and_frame_coordinates_invert_each_other(x, y, side, u, v):
    win = Window(x, y, side)
    box = (u, v, u + 10.0, v + 20.0)
    assert win.to_frame(win.to_unit(box)) == pytest.approx(box, abs=1e-6)


def test_a_window_inside_the_frame_is_its_pixels_and_beyond_the_edge_is_black():
    frame = np.zeros((720, 1280, 3), np.uint8)
    frame[:, :, 2] = 200  # red everywhere
    frame[100:110, 600:610] = (0, 255, 0)  # a green 10 px square
    inside = crop(frame, Window(595, 95, 20), 40)  # the square in its middle, 2x
    assert inside.shape == (40, 40, 3)
    assert (inside[11:29, 11:29] == (0, 255, 0)).all()  # bilinear blends the edge rows
    assert (inside[:8, :8] == (0, 0, 200)).all()
    corner = crop(frame, Window(-32, -32, 64), 64)  # the frame's top-left corner
    assert (corner[:32, :] == 0).all()
    assert (corner[:, :32] == 0).all()
    assert (corner[32:, 32:] == (0, 0, 200)).all()
    nowhere = crop(frame, Window(5000, 5000, 64), 16)
    assert nowhere.shape == (16, 16, 3)
    assert not nowhere.any()


def test_a_window_many_times_the_frame_is_the_frame_shrunk_in_its_middle():
    frame = np.full((720, 1280, 3), 255, np.uint8)
    win = window_of((0.0, 0.0, 1280.0, 720.0), 2.5, 32)
    out = crop(frame, win, 64)
    lit = np.argwhere(out[:, :, 0] > 0)
    # 1280 of 3200 pixels wide, 720 tall: 25.6 and 14.4 of 64, in the middle.
    assert lit[:, 1].min() == pytest.approx(19, abs=1)
    assert lit[:, 1].max() == pytest.approx(44, abs=1)
    assert lit[:, 0].max() - lit[:, 0].min() + 1 == pytest.approx(14, abs=1)
