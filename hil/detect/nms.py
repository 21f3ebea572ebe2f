"""Intersection over union and greedy non-maximum suppression, in numpy.

`nms` is the classic greedy rule (Darknet's, YOLOv5's and torchvision's): take the
highest-scoring box left, drop every box that overlaps it by more than the IoU
threshold, repeat. Ties in score keep the input order (a stable sort), so the
result is one function of its inputs. Boxes are ``(N, 4)`` ``x1, y1, x2, y2``; a box
with no area has IoU 0 with everything.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["box_iou", "nms"]

F64 = NDArray[np.float64]


def box_iou(box: ArrayLike, boxes: ArrayLike) -> F64:
    """IoU of one box with each of ``boxes``.

    Args:
        box: ``(4,)`` ``x1, y1, x2, y2``.
        boxes: ``(N, 4)``.

    Returns:
        ``(N,)`` in [0, 1].
    """
    a = np.asarray(box, np.float64).reshape(4)
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    iw = np.clip(np.minimum(a[2], b[:, 2]) - np.maximum(a[0], b[:, 0]), 0.0, None)
    ih = np.clip(np.minimum(a[3], b[:, 3]) - np.maximum(a[1], b[:, 1]), 0.0, None)
    inter = iw * ih
    area_a = max(0.0, float(a[2] - a[0])) * max(0.0, float(a[3] - a[1]))
    area_b = np.clip(b[:, 2] - b[:, 0], 0.0, None) * np.clip(b[:, 3] - b[:, 1], 0.0, None)
    union = area_a + area_b - inter
    out = np.zeros(len(b), np.float64)
    np.divide(inter, union, out=out, where=union > 0)
    return np.clip(out, 0.0, 1.0)


def nms(boxes: ArrayLike, scores: ArrayLike, iou_threshold: float) -> NDArray[np.intp]:
    """Greedy non-maximum suppression.

    Args:
        boxes: ``(N, 4)``.
        scores: ``(N,)``.
        iou_threshold: A box overlapping a kept one by more than this is dropped.

    Returns:
        Indices of the kept boxes, highest score first (ties: input order).
    """
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    s = np.asarray(scores, np.float64).reshape(-1)
    order = np.argsort(-s, kind="stable")
    keep: list[int] = []
    while order.size:
        best = int(order[0])
        keep.append(best)
        rest = order[1:]
        order = rest[box_iou(b[best], b[rest]) <= iou_threshold]
    return np.asarray(keep, np.intp)
