"""Shrinking a frame to the network input: the pyramid counts every pixel, linear does not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.detect.resample import resample


@settings(max_examples=30, deadline=None)
@given(
    st.integers(8, 200),
    st.integers(8, 200),
    st.integers(1, 400),
    st.integers(1, 400),
    st.integers(0, 255),
    st.sampled_from(["linear", "pyramid"]),
)
def test_a_flat_image_stays_flat_at_any_size(w, h, tw, th, level, interpolation):
    img = np.full((h, w, 3), level, np.uint8)
    out = resample(img, tw, th, interpolation)
    assert out.shape == (th, tw, 3)
    assert int(out.min()) == int(out.max()) == level


def test_the_pyramid_averages_every_pixel_where_linear_skips_some():
    # A one-pixel dot on every fourth column: shrunk 4x, the mean brightness must stay.
    img = np.zeros((720, 1280), np.uint8)
    img[:, 1::4] = 240
    pyramid = resample(img, 320, 180, "pyramid")
    linear = resample(img, 320, 180, "linear")
    assert pyramid.mean() == pytest.approx(60.0, abs=1.0)
    # Bilinear at 1/4 samples between columns 1 and 2 of each block: it sees half a dot.
    assert abs(float(linear.mean()) - 60.0) > 20.0


def test_the_pyramid_halves_exactly_and_then_goes_bilinear():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8)
    out = resample(img, 320, 192, "pyramid")
    halved = img.reshape(360, 2, 640, 2, 3).mean(axis=(1, 3))
    assert out.shape == (192, 320, 3)
    # 640x360 to 320x192 is the only bilinear step: compare with it done on the exact halves.
    again = resample(np.round(halved + 1e-9).astype(np.uint8), 320, 192, "linear")
    assert np.abs(out.astype(int) - again.astype(int)).max() <= 1


def test_an_image_of_the_size_is_returned_as_is_and_enlarging_is_bilinear():
    img = np.arange(48, dtype=np.uint8).reshape(4, 4, 3)
    assert resample(img, 4, 4, "pyramid") is img
    assert np.array_equal(resample(img, 8, 8, "pyramid"), resample(img, 8, 8, "linear"))


def test_an_unknown_interpolation_is_refused():
    with pytest.raises(ValueError, match="interpolation='area'"):
        resample(np.zeros((4, 4), np.uint8), 2, 2, "area")
