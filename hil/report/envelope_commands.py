"""The ``hil envelope`` subcommand: a grid of two scenario numbers x seeds, as heatmaps.

Exit codes (docs/architecture.md §10): 0 the envelope ran (and, with ``--baseline``,
no cell got worse); 1 a run raised, or a cell got worse than the baseline's; 2 bad
input (the envelope file, a grid key or value, a baseline of another format),
before any run starts. A cell where the controller misses is what an envelope is
for, not a failure. ``hil regress --baseline A.json B.json`` on two envelope files
is in `hil.report.commands`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hil.argtypes import integer_at_least

__all__ = ["add_commands"]

_positive = integer_at_least(1)


def add_commands(sub: Any) -> None:
    """Add ``envelope`` to the ``hil`` command's subparsers.

    Args:
        sub: The ``add_subparsers()`` object of the ``hil`` parser.
    """
    from hil.report.commands import add_run_options, add_where_options

    env = sub.add_parser(
        "envelope",
        help="map where the controller still lands: two scenario numbers over a grid",
        description="Sweep two scenario numbers of an envelope file over a grid, N seeds a "
        "cell, on the suite runner's pool; print the success rate and mean deviation per "
        "cell, draw them as heatmaps. Exit 0 done, 1 a run raised / a cell worse than "
        "--baseline, 2 bad input.",
    )
    env.add_argument("envelope", help="the envelope .toml file (docs/envelope.md)")
    env.add_argument("--seeds", type=_positive, help="run seeds 1..N in every cell")
    add_run_options(env)
    env.add_argument("--json", metavar="PATH", help="write the results (hil-envelope v1 JSON)")
    env.add_argument("--png", metavar="PATH.png", help="write the heatmaps as a PNG")
    env.add_argument("--report", metavar="PATH.html", help="write the HTML page (heatmaps inline)")
    env.add_argument(
        "--baseline", metavar="BASE.json", help="compare with this envelope, cell by cell"
    )
    add_where_options(env)
    env.set_defaults(func=_cmd_envelope)


def _cmd_envelope(args: argparse.Namespace) -> int:
    from hil.report.commands import ProgressBar
    from hil.report.envelope import (
        envelope_json,
        envelope_results,
        load_envelope,
        read_envelope,
        write_envelope,
    )
    from hil.report.envelope_regress import compare_envelopes, format_envelope_comparison
    from hil.report.envelope_report import format_envelope, heatmap_png, render_envelope_html
    from hil.report.runner import run_suite
    from hil.results import RunError

    envelope = load_envelope(args.envelope)
    if args.seeds is not None:
        envelope = envelope.with_seeds(args.seeds)
    if args.policy is not None:
        envelope = envelope.with_policy(args.policy)
    if args.detector is not None:
        envelope = envelope.with_detector(args.detector)
    baseline = read_envelope(args.baseline) if args.baseline else None  # fail before running
    progress = None if args.quiet else ProgressBar(sys.stderr)
    try:
        run = run_suite(envelope.to_suite(), jobs=args.jobs, progress=progress, ray=args.ray)
    finally:
        if progress is not None:
            progress.close()
    doc = envelope_json(envelope, run)
    print(format_envelope(doc))
    reasons = []
    errors = sum(isinstance(r, RunError) for r in run.records)
    if errors:
        reasons.append(f"{errors} run(s) raised")
    comparison = None
    if baseline is not None:
        candidate = envelope_results(doc, "this run")
        cmp = compare_envelopes(baseline, candidate, envelope.tolerances)
        comparison = format_envelope_comparison(cmp, args.baseline, "this run")
        print()
        print(comparison)
        if cmp.worse:
            reasons.append(f"{len(cmp.worse)} cell(s) worse than the baseline")
    if args.json:
        write_envelope(args.json, doc)
    png = heatmap_png(doc) if (args.png or args.report) else b""
    if args.png:
        Path(args.png).write_bytes(png)
    if args.report:
        Path(args.report).write_text(render_envelope_html(doc, png, comparison), encoding="utf-8")
    print(f"verdict: {'FAIL: ' + '; '.join(reasons) if reasons else 'DONE'}")
    return 1 if reasons else 0
