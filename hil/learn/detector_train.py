"""``hil train-detector``'s work: render the images, train the CNN, export it.

Deterministic on the CPU from the config's seed (and its thread count): the images
do not depend on how many processes render them, torch runs with deterministic
algorithms, and its own seeded generator shuffles and flips.

The images are `hil.learn.detector_data`'s (training: stream 0 of the seed; held
out: stream 1). The held-out images are scored after every epoch with the rule of
`hil.detect.scoring` at the export's score threshold: the curve's recall, precision,
false-positive rate and IoU are what the first stage alone would give on them.

With a ``[refine]`` table, the trained first stage is exported to a scratch folder
and run, as the detector runs it, over full frames of streams 2 (training) and 3
(held out); the windows round its candidates (`hil.learn.refine_data`) train the
second stage (`hil.learn.refine_train`), whose curve scores the whole two-stage
detector on stream 3's frames.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from hil.core.camera import MAVIC_AIR_LIVE
from hil.detect.onnx_sidecar import sidecar_path
from hil.detect.scoring import score_detections
from hil.learn.curve import Series
from hil.learn.curve import plot_curve as curve_png
from hil.learn.detector_config import DetectorTrainConfig, detector_config_to_dict
from hil.learn.detector_data import INPUT_INTERPOLATION, INPUT_SIZE, render_images
from hil.learn.detector_net import STRIDE, HelipadNet, decode, export_onnx, loss, targets
from hil.learn.refine_data import mine_windows
from hil.learn.refine_net import RefineNet
from hil.learn.refine_train import train_refiner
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
    "CURVE_FIELDS",
    "DetectorTrainResult",
    "best_boxes",
    "export_detector",
    "plot_curve",
    "provenance",
    "sidecar_text",
    "train_detector",
]

#: The learning curve's columns.
CURVE_FIELDS = (
    "epoch",
    "images_seen",
    "loss",
    "focal",
    "offset",
    "size",
    "giou",
    *HELD_OUT_FIELDS,
    "wall_s",
)


def best_boxes(
    net: HelipadNet, images: NDArray[np.uint8], threshold: float, batch: int = 64
) -> list[tuple[Box, float] | None]:
    """The best-scoring box of each image, or None below the threshold.

    The same choice as the ONNX detector's (its best box after NMS is the best box).
    """
    net.eval()
    out: list[tuple[Box, float] | None] = []
    with torch.no_grad():
        for start in range(0, len(images), batch):
            rows = decode(net(to_tensor(images[start : start + batch])))
            best = rows[:, :, 4].argmax(dim=1)
            for r, k in zip(rows, best, strict=True):
                cx, cy, w, h, obj, _ = (float(v) for v in r[k])
                if obj < threshold:
                    out.append(None)
                else:
                    out.append(((cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2), obj))
    return out


@dataclass(frozen=True, slots=True)
class DetectorTrainResult:
    """What training gives.

    Attributes:
        net: The trained network (eval mode).
        curve: One row of `CURVE_FIELDS` per epoch.
        wall_s: Wall time of the whole run, rendering included.
        render_s: Wall time of rendering the first stage's images.
        refiner: The trained second stage (eval mode), or None.
        refine_curve: Its rows (`hil.learn.refine_train.REFINE_CURVE_FIELDS`).
        mine_s: Wall time of cutting the second stage's windows.
    """

    net: HelipadNet
    curve: list[dict[str, float]]
    wall_s: float
    render_s: float
    refiner: RefineNet | None = None
    refine_curve: list[dict[str, float]] = field(default_factory=list)
    mine_s: float = 0.0


def train_detector(
    config: DetectorTrainConfig, progress: Callable[[str], None] | None = None
) -> DetectorTrainResult:
    """Render the images and train the network.

    Args:
        config: The run's settings.
        progress: Called with a line after rendering and each epoch.

    Returns:
        The trained network and its curve.
    """
    start = time.perf_counter()
    say = progress or (lambda line: None)
    train_set = render_images(config.seed, 0, config.images, config.workers, config.data)
    val_set = render_images(config.seed, 1, config.val_images, config.workers, config.data)
    render_s = time.perf_counter() - start
    say(f"rendered {config.images} + {config.val_images} images in {render_s:.0f} s")

    torch.set_num_threads(config.threads)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(config.seed)
    gen = torch.Generator().manual_seed(config.seed)
    net = HelipadNet(config.network.widths, config.network.head)
    steps_per_epoch = max(1, config.images // config.batch_size)
    total = steps_per_epoch * config.epochs
    opt, sched = adam_cosine(net, config.learning_rate, total)
    iw, ih = INPUT_SIZE
    grid = (ih // STRIDE, iw // STRIDE)
    curve: list[dict[str, float]] = []
    seen = 0
    for epoch in range(1, config.epochs + 1):
        net.train()
        order = torch.randperm(config.images, generator=gen)
        sums = {"loss": 0.0, "focal": 0.0, "offset": 0.0, "size": 0.0, "giou": 0.0}
        for step in range(steps_per_epoch):
            idx = order[step * config.batch_size : (step + 1) * config.batch_size].tolist()
            flips = torch.rand(len(idx), generator=gen) < 0.5
            batch = to_tensor(train_set.images[idx])
            boxes: list[Box | None] = []
            for k, i in enumerate(idx):
                box = train_set.boxes[i]
                if flips[k]:
                    batch[k] = batch[k].flip(-1)
                    if box is not None:
                        box = (iw - box[2], box[1], iw - box[0], box[3])
                boxes.append(box)
            maps = net(batch)
            total_loss, parts = loss(maps, targets(boxes, grid))
            optimiser_step(opt, sched, total_loss, parts, sums)
            seen += len(idx)
        found = best_boxes(net, val_set.images, config.score_threshold)
        score = score_detections(
            (truth, None if f is None else f[0])
            for truth, f in zip(val_set.boxes, found, strict=True)
        )
        row = epoch_row(sums, steps_per_epoch, epoch, ("images_seen", float(seen)), score, start)
        curve.append(row)
        say(f"epoch {epoch}/{config.epochs}: {held_out_text(row)}")
    net.eval()
    if config.refine is None:
        return DetectorTrainResult(net, curve, time.perf_counter() - start, render_s)
    refiner, refine_curve, mine_s = _train_second_stage(net, config, say)
    return DetectorTrainResult(
        net, curve, time.perf_counter() - start, render_s, refiner, refine_curve, mine_s
    )


def _train_second_stage(
    net: HelipadNet, config: DetectorTrainConfig, say: Callable[[str], None]
) -> tuple[RefineNet, list[dict[str, float]], float]:
    """Cut windows round the trained first stage's candidates; train the second stage."""
    refine = config.refine
    assert refine is not None  # the caller's check
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hil-first-stage-") as scratch:
        # The first stage as the detector runs it: its ONNX graph and sidecar.
        first = Path(scratch) / "first.onnx"
        export_onnx(net, first, INPUT_SIZE)
        sidecar_path(first).write_text(sidecar_text(config), encoding="utf-8")
        args = (config.workers, config.data, refine.window)
        train = mine_windows(str(first), config.seed, 2, refine.frames, *args)
        val = mine_windows(str(first), config.seed, 3, refine.val_frames, *args)
    mine_s = time.perf_counter() - start
    say(
        f"cut {len(train.crops)} + {len(val.crops)} windows from {refine.frames} + "
        f"{refine.val_frames} frames in {mine_s:.0f} s"
    )
    frame_size = (MAVIC_AIR_LIVE.width, MAVIC_AIR_LIVE.height)
    refiner, curve = train_refiner(
        train, val, refine, seed=config.seed, frame_size=frame_size, progress=say
    )
    return refiner, curve, mine_s


def plot_curve(
    path: str | os.PathLike[str],
    curve: list[dict[str, float]],
    title: str,
    *,
    stage: int = 1,
) -> None:
    """Plot a stage's training loss and the held-out recall and false-positive rate.

    Args:
        path: The PNG to write.
        curve: The stage's rows.
        title: The plot's title.
        stage: 1, the first stage (against images seen); 2, the second (against
            windows seen; its held-out figures are both stages').
    """
    first = stage == 1
    x = ("images_seen", "training images") if first else ("windows_seen", "second-stage windows")
    curve_png(
        path,
        curve,
        title=title,
        x=(x[0], 1e3, f"{x[1]} seen (thousands)"),
        left=(Series("loss", "training loss", "tab:blue", "o-"), "training loss (epoch mean)"),
        right=(
            [
                Series(
                    "val_recall", "recall" if first else "recall (both stages)", "tab:green", "s-"
                ),
                Series("val_false_positive_rate", "false positives / frame", "tab:red", "^-"),
            ],
            "held-out images" if first else "held-out frames",
        ),
    )


def provenance(
    config: DetectorTrainConfig, result: DetectorTrainResult, command: str
) -> dict[str, Any]:
    """What the ONNX metadata records of the run that made the model."""
    return {
        "command": command,
        "config": detector_config_to_dict(config),
        "wall_s": round(result.wall_s, 1),
        "render_s": round(result.render_s, 1),
        "final": result.curve[-1] if result.curve else {},
        "refine_final": result.refine_curve[-1] if result.refine_curve else {},
        "mine_s": round(result.mine_s, 1),
    }


def sidecar_text(config: DetectorTrainConfig, refine_model: str | None = None) -> str:
    """The sidecar of an exported network (`hil.detect.onnx_sidecar`'s format).

    Args:
        config: The run's settings.
        refine_model: The second stage's file name, beside the sidecar; None for
            none (then the sidecar has no ``[refine]`` table).
    """
    iw, ih = INPUT_SIZE
    text = (
        "# Sidecar of a detector made by hil train-detector: how hil feeds it and reads it.\n"
        "[input]\n"
        f"width = {iw}\n"
        f"height = {ih}\n"
        'layout = "nchw"\n'
        'channels = "bgr"            # trained on OpenCV\'s frames as they come\n'
        "scale = 0.00392156862745098 # 1/255\n"
        "mean = [0.0, 0.0, 0.0]\n"
        "std = [1.0, 1.0, 1.0]\n"
        'resize = "stretch"          # the whole 16:9 frame, as it was trained\n'
        f'interpolation = "{INPUT_INTERPOLATION}"   # 2x2 averages, then bilinear\n'
        "\n"
        "[output]\n"
        'layout = "yolov5"           # rows cx, cy, w, h, objectness, p_helipad\n'
        'name = "output0"\n'
        "class_index = 0\n"
        f"score_threshold = {config.score_threshold!r}\n"
        "iou_threshold = 0.45\n"
    )
    refine = config.refine
    if refine is None or refine_model is None:
        return text
    window = refine.window
    return text + (
        "\n"
        "[refine]                    # the second stage, on full-resolution windows\n"
        f"model = {json.dumps(refine_model)}\n"  # a TOML basic string
        f"size = {window.size}\n"
        f"context = {window.context!r}\n"
        f"min_side = {window.min_side}\n"
        f"candidates = {window.candidates}\n"
        f"score_threshold = {refine.score_threshold!r}  # of both stages' scores multiplied\n"
    )


def export_detector(
    result: DetectorTrainResult,
    config: DetectorTrainConfig,
    out: str | os.PathLike[str],
    command: str,
) -> dict[str, str]:
    """Write the ONNX file, its sidecar, and the run's provenance in the ONNX metadata.

    With a second stage, its graph is written too, as ``NAME.refine.onnx`` beside
    the first (the sidecar's ``[refine] model``).

    Returns:
        The paths written, by what they are.
    """
    import onnx

    from hil.learn.refine_net import export_refiner

    path = Path(out)
    export_onnx(result.net, path, INPUT_SIZE)
    written = {"onnx": str(path)}
    refine_model = None
    if result.refiner is not None:
        refine_path = path.with_suffix(".refine.onnx")
        export_refiner(result.refiner, refine_path)
        refine_model = refine_path.name
        written["refine_onnx"] = str(refine_path)
    model = onnx.load(str(path))
    meta = model.metadata_props.add()
    meta.key = "hil_training"
    meta.value = json.dumps(provenance(config, result, command), sort_keys=True)
    onnx.save(model, str(path))
    sidecar = sidecar_path(path)
    sidecar.write_text(sidecar_text(config, refine_model), encoding="utf-8")
    return written | {"sidecar": str(sidecar)}
