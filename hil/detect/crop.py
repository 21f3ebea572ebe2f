"""The square window of a frame round a candidate box that a second stage looks at: `crop`.

A box found on a quarter-size input is a few pixels off; at 30 m the target is a
dozen frame pixels wide and two input pixels of error are an IoU below 0.5. A
second stage (`hil.detect.refine`) looks again at the full-resolution frame, at a
square window round each candidate:

* centred on the candidate box, ``context`` times its longer side (at least
  ``min_side`` frame pixels), the side rounded to whole pixels and the corner to
  the pixel grid, so the window is exact frame pixels;
* the part beyond the frame's edge is black, so the second stage sees where the
  frame ends (and that a target there is cut by it);
* resampled to ``size x size`` (`hil.detect.resample`, ``pyramid``: every pixel
  counts when it is shrunk), the frame's part alone, placed on the black.

`Window` maps boxes between the frame and the window's unit square (0-1 from its
top-left corner), the coordinates the second stage's output is in. Training
(`hil.learn.refine_data`) cuts its windows with this same function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.detect.resample import resample

__all__ = ["Window", "WindowSettings", "crop", "window_of"]

Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class WindowSettings:
    """Which windows a second stage looks at, and how they are cut.

    Attributes:
        size: The window's side as the second stage sees it, pixels.
        context: Window side over the candidate's longer side.
        min_side: The least window side, frame pixels.
        candidates: First-stage candidates looked at again, best first.
    """

    size: int = 64
    context: float = 2.5
    min_side: int = 32
    candidates: int = 3


@dataclass(frozen=True, slots=True)
class Window:
    """A square window of a frame: its top-left corner and side, frame pixels.

    Attributes:
        x: Left edge (may be negative: beyond the frame).
        y: Top edge.
        side: Side length, at least 1.
    """

    x: int
    y: int
    side: int

    def to_unit(self, box: Box) -> Box:
        """A frame box in the window's unit square."""
        s = float(self.side)
        return (
            (box[0] - self.x) / s,
            (box[1] - self.y) / s,
            (box[2] - self.x) / s,
            (box[3] - self.y) / s,
        )

    def to_frame(self, box: Box) -> Box:
        """A box in the window's unit square, in frame pixels."""
        s = float(self.side)
        return (
            self.x + box[0] * s,
            self.y + box[1] * s,
            self.x + box[2] * s,
            self.y + box[3] * s,
        )


def window_of(box: Box, context: float, min_side: int) -> Window:
    """The window round a candidate box.

    Args:
        box: ``(x1, y1, x2, y2)`` frame pixels.
        context: Window side over the box's longer side.
        min_side: The least side, frame pixels.

    Returns:
        The window, centred on the box (to the pixel).
    """
    cx, cy = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    longer = max(box[2] - box[0], box[3] - box[1], 0.0)
    side = max(int(min_side), math.ceil(context * longer), 1)
    return Window(round(cx - side / 2), round(cy - side / 2), side)


def crop(frame: NDArray[np.uint8], window: Window, size: int) -> NDArray[np.uint8]:
    """The window's pixels, black beyond the frame, resampled to ``size x size``.

    Args:
        frame: ``(H, W, 3)`` BGR uint8.
        window: The window (`window_of`).
        size: The output side.

    Returns:
        ``(size, size, 3)`` uint8.
    """
    h, w = frame.shape[:2]
    x0, y0, x1, y1 = window.x, window.y, window.x + window.side, window.y + window.side
    inner: NDArray[Any] = frame[max(0, y0) : min(h, y1), max(0, x0) : min(w, x1)]
    out = np.zeros((size, size, 3), np.uint8)
    if inner.size == 0:
        return out
    # The frame's part is resampled alone and placed on black: a window of a box
    # filling the frame is several times the frame, and padding it first would
    # copy all of that.
    # Each edge of the frame's part is rounded on its own, so a sliver of frame at
    # the window's edge may round to nothing (then the window is all black).
    scale = size / window.side
    left, right = (min(size, round((v - x0) * scale)) for v in (max(0, x0), min(w, x1)))
    top, bottom = (min(size, round((v - y0) * scale)) for v in (max(0, y0), min(h, y1)))
    if right <= left or bottom <= top:
        return out
    out[top:bottom, left:right] = resample(inner, right - left, bottom - top, "pyramid")
    return out
