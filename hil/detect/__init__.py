"""Helipad detectors behind one protocol, and the registry that names them.

A `Detector` turns a BGR frame into a `Detection` (an axis-aligned box in pixels and
a confidence). `HsvDetector` is the colour-threshold detector of the red target;
`OnnxDetector` runs anyone's exported YOLO-family network with its sidecar
(`hil.detect.onnx_sidecar`, `hil.detect.layouts`). `load_detector` builds either
from a ``--detector`` spec (`hil.detect.registry`); the callers never name a class.
"""

from __future__ import annotations

from hil.detect.errors import (
    DetectError,
    DetectorDeviceError,
    DetectorFileError,
    DetectorSpecError,
    FrameDecodeError,
    FrameEncodeError,
    FrameError,
    HsvParamsError,
)
from hil.detect.hsv import HsvDetector, HsvParams
from hil.detect.protocol import Detection, Detector, check_frame
from hil.detect.registry import (
    DEFAULT_DETECTOR,
    detector_device,
    detector_name,
    detector_names,
    load_detector,
    register_detector,
)

__all__ = [
    "DEFAULT_DETECTOR",
    "DetectError",
    "Detection",
    "Detector",
    "DetectorDeviceError",
    "DetectorFileError",
    "DetectorSpecError",
    "FrameDecodeError",
    "FrameEncodeError",
    "FrameError",
    "HsvDetector",
    "HsvParams",
    "HsvParamsError",
    "check_frame",
    "detector_device",
    "detector_name",
    "detector_names",
    "load_detector",
    "register_detector",
]
