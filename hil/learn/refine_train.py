"""Training the second stage on its windows, and scoring the two stages together.

`train_refiner` fits `hil.learn.refine_net.RefineNet` to a `WindowSet`
(`hil.learn.refine_data`) with Adam and a cosine decay, deterministically from a
seed (torch's deterministic algorithms, its own seeded generator for the order and
the flips). After every epoch it scores the whole detector on the held-out frames
(`two_stage_boxes`, then `hil.detect.scoring`), the rule the detector runs by
(`hil.detect.refine`): each candidate's window gets the second stage's box, scored
by the product of the two stages' scores, and the best box at or above the score
threshold is the detection.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import torch
from numpy.typing import NDArray

from hil.detect.crop import Window
from hil.detect.refine import frame_box
from hil.detect.scoring import DetectionScore, score_detections
from hil.learn.detector_config import RefineConfig
from hil.learn.refine_data import WindowSet
from hil.learn.refine_net import RefineNet, decode_refined, refine_loss
from hil.learn.train_loop import (
    HELD_OUT_FIELDS,
    Box,
    adam_cosine,
    epoch_row,
    held_out_text,
    optimiser_step,
    to_tensor,
)

__all__ = [
    "REFINE_CURVE_FIELDS",
    "refine_outputs",
    "score_two_stage",
    "train_refiner",
    "two_stage_boxes",
]

#: The second stage's learning-curve columns (held-out figures: the whole detector's).
REFINE_CURVE_FIELDS = (
    "epoch",
    "windows_seen",
    "loss",
    "bce",
    "l1",
    "giou",
    *HELD_OUT_FIELDS,
    "wall_s",
)


def refine_outputs(
    net: RefineNet, crops: NDArray[np.uint8], batch: int = 256
) -> NDArray[np.float64]:
    """The exported graph's rows ``score, cx, cy, w, h`` for every window."""
    net.eval()
    out = []
    with torch.no_grad():
        for start in range(0, len(crops), batch):
            out.append(decode_refined(net(to_tensor(crops[start : start + batch]))).numpy())
    if not out:
        return np.zeros((0, 5))
    return np.concatenate(out).astype(np.float64)


def two_stage_boxes(
    windows: WindowSet, rows: NDArray[np.float64], threshold: float, frame_size: tuple[int, int]
) -> list[Box | None]:
    """Per frame, the detector's box (`hil.detect.refine.Refiner.refine`'s rule).

    Each candidate's refined box, clipped to the frame, scores the product of the
    two stages' scores; the best at or above ``threshold`` is the detection.
    """
    w, h = frame_size
    found: list[Box | None] = []
    for frame in range(len(windows.truths)):
        best: tuple[float, Box] | None = None
        for k in windows.candidates_of(frame):
            x, y, side = (int(v) for v in windows.windows[k])
            box = frame_box(Window(x, y, side), rows[k], w, h)
            score = float(windows.scores[k]) * min(1.0, max(0.0, float(rows[k][0])))
            if box is None or score < threshold or (best is not None and score <= best[0]):
                continue
            best = (score, box)
        found.append(None if best is None else best[1])
    return found


def score_two_stage(
    net: RefineNet, windows: WindowSet, threshold: float, frame_size: tuple[int, int]
) -> DetectionScore:
    """The whole detector's score on a set's frames."""
    boxes = two_stage_boxes(windows, refine_outputs(net, windows.crops), threshold, frame_size)
    return score_detections(zip(windows.truths, boxes, strict=True))


def train_refiner(
    train: WindowSet,
    val: WindowSet,
    settings: RefineConfig,
    *,
    seed: int,
    frame_size: tuple[int, int],
    progress: Callable[[str], None] | None = None,
) -> tuple[RefineNet, list[dict[str, float]]]:
    """Train the second stage.

    Args:
        train: Its windows.
        val: Held-out windows (scored as the whole detector after each epoch).
        settings: Epochs, batch, rate and the score threshold (the rest is the
            windows' own).
        seed: Seed of the weights, the order and the flips.
        frame_size: The frames' ``(width, height)`` (boxes are clipped to it).
        progress: Called with a line after each epoch.

    Returns:
        The network (eval mode) and one curve row an epoch.
    """
    say = progress or (lambda line: None)
    start = time.perf_counter()
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    size = train.crops.shape[1]
    net = RefineNet(size)
    n = len(train.crops)
    steps = max(1, n // settings.batch_size)
    opt, sched = adam_cosine(net, settings.learning_rate, steps * settings.epochs)
    labels = torch.from_numpy(train.labels)
    boxes = torch.from_numpy(train.boxes)
    curve: list[dict[str, float]] = []
    for epoch in range(1, settings.epochs + 1):
        net.train()
        order = torch.randperm(n, generator=gen)
        sums = {"loss": 0.0, "bce": 0.0, "l1": 0.0, "giou": 0.0}
        for step in range(steps):
            idx = order[step * settings.batch_size : (step + 1) * settings.batch_size]
            x = to_tensor(train.crops[idx.numpy()])
            y, b = labels[idx], boxes[idx].clone()
            # A mirrored window is a window: x1, x2 swap and mirror in the unit square.
            flip = torch.rand(len(idx), generator=gen) < 0.5
            x[flip] = x[flip].flip(-1)
            b[flip, 0], b[flip, 2] = 1 - boxes[idx][flip, 2], 1 - boxes[idx][flip, 0]
            total, parts = refine_loss(net(x), y, b)
            optimiser_step(opt, sched, total, parts, sums)
        score = score_two_stage(net, val, settings.score_threshold, frame_size)
        seen = float(epoch * min(n, steps * settings.batch_size))
        row = epoch_row(sums, steps, epoch, ("windows_seen", seen), score, start)
        curve.append(row)
        say(f"refine epoch {epoch}/{settings.epochs}: {held_out_text(row)}")
    net.eval()
    return net, curve
