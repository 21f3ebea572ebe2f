"""How a camera frame is fitted to a network's input, and boxes mapped back: `Fit`.

Two fits (`fit_frame`), both pure arithmetic (numpy only):

* **letterbox**, as Ultralytics' YOLOv5 and YOLOv8 prepare an image: the frame is
  scaled by ``r = min(input_w / w, input_h / h)`` to ``round(w r) x round(h r)``
  pixels and centred, the rest padded; the padding left and above is
  ``round(pad / 2 - 0.1)``, the rule of YOLOv5's ``letterbox``
  (``utils/augmentations.py``), so a network trained that way sees the same pixels.
* **stretch**: the frame is resized to the input, aspect ratio lost.

A box maps with each axis' own scale, ``scaled_w / w`` and ``scaled_h / h`` (the
sizes the frame was really resized to, not ``r``), so that `Fit.to_frame` inverts
`Fit.to_input` to float rounding. Boxes are ``(N, 4)`` arrays of ``x1, y1, x2, y2``
in the pixel-edge convention of `hil.detect.protocol.Detection`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Fit", "fit_frame"]

F64 = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Fit:
    """Where a frame lies inside the network's input.

    Attributes:
        frame_w: Frame width, pixels.
        frame_h: Frame height.
        input_w: Network input width.
        input_h: Network input height.
        scaled_w: Width the frame is resized to (``input_w`` when stretched).
        scaled_h: Height the frame is resized to.
        left: Padding columns left of the frame.
        top: Padding rows above it.
    """

    frame_w: int
    frame_h: int
    input_w: int
    input_h: int
    scaled_w: int
    scaled_h: int
    left: int
    top: int

    def __post_init__(self) -> None:
        sizes = (self.frame_w, self.frame_h, self.input_w, self.input_h)
        if min(sizes) < 1 or min(self.scaled_w, self.scaled_h) < 1:
            raise ValueError(f"sizes must be >= 1: {self!r}")
        if self.left < 0 or self.top < 0:
            raise ValueError(f"padding must be >= 0: {self!r}")
        if self.left + self.scaled_w > self.input_w or self.top + self.scaled_h > self.input_h:
            raise ValueError(f"the frame does not fit the input: {self!r}")

    @property
    def right(self) -> int:
        """Padding columns right of the frame."""
        return self.input_w - self.scaled_w - self.left

    @property
    def bottom(self) -> int:
        """Padding rows below the frame."""
        return self.input_h - self.scaled_h - self.top

    @property
    def scale(self) -> tuple[float, float]:
        """Input pixels per frame pixel, ``(x, y)``."""
        return (self.scaled_w / self.frame_w, self.scaled_h / self.frame_h)

    def to_input(self, boxes: ArrayLike) -> F64:
        """Map ``(N, 4)`` frame-pixel boxes to network-input pixels."""
        b = np.asarray(boxes, np.float64).reshape(-1, 4)
        sx, sy = self.scale
        offset = np.array([self.left, self.top, self.left, self.top], np.float64)
        out: F64 = b * np.array([sx, sy, sx, sy]) + offset
        return out

    def to_frame(self, boxes: ArrayLike) -> F64:
        """Map ``(N, 4)`` network-input boxes back to frame pixels (no clipping)."""
        b = np.asarray(boxes, np.float64).reshape(-1, 4)
        sx, sy = self.scale
        offset = np.array([self.left, self.top, self.left, self.top], np.float64)
        out: F64 = (b - offset) / np.array([sx, sy, sx, sy])
        return out


def fit_frame(resize: str, frame_w: int, frame_h: int, input_w: int, input_h: int) -> Fit:
    """Fit a frame to a network input.

    Args:
        resize: ``letterbox`` (aspect ratio kept, the frame centred, the rest
            padding) or ``stretch`` (resized to the whole input).
        frame_w: Frame width.
        frame_h: Frame height.
        input_w: Network input width.
        input_h: Network input height.

    Returns:
        The fit.

    Raises:
        ValueError: ``resize`` is neither.
    """
    if resize == "stretch":
        return Fit(frame_w, frame_h, input_w, input_h, input_w, input_h, 0, 0)
    if resize != "letterbox":
        raise ValueError(f"resize={resize!r}, expected letterbox or stretch")
    r = min(input_w / frame_w, input_h / frame_h)
    # Python's round, as YOLOv5's letterbox; never 0, never past the input.
    scaled_w = min(input_w, max(1, round(frame_w * r)))
    scaled_h = min(input_h, max(1, round(frame_h * r)))
    left = round((input_w - scaled_w) / 2 - 0.1)
    top = round((input_h - scaled_h) / 2 - 0.1)
    return Fit(frame_w, frame_h, input_w, input_h, scaled_w, scaled_h, max(0, left), max(0, top))
