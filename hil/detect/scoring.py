"""How a detector is scored against the true target box, frame by frame.

One rule for the training curve (`hil.learn.detector_train`), the benchmark
(tools/bench_detect.py) and the tests, in the spirit of PASCAL VOC's: a detection
**hits** when it overlaps the true box by an IoU of at least `HIT_IOU`; any other
detection is a **false positive** (a distractor, the ground, or a frame without the
target); a frame with the target and no hit is a **miss**.

* recall: hits / frames with the target;
* precision: hits / detections;
* false-positive rate: false positives / all frames;
* mean IoU: over the hits.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["HIT_IOU", "DetectionScore", "iou", "score_detections"]

#: The overlap a detection needs to count as the target.
HIT_IOU = 0.5

Box = tuple[float, float, float, float]


def iou(a: Box, b: Box) -> float:
    """Intersection over union of two ``(xmin, ymin, xmax, ymax)`` boxes (0 if empty)."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


@dataclass(frozen=True, slots=True)
class DetectionScore:
    """Counts over a set of frames, and the rates derived from them.

    Attributes:
        frames: Frames scored.
        with_target: Frames whose truth has the target.
        detections: Frames with a detection.
        hits: Detections overlapping the truth by `HIT_IOU` or more.
        false_positives: Other detections.
        iou_sum: Sum of the hits' IoU.
    """

    frames: int = 0
    with_target: int = 0
    detections: int = 0
    hits: int = 0
    false_positives: int = 0
    iou_sum: float = 0.0

    @property
    def recall(self) -> float:
        """Hits over frames with the target (NaN without any)."""
        return self.hits / self.with_target if self.with_target else math.nan

    @property
    def precision(self) -> float:
        """Hits over detections (NaN without any)."""
        return self.hits / self.detections if self.detections else math.nan

    @property
    def false_positive_rate(self) -> float:
        """False positives over frames (NaN without any)."""
        return self.false_positives / self.frames if self.frames else math.nan

    @property
    def mean_iou(self) -> float:
        """Mean IoU of the hits (NaN without any)."""
        return self.iou_sum / self.hits if self.hits else math.nan

    def add(self, truth: Box | None, detection: Box | None) -> DetectionScore:
        """This score with one more frame."""
        overlap = iou(truth, detection) if truth is not None and detection is not None else 0.0
        hit = overlap >= HIT_IOU
        return DetectionScore(
            frames=self.frames + 1,
            with_target=self.with_target + (truth is not None),
            detections=self.detections + (detection is not None),
            hits=self.hits + hit,
            false_positives=self.false_positives + (detection is not None and not hit),
            iou_sum=self.iou_sum + (overlap if hit else 0.0),
        )


def score_detections(pairs: Iterable[tuple[Box | None, Box | None]]) -> DetectionScore:
    """Score ``(truth, detection)`` pairs, None for no target / no detection."""
    score = DetectionScore()
    for truth, detection in pairs:
        score = score.add(truth, detection)
    return score
