"""Helipad detectors behind one protocol.

A `Detector` turns a BGR frame into a `Detection` (an axis-aligned box in pixels and
a confidence). `HsvDetector` is the colour-threshold detector of the red target;
a learned detector can take its place without touching its callers.
"""

from __future__ import annotations

from hil.detect.errors import (
    DetectError,
    FrameDecodeError,
    FrameEncodeError,
    FrameError,
    HsvParamsError,
)
from hil.detect.hsv import HsvDetector, HsvParams
from hil.detect.protocol import Detection, Detector, check_frame

__all__ = [
    "DetectError",
    "Detection",
    "Detector",
    "FrameDecodeError",
    "FrameEncodeError",
    "FrameError",
    "HsvDetector",
    "HsvParams",
    "HsvParamsError",
    "check_frame",
]
