"""Train the paper's network with PPO in the render-free simulator.

Train a policy (stable-baselines3 PPO) and write it as a float policy file, with its
learning curve as CSV and PNG beside it.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil.argtypes import in_bound
from hil.commands.options import add_json_argument, add_quiet_argument
from hil.tomltable import SEED

__all__ = ["add_arguments", "run"]


def _steps(text: str) -> int:
    """``--steps``: the config's ``[train] total_steps`` range."""
    from hil.learn.config import TRAIN_BOUNDS  # at parse time: the config pulls in the env

    steps: int = in_bound(TRAIN_BOUNDS["[train] total_steps"])(text)
    return steps


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil train``'s options."""
    parser.add_argument(
        "--config", metavar="FILE", help="training config TOML (hil/learn/config.py)"
    )
    parser.add_argument("--seed", type=in_bound(SEED), help="overrides [train] seed")
    parser.add_argument("--steps", type=_steps, help="overrides [train] total_steps")
    parser.add_argument(
        "-o", "--out", required=True, metavar="POLICY.npz", help="policy file to write"
    )
    parser.add_argument("--csv", metavar="PATH", help="learning curve CSV (default POLICY.csv)")
    parser.add_argument("--plot", metavar="PATH", help="learning curve PNG (default POLICY.png)")
    add_quiet_argument(parser, "--no-progress")
    parser.add_argument("--no-eval", action="store_true", help="skip the final render-free check")
    parser.add_argument("--force", action="store_true", help="overwrite POLICY if it exists")
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil train`` (`hil.learn.train.train`); heavy imports (torch, sb3) here."""
    from dataclasses import replace

    from hil.jsonout import dumps
    from hil.learn.config import load_train_config
    from hil.learn.curve import write_curve
    from hil.learn.train import (
        CURVE_FIELDS,
        evaluate_params,
        plot_curve,
        provenance,
        train,
        trained_steps,
    )
    from hil.learn.trained_file import command_line, finite, new_output
    from hil.policy.policyfile import write_float_policy
    from hil.progress import progress

    config = load_train_config(args.config)
    out = new_output("train", args.out, ".npz", "policy file", args.force)
    if args.seed is not None:
        config = replace(config, seed=args.seed)
    if args.steps is not None:
        config = replace(config, total_steps=args.steps)
    csv_path = Path(args.csv) if args.csv else out.with_suffix(".csv")
    png_path = Path(args.plot) if args.plot else out.with_suffix(".png")

    total = trained_steps(config)  # whole rollouts: the bar's total is what PPO will run
    with progress("training", total=total, unit="steps", quiet=args.quiet) as bar:
        result = train(config, on_steps=bar.update if bar.enabled else None)
    command = command_line("train", args, ("--config", "--seed", "--steps"))
    meta = {"name": out.stem, **provenance(config, result, command)}
    check: dict[str, float] = {}
    if not args.no_eval:
        check = evaluate_params(result.params, config)
        meta["render_free_check"] = check
    write_float_policy(out, result.params, finite(meta))
    write_curve(csv_path, result.curve, CURVE_FIELDS)
    plot_curve(png_path, result.curve, f"PPO training: {out.stem} (seed {config.seed})")
    summary: dict[str, Any] = {
        "policy": str(out),
        "curve_csv": str(csv_path),
        "curve_png": str(png_path),
        "timesteps": result.timesteps,
        "episodes": result.episodes,
        "wall_s": round(result.wall_s, 1),
        "final": result.curve[-1] if result.curve else {},
        "render_free_check": check,
    }
    if args.json:
        print(dumps("hil-train", finite(summary), allow_nan=False))
        return 0
    print(f"policy:     {out} ({out.stat().st_size} bytes)")
    print(f"curve:      {csv_path}, {png_path}")
    print(
        f"trained:    {result.timesteps} steps, {result.episodes} episodes, {result.wall_s:.1f} s"
    )
    if result.curve:
        last = result.curve[-1]
        print(
            f"last 100:   return {last['mean_return']:.2f}, "
            f"entered the target {last['entered_rate']:.1%}, "
            f"handover offset {last['handover_offset_m'] * 100:.1f} cm"
        )
    if check:
        print(
            f"check:      {check['success_rate']:.1%} inside target, "
            f"mean deviation {check['mean_deviation_m'] * 100:.1f} cm "
            f"({int(check['episodes'])} render-free landings, greedy)"
        )
    return 0
