"""Train hil's CNN helipad detector on the simulator's renders.

Render training images with their exact target boxes (domain-randomised ground,
light, blur, noise, JPEG, pose), train the small CNN detector, and write it as ONNX
with its sidecar and its learning curve (CSV and PNG).
"""

from __future__ import annotations

import argparse
from typing import Any

from hil.argtypes import in_bound
from hil.commands.options import add_json_argument
from hil.tomltable import SEED

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil train-detector``'s options."""
    parser.add_argument(
        "--config", metavar="FILE", help="training config TOML (hil/learn/detector_config.py)"
    )
    parser.add_argument("--seed", type=in_bound(SEED), help="overrides [train] seed")
    parser.add_argument(
        "-o", "--out", required=True, metavar="NAME.onnx", help="ONNX file to write"
    )
    parser.add_argument("--force", action="store_true", help="overwrite NAME.onnx if it exists")
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil train-detector``; heavy imports (torch, onnx) here.

    It renders the training and held-out images (`hil.learn.detector_data`), trains
    the network (`hil.learn.detector_train`) and writes, beside each other:

    * ``NAME.onnx``: the network with its decode, the run's provenance in its
      metadata (``hil_training``: the command, the config, the wall time, the last
      curve row);
    * ``NAME.onnx.toml``: its sidecar, so ``--detector DIR/NAME.onnx`` flies it;
    * ``NAME.csv`` and ``NAME.png``: the learning curve (loss, held-out recall,
      false positives, IoU per epoch);
    * with a ``[refine]`` table in the config, ``NAME.refine.onnx`` (the second
      stage, named in the sidecar) and its curve ``NAME.refine.csv`` and
      ``NAME.refine.png`` (whose held-out figures are the whole detector's).

    Raises:
        UsageError: An output that exists without ``--force`` or is not ``.onnx``.
    """
    import sys
    from dataclasses import replace

    from hil.errors import UsageError
    from hil.jsonout import dumps
    from hil.learn.curve import write_curve
    from hil.learn.detector_config import load_detector_train_config
    from hil.learn.detector_train import CURVE_FIELDS, export_detector, plot_curve, train_detector
    from hil.learn.refine_train import REFINE_CURVE_FIELDS
    from hil.learn.trained_file import command_line, finite, new_output

    out = new_output("train-detector", args.out, ".onnx", "detector file", args.force)
    config = load_detector_train_config(args.config)
    if args.seed is not None:
        config = replace(config, seed=args.seed)
    second = out.with_suffix(".refine.onnx")
    if config.refine is not None and second.exists() and not args.force:
        raise UsageError(
            f"hil train-detector: -o {args.out}: its second stage {second} exists "
            "(use --force to overwrite)"
        )

    def say(line: str) -> None:
        if not args.json:
            print(line, file=sys.stderr, flush=True)

    result = train_detector(config, progress=say)
    written = export_detector(
        result, config, out, command_line("train-detector", args, ("--config", "--seed"))
    )
    csv_path, png_path = out.with_suffix(".csv"), out.with_suffix(".png")
    write_curve(csv_path, result.curve, CURVE_FIELDS)
    plot_curve(png_path, result.curve, f"CNN detector training: {out.stem} (seed {config.seed})")
    first = result.curve[-1]
    last = result.refine_curve[-1] if result.refine_curve else first
    summary: dict[str, Any] = {
        **written,
        "curve_csv": str(csv_path),
        "curve_png": str(png_path),
        "wall_s": round(result.wall_s, 1),
        "render_s": round(result.render_s, 1),
        "held_out": _held_out(last),
    }
    if result.refine_curve:
        refine_csv = out.with_suffix(".refine.csv")
        refine_png = out.with_suffix(".refine.png")
        write_curve(refine_csv, result.refine_curve, REFINE_CURVE_FIELDS)
        plot_curve(
            refine_png,
            result.refine_curve,
            f"Second stage: {out.stem} (seed {config.seed})",
            stage=2,
        )
        summary.update(
            refine_curve_csv=str(refine_csv),
            refine_curve_png=str(refine_png),
            mine_s=round(result.mine_s, 1),
            first_stage_held_out=_held_out(first),
        )
    if args.json:
        print(dumps("hil-train-detector", finite(summary), allow_nan=False))
        return 0
    print(f"detector:   {out} ({out.stat().st_size} bytes), sidecar {written['sidecar']}")
    print(f"curve:      {csv_path}, {png_path}")
    if result.refine_curve:
        print(f"2nd stage:  {written['refine_onnx']}, curve {summary['refine_curve_csv']}")
    cut = f", {result.mine_s:.0f} s cutting windows" if result.refine_curve else ""
    print(f"trained:    {result.wall_s:.0f} s ({result.render_s:.0f} s rendering{cut})")
    print(
        f"held out:   recall {last['val_recall']:.1%}, precision {last['val_precision']:.1%}, "
        f"false positives {last['val_false_positive_rate']:.1%} of frames, "
        f"IoU {last['val_mean_iou']:.2f}"
    )
    return 0


def _held_out(row: dict[str, float]) -> dict[str, float]:
    """The held-out figures of a curve row, as the summary's ``held_out`` gives them."""
    return {
        "recall": row["val_recall"],
        "precision": row["val_precision"],
        "false_positive_rate": row["val_false_positive_rate"],
        "mean_iou": row["val_mean_iou"],
    }
