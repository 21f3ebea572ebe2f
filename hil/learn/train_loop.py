"""What training either stage of the detector shares.

The first stage (`hil.learn.detector_train`) and the second (`hil.learn.refine_train`)
train the same way: Adam with a cosine decay to a twentieth of the rate, one step a
batch whose loss parts are summed over the epoch, and after each epoch a curve row
(the epoch's mean losses, how much was seen, the held-out score of
`hil.detect.scoring`, the wall time) and a progress line. Both read images as
`to_tensor` makes them.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from numpy.typing import NDArray

from hil.detect.scoring import DetectionScore

__all__ = [
    "HELD_OUT_FIELDS",
    "Box",
    "adam_cosine",
    "epoch_row",
    "held_out_columns",
    "held_out_text",
    "optimiser_step",
    "to_tensor",
]

#: A box ``(x1, y1, x2, y2)`` in pixels.
Box = tuple[float, float, float, float]

#: The held-out columns of a curve row (`held_out_columns`).
HELD_OUT_FIELDS = ("val_recall", "val_precision", "val_false_positive_rate", "val_mean_iou")


def to_tensor(images: NDArray[np.uint8]) -> torch.Tensor:
    """``[N, H, W, 3]`` uint8 BGR to ``[N, 3, H, W]`` float 0-1 (the sidecar's scale)."""
    return torch.from_numpy(images).permute(0, 3, 1, 2).float().div_(255.0)


def held_out_columns(score: DetectionScore) -> dict[str, float]:
    """A curve row's held-out columns (``val_recall``, ...) from a score."""
    return {
        "val_recall": score.recall,
        "val_precision": score.precision,
        "val_false_positive_rate": score.false_positive_rate,
        "val_mean_iou": score.mean_iou,
    }


def held_out_text(row: dict[str, float]) -> str:
    """A curve row as the progress line says it."""
    return (
        f"loss {row['loss']:.3f}, held-out recall {row['val_recall']:.1%}, false positives "
        f"{row['val_false_positive_rate']:.1%} of frames, IoU {row['val_mean_iou']:.2f} "
        f"({row['wall_s']:.0f} s)"
    )


def adam_cosine(
    net: torch.nn.Module, learning_rate: float, total_steps: int
) -> tuple[torch.optim.Adam, torch.optim.lr_scheduler.CosineAnnealingLR]:
    """Adam at ``learning_rate``, decayed along a cosine to a twentieth of it."""
    opt = torch.optim.Adam(net.parameters(), lr=learning_rate)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(
        opt, T_max=total_steps, eta_min=learning_rate / 20
    )
    return opt, sched


def optimiser_step(
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LRScheduler,
    total: torch.Tensor,
    parts: dict[str, float],
    sums: dict[str, float],
) -> None:
    """One step on a batch's loss; its value and its parts are added to ``sums``."""
    opt.zero_grad()
    total.backward()  # type: ignore[no-untyped-call]
    opt.step()
    sched.step()
    sums["loss"] += float(total.detach())
    for key, value in parts.items():
        sums[key] += value


def epoch_row(
    sums: dict[str, float],
    steps: int,
    epoch: int,
    seen: tuple[str, float],
    score: DetectionScore,
    start: float,
) -> dict[str, float]:
    """An epoch's curve row: mean losses, epoch, what was seen, held-out score, wall time.

    Args:
        sums: The epoch's summed losses, by name.
        steps: How many steps were summed.
        epoch: The epoch, from 1.
        seen: The column of what was seen (``images_seen``, ...) and its value.
        score: The held-out score after the epoch.
        start: When the run began (`time.perf_counter`).
    """
    row = {key: value / steps for key, value in sums.items()}
    row.update({"epoch": float(epoch), seen[0]: seen[1]}, **held_out_columns(score))
    row["wall_s"] = time.perf_counter() - start
    return row
