"""The output layouts of exported YOLO-family detectors, decoded to boxes, in numpy.

Four layouts (docs/detectors.md has their sources); the score of class ``c``:

* ``darknet`` ``[N, 5 + C]``, rows ``cx, cy, w, h, objectness, s_0 .. s_C-1``: ``s_c``
  (OpenCV's Darknet region layer has multiplied the objectness in already);
* ``yolov5`` ``[1, A, 5 + C]``, rows ``cx, cy, w, h, objectness, p_0 .. p_C-1``:
  ``objectness * p_c`` (YOLOv5's ``non_max_suppression``);
* ``yolov8`` ``[1, 4 + C, A]``, columns ``cx, cy, w, h, p_0 .. p_C-1``: ``p_c`` (no
  objectness; YOLOv8 and YOLO11);
* ``plain`` ``[N, 6]`` or ``[1, N, 6]``, rows ``x1, y1, x2, y2, score, class`` after
  NMS: ``score`` where ``class == c``.

Scores are probabilities (every exporter above applies the sigmoid in the graph).
Coordinates are network-input pixels, or fractions of the input's width and height
(``normalized``: Darknet's default). Each box counts for its best class only (the
single-label rule of YOLOv5's and Ultralytics' NMS): the helipad's boxes are those
whose best class is the helipad's. `decode_detections` then keeps those at or above
the score threshold, runs `hil.detect.nms.nms`, maps the boxes back to the frame
(`hil.detect.letterbox.Fit`) and clips them to it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hil.detect.letterbox import Fit
from hil.detect.nms import nms
from hil.detect.protocol import Detection

__all__ = [
    "COORDINATES",
    "DEFAULT_COORDINATES",
    "LAYOUTS",
    "Candidates",
    "check_output_shape",
    "decode",
    "decode_detections",
]

F64 = NDArray[np.float64]

#: The layouts, and what shape each expects (for messages).
LAYOUTS: dict[str, str] = {
    "darknet": "[N, 5 + C]",
    "yolov5": "[1, A, 5 + C]",
    "yolov8": "[1, 4 + C, A]",
    "plain": "[N, 6] or [1, N, 6]",
}
#: How box coordinates may be given.
COORDINATES: tuple[str, ...] = ("pixels", "normalized")
#: Each layout's usual coordinates.
DEFAULT_COORDINATES: dict[str, str] = {
    "darknet": "normalized",
    "yolov5": "pixels",
    "yolov8": "pixels",
    "plain": "pixels",
}

#: A dimension of a graph's output: a size, or None / a name when it is dynamic.
Dim = int | str | None


@dataclass(frozen=True, slots=True)
class Candidates:
    """Every box a network output holds, before any threshold.

    Attributes:
        boxes: ``(N, 4)`` ``x1, y1, x2, y2`` in network-input pixels.
        scores: ``(N,)`` the score of each box's best class.
        classes: ``(N,)`` that class.
    """

    boxes: F64
    scores: F64
    classes: NDArray[np.int64]


def _static(dim: Dim) -> int | None:
    return dim if isinstance(dim, int) and dim >= 0 else None


def check_output_shape(layout: str, shape: Sequence[Dim]) -> tuple[str | None, int | None]:
    """Whether an output shape fits a layout, and how many classes it holds.

    Dynamic dimensions (None or a name) fit anything.

    Args:
        layout: One of `LAYOUTS`.
        shape: The output's shape.

    Returns:
        ``(problem, classes)``: the problem (``rank 2``, ``batch 4``...) is None when
        the shape fits; classes is C when the shape says it (never for ``plain``).
    """
    dims = [_static(d) for d in shape]
    rank = {"darknet": (2,), "yolov5": (3,), "yolov8": (3,), "plain": (2, 3)}[layout]
    if len(dims) not in rank:
        return f"rank {len(dims)}", None
    if len(dims) == 3 and dims[0] not in (None, 1):
        return f"batch {dims[0]}", None
    if layout == "plain":
        if dims[-1] not in (None, 6):
            return f"rows of {dims[-1]} values", None
        return None, None
    width = dims[2] if layout == "yolov5" else dims[1]
    fixed = 4 if layout == "yolov8" else 5
    if width is None:
        return None, None
    if width < fixed + 1:
        return f"{width} values a box, no class", None
    return None, width - fixed


def _xywh_to_xyxy(xywh: F64) -> F64:
    half = xywh[:, 2:4] / 2.0
    return np.concatenate([xywh[:, 0:2] - half, xywh[:, 0:2] + half], axis=1)


def decode(
    layout: str, output: ArrayLike, input_w: int, input_h: int, coordinates: str = "pixels"
) -> Candidates:
    """Every box of one network output, in network-input pixels.

    Args:
        layout: One of `LAYOUTS`.
        output: The output tensor, of the layout's shape (`check_output_shape`).
        input_w: Network input width (for ``normalized`` coordinates).
        input_h: Network input height.
        coordinates: ``pixels`` or ``normalized``.

    Returns:
        The candidates; rows holding a NaN or an infinity are left out.

    Raises:
        ValueError: The output does not have the layout's shape.
    """
    out = np.asarray(output, np.float64)
    problem, _ = check_output_shape(layout, out.shape)
    if problem is not None:
        raise ValueError(f"output {list(out.shape)} is not {layout} {LAYOUTS[layout]}: {problem}")
    if layout == "plain":
        rows = out.reshape(-1, 6)
        boxes, scores = rows[:, 0:4], rows[:, 4]
        classes = np.rint(np.nan_to_num(rows[:, 5], nan=-1.0, posinf=-1.0, neginf=-1.0))
    else:
        if layout == "darknet":
            rows = out
        elif layout == "yolov5":
            rows = out[0]
        else:
            rows = out[0].T
        fixed = 4 if layout == "yolov8" else 5
        boxes = _xywh_to_xyxy(rows[:, 0:4])
        per_class = rows[:, fixed:]
        if layout == "yolov5":
            per_class = per_class * rows[:, 4:5]
        classes = np.argmax(np.nan_to_num(per_class, nan=-np.inf), axis=1).astype(np.float64)
        scores = np.take_along_axis(per_class, classes.astype(np.intp)[:, None], axis=1)[:, 0]
    if coordinates == "normalized":
        boxes = boxes * np.array([input_w, input_h, input_w, input_h], np.float64)
    finite = np.isfinite(boxes).all(axis=1) & np.isfinite(scores)
    return Candidates(
        boxes=np.ascontiguousarray(boxes[finite]),
        scores=np.ascontiguousarray(scores[finite]),
        classes=classes[finite].astype(np.int64),
    )


def decode_detections(
    layout: str,
    output: ArrayLike,
    fit: Fit,
    *,
    class_index: int,
    score_threshold: float,
    iou_threshold: float,
    coordinates: str = "pixels",
) -> list[Detection]:
    """The helipad boxes of one network output, in frame pixels, best first.

    Args:
        layout: One of `LAYOUTS`.
        output: The output tensor.
        fit: How the frame was fitted to the input.
        class_index: The helipad's class.
        score_threshold: Boxes scoring less are dropped.
        iou_threshold: The NMS threshold.
        coordinates: ``pixels`` or ``normalized``.

    Returns:
        The kept boxes after NMS, clipped to the frame (boxes with no area left are
        dropped), highest score first; confidence is the score clipped to [0, 1].
    """
    cands = decode(layout, output, fit.input_w, fit.input_h, coordinates)
    mine = (cands.classes == class_index) & (cands.scores >= score_threshold)
    boxes, scores = cands.boxes[mine], cands.scores[mine]
    # Degenerate boxes (x2 < x1) are not boxes; NMS and the clip assume order.
    ordered = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
    boxes, scores = boxes[ordered], scores[ordered]
    found: list[Detection] = []
    for i in nms(boxes, scores, iou_threshold):
        x1, y1, x2, y2 = fit.to_frame(boxes[i])[0]
        x1, x2 = np.clip([x1, x2], 0.0, fit.frame_w)
        y1, y2 = np.clip([y1, y2], 0.0, fit.frame_h)
        if x2 <= x1 or y2 <= y1:
            continue
        confidence = float(np.clip(scores[i], 0.0, 1.0))
        found.append(Detection(True, float(x1), float(y1), float(x2), float(y2), confidence))
    return found
