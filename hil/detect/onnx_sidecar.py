"""The sidecar TOML of an ONNX detector: how hil feeds the network and reads its boxes.

An ONNX graph says the shape of its input and output, not what the numbers mean.
The sidecar ``<file>.onnx.toml`` (the ONNX file's name with ``.toml`` appended, as
for ONNX policies) says it; it must exist, and ``[output] layout`` must be given
(an ``[N, 6]`` output is both ``darknet`` with one class and ``plain``). A complete
file, with the defaults::

    [input]
    width = 640                 # network input size, pixels; default: the graph's
    height = 640                #   (required where the graph leaves it dynamic)
    layout = "nchw"             # nchw | nhwc: where the 3 channels sit
    channels = "rgb"            # rgb | bgr: the order the network was trained on
    scale = 0.00392156862745098 # pixel value x scale (1/255)...
    mean = [0.0, 0.0, 0.0]      # ... minus mean ...
    std = [1.0, 1.0, 1.0]       # ... over std, per channel in `channels` order
    resize = "letterbox"        # letterbox (aspect kept, padded) | stretch
    interpolation = "linear"    # linear | pyramid (2x2 averages, then bilinear)
    pad = 114                   # letterbox padding grey level, 0-255

    [output]
    layout = "yolov8"           # darknet | yolov5 | yolov8 | plain (required)
    name = "output0"            # which graph output; default the first
    coordinates = "pixels"      # pixels | normalized; default darknet normalized, else pixels
    class_index = 0             # the helipad's class
    score_threshold = 0.25      # boxes scoring less are not detections
    iou_threshold = 0.45        # NMS: a box overlapping a better one more is dropped

    [refine]                    # optional: a second stage on full-resolution windows
    model = "m.refine.onnx"     # its graph, beside the sidecar (required in the table)
    size = 64                   # the window's side as the model takes it, pixels
    context = 2.5               # window side over the candidate box's longer side
    min_side = 32               # the least window side, frame pixels
    candidates = 3              # the best first-stage boxes looked at again
    score_threshold = 0.5       # a refined box scoring less is not a detection

With ``[refine]``, the first stage's ``score_threshold`` is the least score of a
candidate, and the second stage (`hil.detect.refine`) decides: it is fed the same
``[input]`` channels, scale, mean and std, and its graph maps ``[K, 3, S, S]`` windows
(or ``[K, S, S, 3]`` for ``nhwc``) to ``[K, 5]`` rows ``score, cx, cy, w, h``, the box
in the window's unit square.

Any problem (TOML syntax, unknown section or key, wrong type, impossible value) raises
one `DetectorFileError` naming the sidecar and the key, e.g. ``detector file
m.onnx.toml: [output] layout: expected one of 'darknet', 'yolov5', 'yolov8',
'plain', found 'yolov7'``. How the graph must fit it is `hil.detect.onnx_detector`'s.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.detect.crop import WindowSettings
from hil.detect.errors import DetectorFileError
from hil.detect.layouts import COORDINATES, LAYOUTS
from hil.detect.resample import INTERPOLATIONS
from hil.tomlfile import parse_toml
from hil.tomltable import (
    BadValueError,
    Checker,
    choice,
    integer,
    list_of,
    number,
    read_sections,
    text,
)

__all__ = [
    "CHANNEL_ORDERS",
    "INPUT_LAYOUTS",
    "RESIZE_MODES",
    "DetectorSidecar",
    "InputSettings",
    "OutputSettings",
    "RefineSettings",
    "parse_detector_sidecar",
    "read_detector_sidecar",
    "sidecar_path",
]

#: Channel orders a network may have been trained on.
CHANNEL_ORDERS: tuple[str, ...] = ("rgb", "bgr")
#: Where the channel axis of a rank-4 input sits.
INPUT_LAYOUTS: tuple[str, ...] = ("nchw", "nhwc")
#: How the frame is fitted to the input (`hil.detect.letterbox`).
RESIZE_MODES: tuple[str, ...] = ("letterbox", "stretch")


@dataclass(frozen=True, slots=True)
class InputSettings:
    """The ``[input]`` table.

    Attributes:
        width: Network input width; None to take the graph's.
        height: Network input height; None to take the graph's.
        layout: ``nchw`` or ``nhwc``.
        channels: ``rgb`` or ``bgr``.
        scale: Multiplies the 0-255 pixel values.
        mean: Subtracted after the scale, per channel (in ``channels`` order).
        std: Divides after the mean, per channel; none 0.
        resize: ``letterbox`` or ``stretch``.
        interpolation: How the frame is shrunk: one of
            `hil.detect.resample.INTERPOLATIONS`.
        pad: The letterbox's padding level, 0-255 (before the scale).
    """

    width: int | None = None
    height: int | None = None
    layout: str = "nchw"
    channels: str = "rgb"
    scale: float = 1.0 / 255.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    std: tuple[float, float, float] = (1.0, 1.0, 1.0)
    resize: str = "letterbox"
    interpolation: str = "linear"
    pad: int = 114


@dataclass(frozen=True, slots=True)
class OutputSettings:
    """The ``[output]`` table.

    Attributes:
        layout: One of `hil.detect.layouts.LAYOUTS`.
        name: The graph output to read; None for the first.
        coordinates: ``pixels`` or ``normalized``; None for the layout's default.
        class_index: The helipad's class.
        score_threshold: The least score of a detection.
        iou_threshold: The NMS IoU threshold.
    """

    layout: str
    name: str | None = None
    coordinates: str | None = None
    class_index: int = 0
    score_threshold: float = 0.25
    iou_threshold: float = 0.45


@dataclass(frozen=True, slots=True)
class RefineSettings:
    """The ``[refine]`` table: the second stage.

    Attributes:
        model: Its ONNX file, relative to the sidecar's folder (or absolute).
        window: Which windows it looks at, and how they are cut.
        score_threshold: The least product of the two stages' scores of a detection.
    """

    model: str
    window: WindowSettings = field(default_factory=WindowSettings)
    score_threshold: float = 0.5


@dataclass(frozen=True, slots=True)
class DetectorSidecar:
    """What a detector's sidecar says.

    Attributes:
        output: The ``[output]`` table.
        input: The ``[input]`` table.
        source: The sidecar's path (for messages).
        refine: The ``[refine]`` table, or None for one stage.
    """

    output: OutputSettings
    input: InputSettings = field(default_factory=InputSettings)
    source: str = "<string>"
    refine: RefineSettings | None = None


def sidecar_path(onnx_path: str | os.PathLike[str]) -> Path:
    """Return the sidecar of an ONNX file: its name with ``.toml`` appended."""
    path = Path(onnx_path)
    return path.with_name(path.name + ".toml")


def _nonzero(value: Any) -> float:
    if (parsed := number()(value)) == 0:
        raise BadValueError("a number other than 0")
    return parsed


_THREE = "a list of 3 finite numbers"
_INPUT_KEYS: dict[str, Checker[Any]] = {
    "width": integer(1, 16384),
    "height": integer(1, 16384),
    "layout": choice(INPUT_LAYOUTS),
    "channels": choice(CHANNEL_ORDERS),
    "scale": number(0.0, lo_open=True, expected="a number > 0"),
    "mean": list_of(number(), min_len=3, max_len=3, expected=_THREE),
    "std": list_of(_nonzero, min_len=3, max_len=3, expected=_THREE + ", none of them 0"),
    "resize": choice(RESIZE_MODES),
    "interpolation": choice(INTERPOLATIONS),
    "pad": integer(0, 255),
}
_OUTPUT_KEYS: dict[str, Checker[Any]] = {
    "layout": choice(LAYOUTS),
    "name": text(nonempty=True),
    "coordinates": choice(COORDINATES),
    "class_index": integer(0),
    "score_threshold": number(0.0, 1.0),
    "iou_threshold": number(0.0, 1.0),
}
_REFINE_KEYS: dict[str, Checker[Any]] = {
    "model": text(nonempty=True),
    "size": integer(8, 1024),
    "context": number(1.0, 20.0),
    "min_side": integer(1, 4096),
    "candidates": integer(1, 32),
    "score_threshold": number(0.0, 1.0),
}
_SECTIONS: dict[str, dict[str, Checker[Any]]] = {
    "input": _INPUT_KEYS,
    "output": _OUTPUT_KEYS,
    "refine": _REFINE_KEYS,
}


def parse_detector_sidecar(text: str, source: str = "<string>") -> DetectorSidecar:
    """Parse the TOML text of a detector sidecar.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.

    Returns:
        The sidecar.

    Raises:
        DetectorFileError: Not valid TOML, an unknown section or key, a wrong type,
            an impossible value, or no ``[output] layout``.
    """
    doc = parse_toml(text, source, DetectorFileError)
    _, values = read_sections(
        source,
        doc,
        {},
        _SECTIONS,
        DetectorFileError,
        known="the sections [input], [output] and [refine]",
    )
    out = values["output"]
    if "layout" not in out:
        raise DetectorFileError(
            source,
            "[output] layout",
            "one of " + ", ".join(repr(k) for k in LAYOUTS),
            None,
            found_text="no layout (the graph's shape alone does not say it)",
        )
    return DetectorSidecar(
        output=OutputSettings(**out),
        input=InputSettings(**values["input"]),
        source=source,
        refine=_refine(source, doc, values["refine"]),
    )


def _refine(source: str, doc: dict[str, Any], table: dict[str, Any]) -> RefineSettings | None:
    """The ``[refine]`` table, or None where the sidecar has none."""
    if "refine" not in doc:
        return None
    if "model" not in table:
        raise DetectorFileError(
            source,
            "[refine] model",
            "the second stage's ONNX file (a [refine] table needs one)",
            None,
            found_text="no model",
        )
    threshold = table.pop("score_threshold", 0.5)
    model = table.pop("model")
    return RefineSettings(model, WindowSettings(**table), threshold)


def read_detector_sidecar(onnx_path: str | os.PathLike[str]) -> DetectorSidecar:
    """Read the sidecar of an ONNX detector.

    Args:
        onnx_path: The ONNX file (its sidecar is `sidecar_path` of it).

    Returns:
        The sidecar.

    Raises:
        DetectorFileError: No sidecar, or not a valid one (see `parse_detector_sidecar`).
    """
    path = sidecar_path(onnx_path)
    source = os.fspath(path)
    try:
        raw = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DetectorFileError(
            source,
            "",
            f"a sidecar TOML beside {os.fspath(onnx_path)} saying its input and output "
            "layout (docs/detectors.md)",
            None,
            found_text="no such file",
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise DetectorFileError(
            source, "", "a readable UTF-8 TOML file", None, found_text=type(exc).__name__
        ) from None
    return parse_detector_sidecar(raw, source)
