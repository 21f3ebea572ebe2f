"""How a frame is resampled to the size a network's input takes: `resample`.

Two interpolations (the sidecar's ``[input] interpolation``):

* **linear**: OpenCV's bilinear ``cv2.resize`` straight to the size. Shrinking a
  1280x720 frame 4x this way reads 2x2 of every 4x4 pixels and skips the rest, so a
  target a dozen pixels wide aliases and the sensor noise is barely averaged.
* **pyramid**: the mip-map rule. The frame is halved by exact 2x2 averages
  (``cv2.INTER_AREA`` at 1/2, OpenCV's fast path) while the half still covers the
  size on both axes, then resized bilinearly the rest of the way (at most 2x, where
  bilinear interpolation still reads every pixel). Every frame pixel counts, at a
  sixth of the cost of ``INTER_AREA`` straight to a non-integer ratio (0.45 ms
  against 2.9 ms for 1280x720 to 320x192 on one core here). Ultralytics' loaders
  shrink with ``INTER_AREA`` for the same reason.

Enlarging is bilinear in both.
"""

from __future__ import annotations

from typing import Any, cast

import cv2
from numpy.typing import NDArray

__all__ = ["INTERPOLATIONS", "resample"]

#: The interpolations `resample` knows.
INTERPOLATIONS: tuple[str, ...] = ("linear", "pyramid")


def resample(img: NDArray[Any], width: int, height: int, interpolation: str) -> NDArray[Any]:
    """Resize an image to ``width x height`` pixels.

    Args:
        img: ``(H, W)`` or ``(H, W, C)`` image.
        width: Target width.
        height: Target height.
        interpolation: One of `INTERPOLATIONS`.

    Returns:
        The resized image (``img`` itself when it already has the size).

    Raises:
        ValueError: An unknown interpolation.
    """
    if interpolation not in INTERPOLATIONS:
        raise ValueError(f"interpolation={interpolation!r}, expected one of {INTERPOLATIONS}")
    if interpolation == "pyramid":
        h, w = img.shape[:2]
        while w // 2 >= width and h // 2 >= height:
            img = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
            h, w = img.shape[:2]
    if img.shape[1] == width and img.shape[0] == height:
        return img
    return cast(NDArray[Any], cv2.resize(img, (width, height), interpolation=cv2.INTER_LINEAR))
