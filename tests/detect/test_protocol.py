from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hil.detect import Detection, Detector, FrameError, check_frame
from hil.errors import HilError


def test_not_found_is_an_all_zero_box_with_no_confidence():
    d = Detection.not_found()
    assert d == Detection(False, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert not d.found


def test_detection_is_frozen_and_its_centre_is_the_box_middle():
    d = Detection(True, 10.0, 20.0, 30.0, 60.0, 0.9)
    assert d.center == (20.0, 40.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.found = False  # type: ignore[misc]


def test_anything_with_a_detect_method_is_a_detector():
    class Never:
        def detect(self, frame):
            return Detection.not_found()

    assert isinstance(Never(), Detector)
    assert not isinstance(object(), Detector)


def test_check_frame_returns_a_contiguous_frame():
    frame = np.zeros((4, 6, 3), np.uint8)[:, ::2]
    out = check_frame(frame, "test")
    assert out.flags.c_contiguous
    assert out.shape == (4, 3, 3)


@pytest.mark.parametrize(
    ("bad", "found"),
    [
        (np.zeros((4, 4), np.uint8), "shape (4, 4) dtype uint8"),
        (np.zeros((4, 4, 3), np.int16), "shape (4, 4, 3) dtype int16"),
        (None, "a NoneType"),
    ],
)
def test_check_frame_says_what_it_expected_and_found(bad, found):
    with pytest.raises(FrameError) as info:
        check_frame(bad, "somewhere")
    assert isinstance(info.value, HilError)
    message = str(info.value)
    assert message.startswith("bad frame for somewhere: expected an (H, W, 3) uint8 BGR array")
    assert message.endswith(found)
