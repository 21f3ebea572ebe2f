"""Detectors side by side on held-out renders: accuracy by altitude and condition, and speed.

Usage: ``python tools/bench_detect.py [--per-condition N] [--detectors hsv,cnn,fused] [--seed S]
[--first-stage T]``.

Every frame is a full 1280x720 camera frame of the simulator (`hil.learn.detector_data`,
the generator the CNN was trained from) at a seed and ground-texture seeds that
training never used (training: seed 0, texture seeds 0-19, held out 1000-1019; here
``--seed`` and texture seed 5000), in five conditions of ``--per-condition`` frames each:

* ``plain``: no scene objects, brightness 0.8-1.2, no JPEG;
* ``distractor``: as plain, with one to three red distractors (car, tarp, tinted
  patch) and shadows round the platform;
* ``dusk/glare``: brightness 0.5-0.65 with a low sun's warm cast, or 1.35-1.5;
* ``jpeg``: JPEG quality 10-30;
* ``red-ground``: the red-clay ground.

About a tenth of the frames have no target in view. Rows by view split the frames
into those with the whole target, those whose target is cut by the frame's edge
(the true box, clipped to the frame, touches it: some are slivers of a few pixels)
and those without it (where every detection is a false positive). Each detector sees the same
frames; scoring is `hil.detect.scoring` (a hit overlaps the true box by IoU >= 0.5;
every other detection is a false positive). Printed per detector: recall, precision,
mean IoU of the hits and false positives per frame, by altitude band and by
condition, then the median (p50), p95 and p99 time of ``detect`` (resize, decode and any second
stage included) on one core (OpenCV and onnxruntime both held to one thread), and the machine's
reference figure. With ``--first-stage T``, every detector with a second stage
(docs/detectors.md, ``[refine]``) is also scored as its first stage alone: its best
first-stage box where it scores ``T`` or more, as ``NAME/first``.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchref import reference_figure

from hil.detect import Detection, Detector, load_detector
from hil.detect.onnx_detector import OnnxDetector
from hil.detect.scoring import DetectionScore
from hil.learn.detector_data import (
    ALTITUDE_BANDS_M,
    DataConfig,
    ImageSpec,
    draw_spec,
    render_spec,
)
from hil.sim.scene_objects import Distractor, random_objects

CONDITIONS = ("plain", "distractor", "dusk/glare", "jpeg", "red-ground")
#: Training drew its grounds from texture seeds 0-19 (held out: 1000-1019); these are new.
TEXTURE_SEED = 5000
_BASE = DataConfig(
    grounds=("asphalt", "grass", "sand"), texture_seed=TEXTURE_SEED, object_share=0.0
)

Box = tuple[float, float, float, float]


def condition_spec(rng: np.random.Generator, condition: str) -> ImageSpec:
    """A held-out frame's spec in one condition."""
    spec = draw_spec(rng, _BASE)
    plain = dataclasses.replace(
        spec,
        brightness=float(rng.uniform(0.8, 1.2)),
        warm_cast=0.0,
        jpeg_quality=0,
        objects=(),
    )
    if condition == "plain":
        return plain
    if condition == "distractor":
        reach = max(3.0, min(12.0, 0.5 * spec.altitude_m))
        while True:
            objects = random_objects(rng, spec.platform.x, spec.platform.y, reach_m=reach)
            if any(isinstance(o, Distractor) for o in objects):
                return dataclasses.replace(plain, objects=objects)
    if condition == "dusk/glare":
        if rng.random() < 0.5:
            return dataclasses.replace(
                plain,
                brightness=float(rng.uniform(0.5, 0.65)),
                warm_cast=float(rng.uniform(0.5, 1)),
            )
        return dataclasses.replace(plain, brightness=float(rng.uniform(1.35, 1.5)))
    if condition == "jpeg":
        return dataclasses.replace(plain, jpeg_quality=int(rng.integers(10, 31)))
    if condition == "red-ground":
        return dataclasses.replace(plain, ground="red-clay")
    raise ValueError(condition)


def band_of(altitude: float) -> str:
    for lo, hi in ALTITUDE_BANDS_M:
        if altitude < hi or hi == ALTITUDE_BANDS_M[-1][1]:
            return f"{lo:g}-{hi:g} m"
    raise AssertionError


#: How much of the target a frame shows (`view_of`), in the order they are printed.
VIEWS = ("whole target", "cut by edge", "no target")


def view_of(truth: Box | None, width: int, height: int) -> str:
    """Whether a frame shows the whole target, a part cut by the frame's edge, or none."""
    if truth is None:
        return "no target"
    # The true box is clipped to the frame: a box on the edge is a cut target.
    cut = truth[0] <= 0.5 or truth[1] <= 0.5 or truth[2] >= width - 0.5 or truth[3] >= height - 0.5
    return "cut by edge" if cut else "whole target"


def _row(label: str, s: DetectionScore) -> str:
    def pct(x: float) -> str:
        return "   -  " if x != x else f"{x:6.1%}"

    iou = "  -  " if s.mean_iou != s.mean_iou else f"{s.mean_iou:.3f}"
    return (
        f"  {label:<12} {s.frames:>5} {s.with_target:>5}  {pct(s.recall)}  {pct(s.precision)}"
        f"  {iou}  {pct(s.false_positive_rate)}"
    )


class FirstStage:
    """A two-stage detector's first stage alone, as one detector."""

    def __init__(self, detector: OnnxDetector, threshold: float) -> None:
        self._detector = detector
        self._threshold = threshold

    def detect(self, frame: np.ndarray) -> Detection:
        """The best first-stage box, or not found below the threshold."""
        found = self._detector.first_stage(frame)
        if found and found[0].confidence >= self._threshold:
            return found[0]
        return Detection.not_found()


def score_detectors(
    detectors: dict[str, Detector], per_condition: int, seed: int
) -> tuple[dict[str, dict[str, DetectionScore]], dict[str, list[float]]]:
    """Score each detector on the same held-out frames; its scores by group and its times (s).

    Args:
        detectors: By name, each detector to score.
        per_condition: Frames per condition.
        seed: The held-out frames' seed.

    Returns:
        Per detector, its score per group (altitude band, condition, view, ``all``)
        and the time of each ``detect`` call.
    """
    names = list(detectors)
    scores: dict[str, dict[str, DetectionScore]] = {n: defaultdict(DetectionScore) for n in names}
    times: dict[str, list[float]] = {n: [] for n in names}
    for ci, condition in enumerate(CONDITIONS):
        rng = np.random.default_rng([seed, ci])
        for _ in range(per_condition):
            spec = condition_spec(rng, condition)
            frame, truth = render_spec(spec)
            band = band_of(spec.altitude_m)
            view = view_of(truth, frame.shape[1], frame.shape[0])
            for name, detector in detectors.items():
                t0 = time.perf_counter()
                d = detector.detect(frame)
                times[name].append(time.perf_counter() - t0)
                box: Box | None = (d.xmin, d.ymin, d.xmax, d.ymax) if d.found else None
                for key in (band, condition, view, "all"):
                    scores[name][key] = scores[name][key].add(truth, box)
    return scores, times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--per-condition", type=int, default=300, help="frames per condition")
    parser.add_argument(
        "--detectors", default="hsv,cnn,fused", help="comma-separated detector specs"
    )
    parser.add_argument("--seed", type=int, default=1000, help="the held-out frames' seed")
    parser.add_argument(
        "--first-stage",
        type=float,
        metavar="T",
        help="also score two-stage detectors' first stage alone, at score T",
    )
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one core, as onnxruntime's session is
    names = [n.strip() for n in args.detectors.split(",") if n.strip()]
    detectors: dict[str, Detector] = {name: load_detector(name, "cpu") for name in names}
    if args.first_stage is not None:
        for name in list(names):
            found = detectors[name]
            if isinstance(found, OnnxDetector) and found.refiner is not None:
                names.append(f"{name}/first")
                detectors[f"{name}/first"] = FirstStage(found, args.first_stage)

    started = time.perf_counter()
    scores, times = score_detectors(detectors, args.per_condition, args.seed)
    wall = time.perf_counter() - started
    total = args.per_condition * len(CONDITIONS)
    print(
        f"{total} held-out frames (seed {args.seed}, texture seed {TEXTURE_SEED}), "
        f"{args.per_condition} per condition, {wall:.0f} s"
    )
    for name in names:
        print(f"\n{name}:  group        frames target  recall  precis   IoU   FP/frame")
        table = scores[name]
        for lo, hi in ALTITUDE_BANDS_M:
            key = f"{lo:g}-{hi:g} m"
            print(_row(key, table[key]))
        for condition in CONDITIONS:
            print(_row(condition, table[condition]))
        for view in VIEWS:
            print(_row(view, table[view]))
        print(_row("all", table["all"]))
    print()
    for name in names:
        ms = sorted(t * 1e3 for t in times[name])
        p95, p99 = (ms[min(len(ms) - 1, round(q * (len(ms) - 1)))] for q in (0.95, 0.99))
        print(
            f"detect time {name}: p50 {statistics.median(ms):.2f} ms, p95 {p95:.2f} ms, "
            f"p99 {p99:.2f} ms (one core, {len(ms)} frames)"
        )
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
