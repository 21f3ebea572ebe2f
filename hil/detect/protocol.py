"""The detector protocol: a BGR frame in, one helipad bounding box out."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from hil.detect.errors import FrameError

__all__ = ["Detection", "Detector", "check_frame"]


@dataclass(frozen=True, slots=True)
class Detection:
    """The helipad target found in one frame (or its absence).

    Coordinates are pixels in the convention of `hil.core.camera`: u to the right,
    v down, origin at the top-left corner of the image, pixel (i, j) covering
    [i, i+1) x [j, j+1). A box over pixel columns 10..19 has xmin 10 and xmax 20.

    Attributes:
        found: Whether a target was detected; when False the box is all zeros.
        xmin: Left edge.
        ymin: Top edge.
        xmax: Right edge.
        ymax: Bottom edge.
        confidence: Detector confidence in [0, 1] (0 when not found).
        centre_row: The image row (v, pixels) of the target's centre measured
            from its colour mask's leftmost and rightmost pixels, the side corners
            of the square (`hil.detect.hsv.extreme_rows_centre`): a measurement of
            v where the box cannot give one, because the target overfills the
            view along v. None where the detector has no mask (the CNN alone) or
            an extreme column touches the top or bottom of the frame. Kept in the
            process (the controller reads it); the ``hil_msgs/Detection`` message
            and recordings do not carry it.
    """

    found: bool
    xmin: float
    ymin: float
    xmax: float
    ymax: float
    confidence: float
    centre_row: float | None = None

    @classmethod
    def not_found(cls) -> Detection:
        """The detection of an empty frame."""
        return cls(found=False, xmin=0.0, ymin=0.0, xmax=0.0, ymax=0.0, confidence=0.0)

    @property
    def center(self) -> tuple[float, float]:
        """Box centre (u, v), the paper's eq. 1."""
        return (0.5 * (self.xmin + self.xmax), 0.5 * (self.ymin + self.ymax))


@runtime_checkable
class Detector(Protocol):
    """Anything that finds the helipad target in a BGR frame."""

    def detect(self, frame: NDArray[np.uint8]) -> Detection:
        """Detect the target.

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            The detection (``found`` False when there is no target).

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        ...


def check_frame(frame: object, where: str) -> NDArray[np.uint8]:
    """Check that a value is an (H, W, 3) uint8 image and return it C-contiguous.

    Args:
        frame: The value to check.
        where: Who is checking, for the error message.

    Returns:
        The frame (a contiguous copy only when it was not contiguous).

    Raises:
        FrameError: The value is not an (H, W, 3) uint8 array with H, W >= 1.
    """
    if not isinstance(frame, np.ndarray):
        raise FrameError(where, None, type(frame).__name__)
    if (
        frame.dtype != np.uint8
        or frame.ndim != 3
        or frame.shape[2] != 3
        or frame.shape[0] < 1
        or frame.shape[1] < 1
    ):
        raise FrameError(where, tuple(int(n) for n in frame.shape), str(frame.dtype))
    arr: NDArray[np.uint8] = np.ascontiguousarray(frame)
    return arr
