"""HSV colour detector of the red helipad target.

Two passes keep it near a millisecond per 1280x720 frame:

1. Coarse: the frame is shrunk `HsvParams.downscale` times (area averaging, which
   also halves sensor noise), turned to HSV and thresholded on the red hue bands
   with loose saturation and chroma bounds. The outer contours of that mask are the
   candidates, largest first.
2. Fine: around each candidate, at full resolution (after a 3x3 mean), red pixels
   are thresholded at half the region's own peak saturation (the edge of a blurred
   step, so the box does not shrink or grow with blur or JPEG), and the red pieces
   are measured together. The first candidate big enough and square enough wins.

A square seen through a pinhole camera is a convex quadrilateral, so "square
enough" means: its outline (the convex hull of the red pieces) is solid (red, or the
light neutral of the white "H" and the plate, rather than ground), fills most of its
minimum-area rectangle (a perspective trapezoid fills >= 0.75 of it, a triangle 0.5),
and is not too elongated (a square seen 70 deg off the vertical is about 2.9 times
wider than tall; a bar is far longer).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.detect.errors import HsvParamsError
from hil.detect.protocol import Detection, check_frame

__all__ = ["HsvDetector", "HsvParams", "extreme_rows_centre"]

U8 = NDArray[np.uint8]

_KERNEL3 = np.ones((3, 3), np.uint8)

#: Pixels within this many columns of an extreme column count as on it (the corner
#: of a square turned near 45 degrees is a pixel or two wide after blur and JPEG).
_EXTREME_TOL_PX = 1


def extreme_rows_centre(
    points: NDArray[np.integer], width: int, height: int, tol_px: int = _EXTREME_TOL_PX
) -> float | None:
    """The row of a square's centre from its outline's leftmost and rightmost pixels.

    A square (any heading) is symmetric about its centre, so its leftmost and
    rightmost points are opposite corners (or opposite sides, seen square) and
    their middle is its centre. Along v that holds where the box cannot say it:
    a square that overfills the view along v still shows its side corners, at
    its centre row when turned 45 degrees. Each extreme column's rows (the pixels
    within ``tol_px`` of it) give their middle; the centre is the mean of the two.

    Args:
        points: ``(N, 2)`` (or OpenCV's ``(N, 1, 2)``) pixel ``(column, row)``
            indices of the outline, in the frame's rows.
        width: The frame's width in pixels.
        height: The frame's height in pixels.
        tol_px: Columns within this of the extreme one count.

    Returns:
        The centre's row in the pixel-edge convention of `Detection` (pixel j
        spans [j, j+1)), or None where an extreme column is the frame's first or
        last (the frame cuts the target there) or its pixels reach the top or
        bottom row: a cut side, whose middle is not the target's.
    """
    pts = np.asarray(points).reshape(-1, 2)
    if pts.shape[0] == 0:
        return None
    cols, rows = pts[:, 0], pts[:, 1]
    if cols.min() <= 0 or cols.max() >= width - 1:
        return None
    mids = []
    for col in (cols.min(), cols.max()):
        on = rows[np.abs(cols - col) <= tol_px]
        lo, hi = int(on.min()), int(on.max())
        if lo <= 0 or hi >= height - 1:
            return None
        mids.append(0.5 * (lo + hi) + 0.5)
    return 0.5 * (mids[0] + mids[1])


@dataclass(frozen=True, slots=True)
class HsvParams:
    """Thresholds of `HsvDetector`. Hue is OpenCV's 0-179 (degrees / 2); S, V 0-255.

    Attributes:
        hue_low_max: Red band 1 is hue [0, hue_low_max]. The target is hue 178-2,
            but a distant one blurred and JPEG-compressed (4:2:0 chroma) takes on
            the ground's colour and drifts to hue 5-13 on grass; 14 (28 deg) keeps
            it, and the nearest ground colour (sand, hue >= 24) stays 10 away.
        hue_high_min: Red band 2 is hue [hue_high_min, 179]: red wraps around 0.
            170 (drift towards magenta is smaller: no ground is blue-violet, and
            magenta-pink starts near 150).
        sat_min: Saturation bound for a crisp target. The target has S ~200 at any
            brightness (scaling keeps S) and the light-grey plate S ~0; 100 is the
            half-way mix, so the box edge falls on the red/grey edge.
        sat_floor: Lowest the adaptive bound (half the region's peak S) may go.
            A small target blurred into a white plate and JPEG-compressed keeps a
            peak S of only ~60-90; 40 still finds it. Noise alone cannot reach it
            once `chroma_min` is also required.
        sat_edge_ratio: The adaptive bound is this fraction of the region's peak
            saturation: 0.5 is the half-maximum of a blurred step edge.
        chroma_min: Minimum chroma (max - min of B, G, R, in levels). On dark
            grey pixels sensor noise gives a high S but a low chroma; 30 is above
            what noise of std 8 (3x3-averaged) gives and below any visible target.
        neutral_val_ratio: Inside the outline, pink or neutral pixels count as
            target when at least this fraction of the red's V: the white H
            (V 240) and plate (188) are lighter than the red (200); dark asphalt
            (~80) is not. 0.75 leaves room for shading and noise.
        val_min: Minimum value (brightness). The target at brightness 0.5 has V
            ~100; dark pixels have unstable hue, so below 50 nothing counts.
        coarse_sat_min: Saturation bound of the coarse pass. Averaging
            `downscale` x `downscale` pixels blends a small target with its plate;
            it must not be above `sat_floor`, or the fine pass never runs.
        min_area_px: Smallest outline area, in full-resolution pixels. The target
            from 30 m seen 60 deg off the vertical covers about 50 px; 16 px (4 x 4)
            is the least where shape tests still mean something.
        min_solidity: Minimum share of the outline that is target-coloured (see
            above): ~1 for the target, low where two red things have ground
            between them.
        min_rect_fill: Minimum outline area / minimum-area rectangle area. A square
            in perspective fills >= 0.75 of it, a disc 0.79, a triangle 0.5; 0.6
            leaves room for rounding on small blobs.
        max_aspect: Maximum long / short side of the minimum-area rectangle. A
            square viewed 70 deg off the vertical is about 2.9:1; 3.5 allows that
            plus pixel rounding, and rejects bars and stripes.
        downscale: Shrink factor of the coarse pass (1 disables it). 2 makes the
            whole-frame work 4x cheaper and still sees the target from 30 m.
        roi_margin_px: Margin in full-resolution pixels added around a coarse
            candidate (besides up to 24 px more for a split small target) before
            the fine pass, for blur and downscale rounding.
        max_candidates: Coarse blobs examined at full resolution, largest first;
            bounds the time spent on red clutter.
        fine_max_px: A candidate wider or taller than this (full-resolution
            pixels) is measured on the coarse image instead: one coarse pixel is
            then under 1% of its size, and the full-resolution pass costs most
            exactly there (a target filling the frame at low altitude).
    """

    hue_low_max: int = 14
    hue_high_min: int = 170
    sat_min: int = 100
    sat_floor: int = 40
    sat_edge_ratio: float = 0.5
    chroma_min: int = 30
    neutral_val_ratio: float = 0.75
    val_min: int = 50
    coarse_sat_min: int = 40
    min_area_px: float = 16.0
    min_solidity: float = 0.8
    min_rect_fill: float = 0.6
    max_aspect: float = 3.5
    downscale: int = 2
    roi_margin_px: int = 6
    max_candidates: int = 8
    fine_max_px: int = 256

    def __post_init__(self) -> None:
        ints = {
            "hue_low_max": (0, 89),
            "hue_high_min": (90, 180),
            "sat_min": (0, 255),
            "sat_floor": (0, 255),
            "chroma_min": (0, 255),
            "val_min": (0, 255),
            "coarse_sat_min": (0, 255),
            "downscale": (1, 8),
            "roi_margin_px": (0, 256),
            "max_candidates": (1, 1000),
            "fine_max_px": (8, 100_000),
        }
        for name, (lo, hi) in ints.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                raise HsvParamsError(name, value, f"an integer in [{lo}, {hi}]")
        floats = {
            "sat_edge_ratio": (0.0, 1.0),
            "neutral_val_ratio": (0.0, 2.0),
            "min_area_px": (1.0, 1e7),
            "min_solidity": (0.0, 1.0),
            "min_rect_fill": (0.0, 1.0),
            "max_aspect": (1.0, 1e3),
        }
        for name, (flo, fhi) in floats.items():
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not ok or not flo <= value <= fhi:
                raise HsvParamsError(name, value, f"a number in [{flo}, {fhi}]")


@dataclass(frozen=True, slots=True)
class _Blob:
    """A measured full-resolution red region (bbox half-open, in pixels).

    ``area`` counts its pixels with holes filled, ``solidity`` is that over its
    convex hull's pixels, ``rect_fill`` the hull's pixels over its minimum-area
    rectangle, ``aspect`` that rectangle's long over short side, ``centre_row``
    the row of its centre from its extreme columns (`extreme_rows_centre`).
    """

    x0: int
    y0: int
    x1: int
    y1: int
    area: float
    solidity: float
    rect_fill: float
    aspect: float
    centre_row: float | None = None


class HsvDetector:
    """Red-square helipad detector on HSV thresholds (implements `Detector`).

    Args:
        params: Thresholds; see `HsvParams` for why each default is what it is.

    Confidence is ``solidity * min(1, rect_fill / 0.9) * min(1, area / (4 *
    min_area_px))``: 1 for a big, clean square; lower for ragged or tiny blobs.
    """

    def __init__(self, params: HsvParams | None = None) -> None:
        self.params = params if params is not None else HsvParams()

    def detect(self, frame: NDArray[np.uint8]) -> Detection:
        """Find the largest plausible red square.

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            Its axis-aligned box in full-resolution pixels, or `Detection.not_found`.

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        img = check_frame(frame, "HsvDetector.detect")
        p = self.params
        h, w = img.shape[:2]
        ds = p.downscale if min(h, w) >= 8 * p.downscale else 1
        small = img
        if ds > 1:
            small = cast(U8, cv2.resize(img, (w // ds, h // ds), interpolation=cv2.INTER_AREA))
        candidates = self._candidates(small, ds)
        for x0, y0, x1, y1 in candidates[: p.max_candidates]:
            # The white H can split a small target into two coarse blobs: look at
            # least one blob size around, so the fine pass sees both halves.
            m = p.roi_margin_px + min(max(x1 - x0, y1 - y0), 24)
            roi = (max(0, x0 - m), max(0, y0 - m), min(w, x1 + m), min(h, y1 + m))
            if ds > 1 and max(x1 - x0, y1 - y0) > p.fine_max_px:
                blob = self._measure_coarse(small, roi, ds)
            else:
                blob = self._measure(img, *roi)
            if blob is not None and self._plausible(blob):
                conf = (
                    min(1.0, blob.solidity)
                    * min(1.0, blob.rect_fill / 0.9)
                    * min(1.0, blob.area / (4.0 * p.min_area_px))
                )
                return Detection(
                    found=True,
                    xmin=float(blob.x0),
                    ymin=float(blob.y0),
                    xmax=float(blob.x1),
                    ymax=float(blob.y1),
                    confidence=float(conf),
                    centre_row=blob.centre_row,
                )
        return Detection.not_found()

    def _coarse_mask(self, img: U8) -> U8:
        """Mask of red pixels (both hue bands: hue wraps at 180) on the coarse bound."""
        p = self.params
        hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
        lo1 = np.array([0, p.coarse_sat_min, p.val_min], np.uint8)
        hi1 = np.array([p.hue_low_max, 255, 255], np.uint8)
        lo2 = np.array([p.hue_high_min, p.coarse_sat_min, p.val_min], np.uint8)
        hi2 = np.array([179, 255, 255], np.uint8)
        mask = cv2.bitwise_or(cv2.inRange(hsv, lo1, hi1), cv2.inRange(hsv, lo2, hi2))
        return cast(U8, cv2.bitwise_and(mask, self._chroma_ok(img)))

    def _chroma_ok(self, img: U8) -> U8:
        """Mask of pixels whose chroma (max - min channel) reaches `chroma_min`."""
        b, g, r = cv2.split(img)
        chroma = cv2.subtract(cv2.max(cv2.max(b, g), r), cv2.min(cv2.min(b, g), r))
        return cast(U8, cv2.inRange(chroma, self.params.chroma_min, 255))

    def _candidates(self, small: U8, ds: int) -> list[tuple[int, int, int, int]]:
        """Full-resolution boxes of coarse red blobs, largest first."""
        mask = self._coarse_mask(small)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        # A blob must keep a quarter of its minimum area through the downscale blend.
        min_coarse = max(1.0, self.params.min_area_px / (4.0 * ds * ds))
        boxes: list[tuple[float, tuple[int, int, int, int]]] = []
        for c in contours:
            x, y, bw, bh = cv2.boundingRect(c)
            if bw * bh < min_coarse:
                continue
            boxes.append((float(bw * bh), (x * ds, y * ds, (x + bw) * ds, (y + bh) * ds)))
        boxes.sort(key=lambda item: -item[0])
        return [box for _, box in boxes]

    def _measure(self, img: U8, x0: int, y0: int, x1: int, y1: int) -> _Blob | None:
        """The red region of an ROI, measured at full resolution.

        The saturation bound adapts to the region: half its peak saturation (the
        edge of a blurred step), between `HsvParams.sat_floor` and `sat_min`.
        Blur and JPEG can cut the thin red ring around the white "H" of a distant
        target into pieces, so the pieces are measured together: their convex hull
        is the outline, and the hull is "solid" where it is red or a bright neutral
        colour (the H and the plate are light grey to white; ground is not).
        """
        p = self.params
        roi = img[y0:y1, x0:x1]
        if roi.size == 0:
            return None
        # A 3x3 mean divides sensor noise by 3 (noise on a dark grey plate otherwise
        # throws red-hued, saturated pixels) and moves no half-peak edge.
        smooth = cast(U8, cv2.blur(roi, (3, 3), borderType=cv2.BORDER_REPLICATE))
        hue, sat, val = cv2.split(cv2.cvtColor(smooth, cv2.COLOR_BGR2HSV))
        red_hue = cv2.bitwise_or(
            cv2.inRange(hue, 0, p.hue_low_max), cv2.inRange(hue, p.hue_high_min, 179)
        )
        lit = cv2.inRange(val, p.val_min, 255)
        base = cv2.bitwise_and(cv2.bitwise_and(red_hue, lit), cv2.inRange(sat, p.sat_floor, 255))
        base = cv2.bitwise_and(base, self._chroma_ok(smooth))
        _, peak, _, _ = cv2.minMaxLoc(sat, mask=base)
        bound = int(min(p.sat_min, max(p.sat_floor, round(p.sat_edge_ratio * peak))))
        red = cv2.bitwise_and(base, cv2.inRange(sat, bound, 255))
        red = cv2.morphologyEx(red, cv2.MORPH_CLOSE, _KERNEL3)
        contours, _ = cv2.findContours(red, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return None
        sizes = [w * h for _, _, w, h in (cv2.boundingRect(c) for c in contours)]
        biggest = max(sizes)
        # Pieces much smaller than the main one are speckle, not the target.
        pieces = [c for c, size in zip(contours, sizes, strict=True) if size * 8 >= biggest]
        points = np.vstack(pieces)
        hull = np.zeros_like(red)
        cv2.fillConvexPoly(hull, cv2.convexHull(points), 255)
        solid = np.zeros_like(red)
        cv2.drawContours(solid, pieces, -1, 255, thickness=cv2.FILLED)
        # Inside the outline, red of any saturation (pink where it mixes with the H)
        # and neutral colours count as target, if about as light as the red: the H
        # and plate are, dark asphalt and coloured ground are not.
        red_val = cv2.mean(val, mask=red)[0]
        light = cv2.inRange(val, int(p.neutral_val_ratio * red_val), 255)
        neutral = cv2.inRange(sat, 0, max(0, p.sat_floor - 1))
        target_like = cv2.bitwise_and(cv2.bitwise_or(red_hue, neutral), light)
        solid = cv2.bitwise_and(cv2.bitwise_or(solid, target_like), hull)
        hull_px = float(cv2.countNonZero(hull))
        (_, _), (rw, rh), _ = cv2.minAreaRect(points)
        # Points are pixel centres: a blob of n x m pixels has an (n-1) x (m-1) rect.
        long_side, short_side = max(rw, rh) + 1.0, min(rw, rh) + 1.0
        bx, by, bw, bh = cv2.boundingRect(points)
        row = extreme_rows_centre(
            points.reshape(-1, 2) + np.array([x0, y0]), img.shape[1], img.shape[0]
        )
        return _Blob(
            x0=x0 + bx,
            y0=y0 + by,
            x1=x0 + bx + bw,
            y1=y0 + by + bh,
            area=hull_px,
            solidity=float(cv2.countNonZero(solid)) / hull_px if hull_px > 0 else 0.0,
            rect_fill=min(1.0, hull_px / (long_side * short_side)),
            aspect=long_side / short_side,
            centre_row=row,
        )

    def _measure_coarse(self, small: U8, roi: tuple[int, int, int, int], ds: int) -> _Blob | None:
        """`_measure` on the coarse image, scaled back to full-resolution pixels."""
        x0, y0, x1, y1 = roi
        blob = self._measure(small, x0 // ds, y0 // ds, -(-x1 // ds), -(-y1 // ds))
        if blob is None:
            return None
        return _Blob(
            x0=blob.x0 * ds,
            y0=blob.y0 * ds,
            x1=blob.x1 * ds,
            y1=blob.y1 * ds,
            area=blob.area * ds * ds,
            solidity=blob.solidity,
            rect_fill=blob.rect_fill,
            aspect=blob.aspect,
            centre_row=blob.centre_row * ds if blob.centre_row is not None else None,
        )

    def _plausible(self, blob: _Blob) -> bool:
        """Whether a blob is big enough and square enough to be the target."""
        p = self.params
        return (
            blob.area >= p.min_area_px
            and blob.solidity >= p.min_solidity
            and blob.rect_fill >= p.min_rect_fill
            and blob.aspect <= p.max_aspect
        )
