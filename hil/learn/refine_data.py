"""Windows for the second stage to learn from, cut round what the first stage proposes.

The second stage (`hil.detect.refine`) sees the full-resolution window
(`hil.detect.crop`) round each of the first stage's best few candidates. It is
taught on exactly those: full camera frames of `hil.learn.detector_data` (their own
seed stream) go through the trained first stage as the detector runs it (the exported
ONNX file and its sidecar, `hil.detect.onnx_detector`), and the windows round its
candidates are kept with what the truth says of them. Beside those, each frame with
the target gives windows round its true box shifted and scaled at random (the
first stage's errors, so the box is learnt from every side), and each frame one
window anywhere (the ground the first stage never proposes).

A window is **positive** (`is_positive`) when the true box's centre lies in its
middle half and the box's longer side is a twentieth to one and a half of the
window's: the candidate is on the target and the window shows enough of it to place
the box. The box is learnt in the window's unit square (`hil.detect.crop.Window`).

`WindowSet` holds the windows and, per frame, its true box and which windows were
the first stage's candidates (best first), so the whole two-stage detection can be
scored per frame (`hil.detect.scoring`) without rendering again. Chunks of
`hil.learn.detector_data.CHUNK` frames each have their own generator, so how many
processes make a set changes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.detect.crop import Window, WindowSettings, crop, window_of
from hil.learn.detector_data import (
    CHUNK,
    DataConfig,
    chunk_ground,
    draw_spec,
    render_spec,
    run_chunks,
)

__all__ = [
    "KIND_CANDIDATE",
    "KIND_JITTER",
    "KIND_RANDOM",
    "WindowSet",
    "is_positive",
    "mine_windows",
]

Box = tuple[float, float, float, float]

#: What a window was cut round: a first-stage candidate, a shifted true box, anywhere.
KIND_CANDIDATE, KIND_JITTER, KIND_RANDOM = 0, 1, 2
#: Shifted true boxes per frame with the target.
_JITTERS = 2
#: Their centre's shift (of the box's longer side) and log-scale spread.
_SHIFT, _LOG_SCALE = 0.2, 0.3


def is_positive(window: Window, truth: Box | None) -> bool:
    """Whether a window is on the target (the second stage's label)."""
    if truth is None:
        return False
    x0, y0, x1, y1 = window.to_unit(truth)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    longer = max(x1 - x0, y1 - y0)
    return 0.25 <= cx <= 0.75 and 0.25 <= cy <= 0.75 and 0.05 <= longer <= 1.5


@dataclass(frozen=True, slots=True)
class WindowSet:
    """Windows, their labels, and the frames they were cut from.

    Attributes:
        crops: ``[M, size, size, 3]`` BGR uint8.
        windows: ``[M, 3]`` int: each window's x, y and side, frame pixels.
        boxes: ``[M, 4]`` the true box in the window's unit square (0 where none).
        labels: ``[M]`` 1 positive, 0 not.
        kinds: ``[M]`` `KIND_CANDIDATE`, `KIND_JITTER` or `KIND_RANDOM`.
        scores: ``[M]`` the first stage's score of a candidate (0 for the others).
        frame_of: ``[M]`` the frame each window was cut from.
        truths: Per frame, the true box in frame pixels, or None.
    """

    crops: NDArray[np.uint8]
    windows: NDArray[np.int64]
    boxes: NDArray[np.float32]
    labels: NDArray[np.float32]
    kinds: NDArray[np.int64]
    scores: NDArray[np.float32]
    frame_of: NDArray[np.int64]
    truths: list[Box | None]

    def candidates_of(self, frame: int) -> NDArray[np.intp]:
        """The indices of a frame's candidate windows, best first."""
        return np.flatnonzero((self.frame_of == frame) & (self.kinds == KIND_CANDIDATE))


#: The first stage of this process: set by `_load_first_stage`, once a process (a
#: pool worker, or the caller for one), and cleared after.
_FIRST: list[Any] = []


def _load_first_stage(path: str) -> None:
    from hil.detect.onnx_detector import load_onnx_detector

    _FIRST[:] = [load_onnx_detector(path, "cpu")]


def _jittered(rng: np.random.Generator, box: Box) -> Box:
    cx, cy = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    w, h = box[2] - box[0], box[3] - box[1]
    longer = max(w, h)
    cx += float(rng.normal(0.0, _SHIFT)) * longer
    cy += float(rng.normal(0.0, _SHIFT)) * longer
    scale = math.exp(float(rng.normal(0.0, _LOG_SCALE)))
    return (cx - w * scale / 2, cy - h * scale / 2, cx + w * scale / 2, cy + h * scale / 2)


def _random_box(rng: np.random.Generator, width: int, height: int) -> Box:
    side = math.exp(float(rng.uniform(math.log(4.0), math.log(0.5 * height))))
    cx, cy = float(rng.uniform(0, width)), float(rng.uniform(0, height))
    return (cx - side / 2, cy - side / 2, cx + side / 2, cy + side / 2)


_Part = tuple[
    list[NDArray[np.uint8]],
    list[tuple[int, int, int]],
    list[Box],
    list[int],
    list[int],
    list[float],
    list[int],
    list[Box | None],
]


def _mine_chunk(task: tuple[int, int, int, int, int, DataConfig, WindowSettings]) -> _Part:
    seed, stream, chunk, first_frame, count, data, settings = task
    (detector,) = _FIRST
    rng = np.random.default_rng([seed, stream, chunk])
    ground = chunk_ground(rng, data, stream)
    part: _Part = ([], [], [], [], [], [], [], [])
    crops, wins, boxes, labels, kinds, scores, frames, truths = part
    for i in range(count):
        frame, truth = render_spec(draw_spec(rng, data, ground))
        height, width = frame.shape[:2]
        truths.append(truth)
        cuts: list[tuple[Box, int, float]] = [
            ((d.xmin, d.ymin, d.xmax, d.ymax), KIND_CANDIDATE, d.confidence)
            for d in detector.first_stage(frame)[: settings.candidates]
        ]
        if truth is not None:
            cuts += [(_jittered(rng, truth), KIND_JITTER, 0.0) for _ in range(_JITTERS)]
        cuts.append((_random_box(rng, width, height), KIND_RANDOM, 0.0))
        for box, kind, score in cuts:
            window = window_of(box, settings.context, settings.min_side)
            crops.append(crop(frame, window, settings.size))
            wins.append((window.x, window.y, window.side))
            boxes.append(window.to_unit(truth) if truth is not None else (0.0, 0.0, 0.0, 0.0))
            labels.append(int(is_positive(window, truth)))
            kinds.append(kind)
            scores.append(score)
            frames.append(first_frame + i)
    return part


def mine_windows(
    first_stage: str,
    seed: int,
    stream: int,
    count: int,
    workers: int,
    data: DataConfig,
    settings: WindowSettings,
    chunk: int = CHUNK,
) -> WindowSet:
    """Render ``count`` frames of one seed stream and cut their windows.

    Args:
        first_stage: The first stage's ONNX file (its sidecar beside it); its
            ``[output] score_threshold`` is the least score of a candidate.
        seed: The set's seed.
        stream: Which stream of it (the first stage's own are 0 and 1).
        count: Frames.
        workers: Processes (the windows do not depend on it).
        data: What the frames are drawn from.
        settings: How windows are cut.
        chunk: Frames a task makes; the frames depend on it (each chunk has its
            generator).

    Returns:
        The windows of every frame, in frame order.
    """
    tasks = [
        (seed, stream, c, c * chunk, min(chunk, count - c * chunk), data, settings)
        for c in range(math.ceil(count / chunk))
    ]
    try:
        parts = run_chunks(_mine_chunk, tasks, workers, _load_first_stage, (first_stage,))
    finally:
        _FIRST.clear()  # this process's copy, when it ran the chunks itself
    size = settings.size

    def column(k: int, dtype: Any) -> NDArray[Any]:
        return np.asarray([v for p in parts for v in p[k]], dtype)

    crops = [c for p in parts for c in p[0]]
    return WindowSet(
        crops=np.stack(crops) if crops else np.zeros((0, size, size, 3), np.uint8),
        windows=column(1, np.int64).reshape(-1, 3),
        boxes=column(2, np.float32).reshape(-1, 4),
        labels=column(3, np.float32),
        kinds=column(4, np.int64),
        scores=column(5, np.float32),
        frame_of=column(6, np.int64),
        truths=[t for p in parts for t in p[7]],
    )
