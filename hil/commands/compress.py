"""Prune, fine-tune and quantize a float policy to an int8 file (<= 7 KB).

Fly the float policy over the built-in scenarios to collect observations, prune it
by magnitude with distillation fine-tuning, quantize it to int8 and write the int8
policy file. Exit 0 written, 2 bad input or over the size limit (nothing written).
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from hil.argtypes import in_bound
from hil.commands.options import add_json_argument
from hil.tomltable import SEED

if TYPE_CHECKING:
    from hil.learn.compress_report import CompressReport, StepReport

__all__ = ["add_arguments", "format_report", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil compress``'s options."""
    parser.add_argument("policy", metavar="POLICY", help="a float policy file (.npz)")
    parser.add_argument(
        "-o", "--out", required=True, metavar="SMALL.npz", help="int8 policy file to write"
    )
    parser.add_argument("--config", metavar="FILE", help="TOML with a [compress] table")
    parser.add_argument("--seed", type=in_bound(SEED), help="overrides [compress] seed")
    add_json_argument(parser)
    parser.add_argument("--force", action="store_true", help="overwrite SMALL if it exists")


def run(args: argparse.Namespace) -> int:
    """Run ``hil compress`` (`hil.learn.compress.compress_policy`).

    It flies the float policy over the config's scenarios to collect observations,
    then prunes, fine-tunes and quantizes it and writes a ``kind = int8`` policy file
    (`hil.policy.quantized_file`); it prints the sizes before and after on disk, the
    sparsity and the agreement of each branch with the float policy. Heavy imports
    (numpy, torch) happen here.

    Raises:
        CompressError: The int8 file would exceed the size limit (nothing is written).
        PolicyFileError: POLICY is not a float policy file.
    """
    import dataclasses
    import hashlib
    import shlex
    import sys
    from pathlib import Path

    from hil.jsonout import dumps
    from hil.learn.compress import CompressError, compress_policy, read_teacher
    from hil.learn.compress_config import load_compress_config
    from hil.learn.compress_data import collect_observations
    from hil.learn.trained_file import new_output
    from hil.policy.archive import branches_meta
    from hil.policy.branch_words import IDENTITY, Relabelled
    from hil.policy.network import MlpPolicy
    from hil.policy.protocol import Policy
    from hil.policy.quantized_file import write_quantized_policy

    out = new_output("compress", args.out, ".npz", "policy file", args.force)
    teacher, meanings = read_teacher(args.policy)
    config = load_compress_config(args.config)
    if args.seed is not None:
        config = dataclasses.replace(config, seed=args.seed)
    if config.hidden and len(config.hidden) != len(teacher.hidden_sizes):
        raise CompressError(
            f"hil compress: [compress] hidden = {list(config.hidden)}: {args.policy} has "
            f"{len(teacher.hidden_sizes)} hidden layers, expected that many widths or []"
        )

    def say(line: str) -> None:
        if not args.json:
            print(line, file=sys.stderr, flush=True)

    source = Path(args.policy)
    say(f"collecting observations: {len(config.scenarios)} scenarios x {len(config.seeds)} seeds")
    network: Policy = MlpPolicy(teacher, source.stem)
    if meanings != IDENTITY:
        network = Relabelled(network, meanings)  # it must fly as it was trained
    observations = collect_observations(network, teacher.observation, config, progress=say)
    meta = {
        "name": out.stem,
        "command": "hil " + " ".join(shlex.quote(a) for a in sys.argv[1:]),
        "source": source.name,
        "source_sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
        "seed": config.seed,
    }
    if meanings != IDENTITY:
        meta["branches"] = branches_meta(meanings)
    params, report = compress_policy(
        teacher, config, observations, meta=meta, progress=lambda s: say(_step_line(s))
    )
    if not report.fits:
        last = report.steps[-1]
        raise CompressError(
            f"hil compress: the int8 policy would be {report.bytes} bytes, over the "
            f"{config.target_bytes}-byte limit at sparsity {last.sparsity:.3f} (the last "
            f"step); nothing written: add higher [compress] sparsity steps or smaller hidden"
        )
    write_quantized_policy(out, params, meta)
    out_bytes = out.stat().st_size
    if out_bytes > config.target_bytes:  # the same bytes were measured: cannot happen
        out.unlink()
        raise CompressError(f"hil compress: {out} came out {out_bytes} bytes; removed")
    source_bytes = source.stat().st_size
    if args.json:
        doc = {
            "policy": str(source),
            "out": str(out),
            "float_bytes": source_bytes,
            "int8_bytes": out_bytes,
            **report.to_json(),
        }
        print(dumps("hil-compress", doc))
    else:
        print(format_report(report, str(source), source_bytes, str(out), out_bytes))
    return 0


def _percent(values: tuple[float | None, ...] | list[Any]) -> str:
    from hil.policy.wrappers import BRANCHES

    parts = []
    for name, v in zip(BRANCHES, values, strict=True):
        parts.append(f"{name} {'-' if v is None or v != v else f'{100 * v:.1f}%'}")
    return "  ".join(parts)


def _step_line(step: StepReport) -> str:
    target = "units" if step.target_sparsity is None else f"{step.target_sparsity:.2f}"
    hidden = "x".join(str(h) for h in step.hidden)
    return (
        f"step {target}: sparsity {step.sparsity:.3f}, hidden {hidden}, {step.bytes} bytes, "
        f"landing agreement {_percent(step.agreement_landing)}"
    )


def format_report(
    report: CompressReport, source: str, source_bytes: int, out: str, out_bytes: int | None
) -> str:
    """The summary ``hil compress`` prints.

    Args:
        report: What `compress_policy` returned.
        source: The float policy file.
        source_bytes: Its size on disk.
        out: The int8 policy file.
        out_bytes: Its size on disk (None when not written).

    Returns:
        Lines of text.
    """
    size = report.bytes if out_bytes is None else out_bytes
    lines = [
        f"hil compress: {source} -> {out}",
        f"  float     {source_bytes} bytes on disk, {report.float_weights} weights, "
        f"hidden {'x'.join(map(str, report.float_hidden))}",
        f"  int8      {size} bytes on disk (limit {report.target_bytes}), "
        f"{report.nonzero_weights} weights kept (sparsity {100 * report.sparsity:.1f}%), "
        f"hidden {'x'.join(map(str, report.hidden))}",
        f"  observed  {report.observations['landing']} landing observations, "
        f"{report.observations['uniform']} uniform; agreement on "
        f"{report.validation['landing']} + {report.validation['uniform']} held out",
        f"  agreement landing  {_percent(report.agreement_landing)}",
        f"            uniform  {_percent(report.agreement_uniform)}",
    ]
    all_four = report.all_branches_landing
    if all_four == all_four:
        lines.append(f"            all four branches {100 * all_four:.1f}% (landing)")
    lines.append(f"  steps     {len(report.steps)}, {report.wall_s:.1f} s, seed {report.seed}")
    return "\n".join(lines)
