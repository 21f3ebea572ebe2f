"""``--detector fused``: the CNN proposes the box, the colour mask inside it gives the edge.

The two detectors fail in different places. The colour mask (`hil.detect.hsv`) puts
its box edge on the red/grey edge of the target to a pixel, but it takes whatever is
red and square: a red tarp or car beside the platform, or the red-clay ground all
round it. The CNN (`hil.detect.cnn`) tells the target from red clutter, but its box
is a network's regression, a few pixels loose. So:

1. the CNN finds the target (its box and its confidence; nothing found is nothing);
   a box under `FusedParams.min_side_px` is kept as it is (far off, the CNN's
   full-resolution second stage places it better than the blurred mask does);
2. the colour mask looks only at the CNN's box enlarged by `FusedParams.margin` of
   its side on each side (plus `margin_px`, for blur), so a distractor outside that
   window is never seen;
3. the mask's box is taken where it is consistent with the CNN's, else the CNN's box
   is kept as it is. Consistent means all of:

   * it does not touch the window's edge (where that edge is not the frame's): a
     blob that runs out of the window is red ground or a distractor against the
     target, not the target, which the margin leaves room round;
   * each side is `min_size_ratio` to `max_size_ratio` of the CNN box's (the mask's
     blob must be the target's size: red ground fills the whole window, a red
     patch beside the target is a fraction of it);
   * its centre is within `max_centre_offset` of the CNN box's side of the CNN's
     centre.

   The mask's own rules (square enough, solid, big enough: `hil.detect.hsv`) hold
   inside the window too.

The confidence is the CNN's: whether there is a target is the CNN's call, where its
edge is the mask's. It runs where the CNN runs (``--device``); the mask on the CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.detect.errors import DetectorSpecError
from hil.detect.hsv import HsvDetector
from hil.detect.protocol import Detection, Detector, check_frame

__all__ = ["FUSED_NAME", "FusedDetector", "FusedParams", "load_fused"]

#: The registered name.
FUSED_NAME = "fused"

Box = tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class FusedParams:
    """When the colour mask's box replaces the CNN's (`FusedDetector`).

    Attributes:
        margin: The window round the CNN box grows by this fraction of the box's
            side on each side. The CNN box is off the true one by well under a
            quarter of its side; 0.3 keeps the whole target inside, and the room
            round it is what tells a target from a blob that runs on.
        margin_px: Pixels added to the margin (blur spreads a small target's edge).
        min_size_ratio: The mask box's width and height are each at least this
            fraction of the CNN box's.
        max_size_ratio: ... and at most this multiple: more is red round the target.
        max_centre_offset: The centres differ by at most this fraction of the CNN
            box's larger side, in each axis.
        min_side_px: The mask is looked at only where the CNN box's larger side is
            this many pixels or more. A smaller target is blurred and compressed
            into its plate and the mask's edge wanders, while the CNN's second
            stage sees it at full resolution: on held-out renders (seed 7) the
            mask's centre is the nearer from about 48 px up (0.4 % of the side
            off, against 0.7 % for the CNN; below, 1.1-1.7 % against 0.9-1.1 %).
    """

    margin: float = 0.3
    margin_px: int = 6
    min_size_ratio: float = 0.6
    max_size_ratio: float = 1.3
    max_centre_offset: float = 0.25
    min_side_px: float = 48.0

    def __post_init__(self) -> None:
        checks = {
            "margin": (0.0, 5.0),
            "margin_px": (0.0, 256.0),
            "min_size_ratio": (0.0, 1.0),
            "max_size_ratio": (1.0, 100.0),
            "max_centre_offset": (0.0, 5.0),
            "min_side_px": (0.0, 100_000.0),
        }
        for name, (lo, hi) in checks.items():
            value = getattr(self, name)
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if not ok or not lo <= value <= hi or not math.isfinite(value):
                raise DetectorSpecError(f"fused {name}", value, f"a number in [{lo:g}, {hi:g}]")


class FusedDetector:
    """The CNN's detection with the colour mask's edge (implements `Detector`).

    Args:
        proposer: The detector that finds the target (the shipped CNN).
        mask: The colour detector run inside the proposer's window.
        params: When the mask's box is taken; see `FusedParams`.
        name: What results and recordings name it.

    Attributes:
        name: Its name.
        device: Where the proposer runs (``cpu``, ``cuda``).
        device_note: Why there.
        providers: The proposer's onnxruntime execution providers (None: not ONNX).
        last_source: Which box the last detection took: ``mask``, ``proposer``
            (the mask was not consistent) or ``none`` (nothing found).
    """

    def __init__(
        self,
        proposer: Detector,
        mask: HsvDetector | None = None,
        params: FusedParams | None = None,
        name: str = FUSED_NAME,
    ) -> None:
        self.proposer = proposer
        self.mask = mask if mask is not None else HsvDetector()
        self.params = params if params is not None else FusedParams()
        self.name = name
        self.device = str(getattr(proposer, "device", "cpu"))
        self.device_note = str(getattr(proposer, "device_note", ""))
        self.providers = getattr(proposer, "providers", None)
        self.last_source = "none"

    def detect(self, frame: NDArray[np.uint8]) -> Detection:
        """The proposer's detection, its box replaced by the mask's where consistent.

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            The detection, or `Detection.not_found`.

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        img = check_frame(frame, "FusedDetector.detect")
        found = self.proposer.detect(img)
        if not found.found:
            self.last_source = "none"
            return found
        if max(found.xmax - found.xmin, found.ymax - found.ymin) < self.params.min_side_px:
            self.last_source = "proposer"
            return found
        h, w = img.shape[:2]
        window = self.window(found, w, h)
        x0, y0, x1, y1 = window
        tight = self.mask.detect(img[y0:y1, x0:x1]) if x1 > x0 and y1 > y0 else None
        if tight is None or not tight.found:
            self.last_source = "proposer"
            return found
        box = (tight.xmin + x0, tight.ymin + y0, tight.xmax + x0, tight.ymax + y0)
        if not self.consistent(box, found, window, w, h):
            self.last_source = "proposer"
            return found
        self.last_source = "mask"
        row = tight.centre_row + y0 if tight.centre_row is not None else None
        # The window's top or bottom inside the frame is no cut side: a blob that
        # reaches it is not consistent (above), so its row holds in the frame.
        return Detection(True, *box, confidence=found.confidence, centre_row=row)

    def window(self, found: Detection, width: int, height: int) -> tuple[int, int, int, int]:
        """The frame pixels the mask looks at: the box enlarged, clipped to the frame."""
        p = self.params
        mx = p.margin * (found.xmax - found.xmin) + p.margin_px
        my = p.margin * (found.ymax - found.ymin) + p.margin_px
        return (
            max(0, math.floor(found.xmin - mx)),
            max(0, math.floor(found.ymin - my)),
            min(width, math.ceil(found.xmax + mx)),
            min(height, math.ceil(found.ymax + my)),
        )

    def consistent(
        self,
        box: Box,
        found: Detection,
        window: tuple[int, int, int, int],
        width: int,
        height: int,
    ) -> bool:
        """Whether the mask's box (frame pixels) may replace the proposer's (`FusedParams`)."""
        p = self.params
        x0, y0, x1, y1 = window
        # A blob that runs out of the window (where the window is not cut by the
        # frame's edge) is red beyond the target: red ground, or a distractor touching.
        if (
            (x0 > 0 and box[0] <= x0)
            or (y0 > 0 and box[1] <= y0)
            or (x1 < width and box[2] >= x1)
            or (y1 < height and box[3] >= y1)
        ):
            return False
        cw, ch = found.xmax - found.xmin, found.ymax - found.ymin
        if cw <= 0 or ch <= 0:
            return False
        rw, rh = (box[2] - box[0]) / cw, (box[3] - box[1]) / ch
        if not all(p.min_size_ratio <= r <= p.max_size_ratio for r in (rw, rh)):
            return False
        side = max(cw, ch)
        du = abs(0.5 * (box[0] + box[2]) - 0.5 * (found.xmin + found.xmax))
        dv = abs(0.5 * (box[1] + box[3]) - 0.5 * (found.ymin + found.ymax))
        return du <= p.max_centre_offset * side and dv <= p.max_centre_offset * side


def load_fused(device: str = "cpu") -> FusedDetector:
    """The shipped CNN with the colour mask's edge.

    Args:
        device: Where the CNN runs: ``cpu``, ``cuda`` or ``auto``.

    Returns:
        The detector, named ``fused``.

    Raises:
        DetectorFileError: The shipped CNN is missing or does not fit its sidecar.
        DetectorDeviceError: ``cuda`` where onnxruntime has no CUDA provider.
    """
    from hil.detect.cnn import load_cnn

    return FusedDetector(load_cnn(device))
