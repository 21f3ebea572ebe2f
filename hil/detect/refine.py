"""The second stage of an ONNX detector: a look at the full-resolution window of each candidate.

A sidecar with a ``[refine]`` table (`hil.detect.onnx_sidecar.RefineSettings`) names
a second graph. The first stage's best ``candidates`` boxes each get a square
window of the full frame (`hil.detect.crop`), fed to the second graph as one batch
``[K, 3, S, S]``, K always ``candidates`` (black windows fill the batch where the
frame has fewer candidates), with the same ``[input]`` channels, scale, mean and
std as the first stage. Its output ``[K, 5]`` is a row per window, ``score, cx, cy, w, h``: a
probability that the window is on the target and the target's box in the window's
unit square. A refined box's score is the product of the two stages' scores (both
must say it is the target); the detections are the refined boxes scoring
``score_threshold`` or more, clipped to the frame, best first after NMS (the first
stage's IoU threshold).

Why: the first stage sees the frame at a quarter of its size, where a target at
30 m is three pixels wide and one pixel of error halves the IoU; the window shows
it at full resolution. And the second look, at the target's own shape, turns down
red things the first stage proposes (hil's CNN: fixtures/detector/README.md).

`load_refiner` checks the graph against the table at load, with one
`DetectorFileError` line for what does not fit (no such file, an input that is not
``[K, 3, S, S]`` float, an output that is not ``[K, 5]``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.detect.crop import Window, crop, window_of
from hil.detect.errors import DetectorFileError
from hil.detect.nms import nms
from hil.detect.onnx_session import (
    FLOAT_TYPES,
    Normaliser,
    first_line,
    open_session,
    shape_text,
    type_text,
)
from hil.detect.onnx_sidecar import DetectorSidecar, RefineSettings
from hil.detect.protocol import Detection

__all__ = ["Refiner", "frame_box", "load_refiner", "refiner_path"]


class Refiner:
    """A second-stage graph over candidate windows; build it with `load_refiner`.

    Attributes:
        source: The graph's file.
        settings: The sidecar's ``[refine]`` table.
    """

    def __init__(
        self, session: Any, source: str, settings: RefineSettings, normalise: Normaliser
    ) -> None:
        self._session = session
        self.source = source
        self.settings = settings
        self._normalise = normalise
        self._input_name: str = session.get_inputs()[0].name

    def run(self, windows: NDArray[np.uint8]) -> NDArray[Any]:
        """The graph's ``[K, 5]`` rows for ``[K, S, S, 3]`` BGR windows."""
        out: NDArray[Any] = self._session.run(None, {self._input_name: self._normalise(windows)})[0]
        return out

    def refine(
        self, frame: NDArray[np.uint8], candidates: list[Detection], iou_threshold: float
    ) -> list[Detection]:
        """The refined detections of a frame's candidates, best first.

        Args:
            frame: The full ``(H, W, 3)`` BGR frame.
            candidates: The first stage's detections, best first.
            iou_threshold: NMS among the refined boxes.

        Returns:
            The refined boxes at or above the score threshold, clipped to the frame.
        """
        settings = self.settings.window
        picked = candidates[: settings.candidates]
        if not picked:
            return []
        wins = [
            window_of((d.xmin, d.ymin, d.xmax, d.ymax), settings.context, settings.min_side)
            for d in picked
        ]
        # Always `candidates` windows, black ones after the frame's own: a graph may
        # fix its batch, and the cost of a frame does not depend on what it shows.
        crops = [crop(frame, w, settings.size) for w in wins]
        crops += [np.zeros_like(crops[0])] * (settings.candidates - len(crops))
        rows = np.asarray(self.run(np.stack(crops)), np.float64)[: len(wins)]
        h, w = frame.shape[:2]
        boxes: list[tuple[float, float, float, float]] = []
        scores: list[float] = []
        for cand, window, row in zip(picked, wins, rows, strict=True):
            box = frame_box(window, row, w, h)
            # Both stages must say so: the first saw the whole frame, the second the
            # target's own pixels (R-CNN's objectness times class score).
            score = cand.confidence * float(min(1.0, max(0.0, row[0])))
            if box is not None and score >= self.settings.score_threshold:
                boxes.append(box)
                scores.append(score)
        if not boxes:
            return []
        keep = nms(np.asarray(boxes), np.asarray(scores), iou_threshold)
        return [Detection(True, *boxes[int(i)], confidence=scores[int(i)]) for i in keep]


def frame_box(
    window: Window, row: NDArray[np.float64], width: int, height: int
) -> tuple[float, float, float, float] | None:
    """A row's box in frame pixels, clipped to the frame (None: not finite, or empty)."""
    if not np.isfinite(row).all():
        return None
    _, cx, cy, bw, bh = (float(v) for v in row)
    x0, y0, x1, y1 = window.to_frame((cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2))
    x0, x1 = min(max(x0, 0.0), float(width)), min(max(x1, 0.0), float(width))
    y0, y1 = min(max(y0, 0.0), float(height)), min(max(y1, 0.0), float(height))
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def refiner_path(sidecar: DetectorSidecar, settings: RefineSettings) -> str:
    """The second stage's file: ``[refine] model``, relative to the sidecar's folder."""
    return os.fspath(Path(sidecar.source).parent / settings.model)


def load_refiner(sidecar: DetectorSidecar, providers: list[str]) -> Refiner:
    """Open the second stage a sidecar names, checking it fits its table.

    Args:
        sidecar: The detector's sidecar (with a ``[refine]`` table).
        providers: onnxruntime's execution providers (the first stage's).

    Returns:
        The refiner.

    Raises:
        DetectorFileError: No such file, not ONNX, or a graph that does not fit.
    """
    settings = sidecar.refine
    if settings is None:
        raise ValueError("the sidecar has no [refine] table")
    source = refiner_path(sidecar, settings)
    if not os.path.isfile(source):
        missing = "no such file" if not os.path.exists(source) else "not a file"
        raise DetectorFileError(
            sidecar.source,
            "[refine] model",
            "an ONNX file (relative to the sidecar's folder)",
            settings.model,
            found_text=f"{settings.model!r}: {missing} {source}",
        )
    session = open_session(source, providers)
    nchw = sidecar.input.layout == "nchw"
    size = settings.window.size
    inputs = session.get_inputs()
    shape_want = f"[K, 3, {size}, {size}]" if nchw else f"[K, {size}, {size}, 3]"
    want = f"one float input {shape_want}"
    expected = f"{want} ([refine] size {size}, [input] layout {sidecar.input.layout!r})"
    if len(inputs) != 1:
        found = ", ".join(f"{i.name} {shape_text(i.shape)}" for i in inputs) or "none"
        raise DetectorFileError(source, "inputs", expected, None, found_text=found)
    inp = inputs[0]
    shape = list(inp.shape or [])
    found = f"{type_text(inp)} {shape_text(inp.shape)}"
    rest = (shape[1:] if nchw else [shape[3], shape[1], shape[2]]) if len(shape) == 4 else []
    fits = (
        inp.type in FLOAT_TYPES
        and len(shape) == 4
        and all(
            not isinstance(d, int) or d == v for d, v in zip(rest, (3, size, size), strict=True)
        )
    )
    if not fits:
        raise DetectorFileError(source, f"input {inp.name}", expected, None, found_text=found)
    refiner = Refiner(session, source, settings, Normaliser(sidecar.input, FLOAT_TYPES[inp.type]))
    # One run on black windows: the output's real shape.
    k = settings.window.candidates
    try:
        out = np.asarray(refiner.run(np.zeros((k, size, size, 3), np.uint8)))
    except Exception as exc:  # a graph that loads but does not run
        raise DetectorFileError(
            source, "", "a graph that runs on its input", None, found_text=first_line(exc)
        ) from None
    if out.shape != (k, 5):
        raise DetectorFileError(
            source,
            "output",
            f"[K, 5] rows score, cx, cy, w, h (K = {k} windows)",
            None,
            found_text=f"{out.dtype} {list(out.shape)} when run on {k} windows",
        )
    return refiner
