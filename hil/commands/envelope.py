"""Map where the controller still lands: two scenario numbers over a grid.

Sweep two scenario numbers of an envelope file over a grid, N seeds a cell, on the
suite runner's pool; print the success rate and mean deviation per cell, draw them
as heatmaps. Exit 0 done, 1 a run raised / a cell worse than --baseline, 2 bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from hil.argtypes import in_bound, output_file
from hil.commands.options import add_json_argument, add_quiet_argument, add_ray_argument
from hil.commands.suite import SEEDS, add_run_options, check_run_count
from hil.errors import UsageError

if TYPE_CHECKING:
    from hil.report.envelope import Envelope

__all__ = ["add_arguments", "run"]

_PROCESS = "[pipeline] process_latency_ms"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil envelope``'s options."""
    parser.add_argument("envelope", help="the envelope .toml file (docs/envelope.md)")
    parser.add_argument("--seeds", type=in_bound(SEEDS), help="run seeds 1..N in every cell")
    add_run_options(parser, "the envelope file")
    add_json_argument(parser, to_file="hil-envelope v1")
    parser.add_argument(
        "--png", type=output_file, metavar="PATH.png", help="write the heatmaps as a PNG"
    )
    parser.add_argument(
        "--report",
        type=output_file,
        metavar="PATH.html",
        help="write the HTML page (heatmaps inline)",
    )
    parser.add_argument(
        "--baseline", metavar="BASE.json", help="compare with this envelope, cell by cell"
    )
    add_ray_argument(parser)
    add_quiet_argument(parser, per_run_lines=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hil envelope``.

    All input (the envelope file, a grid key or value, a baseline of another format)
    is checked before any run starts. A cell where the controller misses is what an
    envelope is for, not a failure. ``hil regress --baseline A.json B.json`` on two
    envelope files compares them (`hil.commands.regress`).

    Returns:
        0 the envelope ran (and, with ``--baseline``, no cell got worse); 1 a run
        raised, or a cell got worse than the baseline's.
    """
    from hil.report.envelope import (
        envelope_json,
        envelope_results,
        load_envelope,
        read_envelope,
        write_envelope,
    )
    from hil.report.envelope_regress import compare_envelopes, format_envelope_comparison
    from hil.report.envelope_report import format_envelope, heatmap_png, render_envelope_html
    from hil.report.run_progress import RunProgress
    from hil.report.runner import run_suite
    from hil.results import RunError

    envelope = load_envelope(args.envelope)
    if args.latency_profile is not None:
        envelope = _with_latency_profile(envelope, args.latency_profile)
    if args.seeds is not None:
        envelope = envelope.with_seeds(args.seeds)
    cells = len(envelope.x.values) * len(envelope.y.values)
    what = f"{cells} cells x {len(envelope.seeds)} seeds"
    check_run_count("hil envelope", cells * len(envelope.seeds), args.max_runs, what)
    if args.policy is not None:
        envelope = envelope.with_policy(args.policy)
    if args.detector is not None:
        envelope = envelope.with_detector(args.detector)
    baseline = read_envelope(args.baseline) if args.baseline else None  # fail before running
    progress = None if args.quiet else RunProgress(sys.stderr)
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


def _with_latency_profile(envelope: Envelope, log: str) -> Envelope:
    """Every cell with a recording's stage timings as its process latency.

    Raises:
        UsageError: The envelope sweeps the process latency itself, or the log has
            no stage timings (`hil.budget.latency_profile`).
    """
    from hil.budget import latency_profile

    if _PROCESS in (envelope.x.key, envelope.y.key):
        raise UsageError(
            f"hil envelope: --latency-profile sets {_PROCESS}, which {envelope.source} sweeps"
        )
    scenario = envelope.scenario.with_process_latency(latency_profile(log))
    return dataclasses.replace(envelope, scenario=scenario)
