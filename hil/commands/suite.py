"""Run a regression suite: every scenario x seed, in parallel.

Run every (scenario, seed) of a suite file; print the paper's table and the totals.
Exit 0 pass, 1 a run raised / success rate below min_success_rate / regression
against --baseline, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys

from hil.argtypes import in_bound, output_file
from hil.commands.options import (
    add_detector_argument,
    add_jobs_argument,
    add_json_argument,
    add_latency_profile_argument,
    add_policy_argument,
    add_quiet_argument,
    add_ray_argument,
)
from hil.errors import UsageError
from hil.tomltable import Bound

__all__ = [
    "DEFAULT_MAX_RUNS",
    "MAX_RUNS",
    "SEEDS",
    "add_arguments",
    "add_run_options",
    "check_run_count",
    "run",
]

#: ``--seeds N``: as a suite file's ``seeds`` count (`hil.report.suite_file.SUITE_BOUNDS`).
SEEDS = Bound(1, 10_000, "seeds", integer=True)
#: The most runs a suite or an envelope starts without ``--max-runs``: about 4 h of
#: landings on 2 cores (1.5 s of CPU each), so a typo in a grid is caught, not run.
DEFAULT_MAX_RUNS = 10_000
#: ``--max-runs N``: up to a million runs, confirmed; past that, never.
MAX_RUNS = Bound(1, 1_000_000, "runs", integer=True)


def check_run_count(command: str, count: int, max_runs: int, what: str) -> None:
    """Refuse a plan of more runs than ``--max-runs`` allows, before any run.

    Args:
        command: The command, for the message (``hil suite``).
        count: The runs the plan holds (scenarios or cells x seeds).
        max_runs: ``--max-runs`` (`DEFAULT_MAX_RUNS` when not given).
        what: How the plan is counted, for the message (``40 cells x 5 seeds``).

    Raises:
        UsageError: ``count`` is over ``max_runs``.
    """
    if count > max_runs:
        hint = f"give --max-runs {count} to run them" if count <= MAX_RUNS.hi else "split the plan"
        raise UsageError(
            f"{command}: {count} runs ({what}) is more than --max-runs {max_runs} allows: {hint} "
            f"(at most {int(MAX_RUNS.hi)})"
        )


def add_run_options(parser: argparse.ArgumentParser, what: str) -> None:
    """``--jobs``, ``--policy``, ``--detector``: what every run of a suite or envelope flies.

    Args:
        parser: The command's parser.
        what: The file whose settings ``--policy`` and ``--detector`` override
            (``the suite file``).
    """
    add_jobs_argument(parser)
    parser.add_argument(
        "--max-runs",
        type=in_bound(MAX_RUNS),
        default=DEFAULT_MAX_RUNS,
        metavar="N",
        help=f"start at most N runs ({DEFAULT_MAX_RUNS}; {MAX_RUNS.expected}): a larger plan "
        "is refused before any run",
    )
    add_policy_argument(parser, default=None, when=f"overrides {what}'s")
    add_detector_argument(parser, default=None, when=f"overrides {what}'s")
    add_latency_profile_argument(parser)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil suite``'s options."""
    parser.add_argument("suite", help="the suite .toml file")
    parser.add_argument(
        "--seeds", type=in_bound(SEEDS), help="run seeds 1..N instead of the file's"
    )
    add_run_options(parser, "the suite file")
    add_json_argument(parser, to_file="hil-suite v1")
    parser.add_argument(
        "--junit", type=output_file, metavar="PATH", help="write JUnit XML, one test case per run"
    )
    parser.add_argument(
        "--report", type=output_file, metavar="PATH.html", help="write the HTML report"
    )
    parser.add_argument("--baseline", metavar="BASE.json", help="compare with these results")
    add_ray_argument(parser)
    add_quiet_argument(parser, per_run_lines=True)


def run(args: argparse.Namespace) -> int:
    """Run ``hil suite``.

    A single landing outside the target is a failed test case in the reports, not a
    failed suite: the success-rate floor and the baseline comparison decide.

    Returns:
        0 when the suite passes; 1 when a run raised (an error record), the success
        rate is below the suite's ``min_success_rate``, or, with ``--baseline``, a
        metric regressed beyond the tolerances.
    """
    from hil.report.html import write_html
    from hil.report.junit import write_junit
    from hil.report.regress import compare, format_comparison
    from hil.report.run_progress import RunProgress
    from hil.report.runner import run_suite
    from hil.report.suite_file import load_suite
    from hil.report.summary import format_suite_summary, suite_verdict
    from hil.results import read_results, write_results

    suite = load_suite(args.suite)
    if args.latency_profile is not None:
        from hil.budget import latency_profile

        suite = suite.with_process_latency(latency_profile(args.latency_profile))
    if args.seeds is not None:
        suite = suite.with_seeds(args.seeds)
    if args.policy is not None:
        suite = suite.with_policy(args.policy)
    runs = len(suite.scenarios) * len(suite.seeds)
    what = f"{len(suite.scenarios)} scenarios x {len(suite.seeds)} seeds"
    check_run_count("hil suite", runs, args.max_runs, what)
    if args.detector is not None:
        suite = suite.with_detector(args.detector)
    baseline = read_results(args.baseline) if args.baseline else None  # fail before running
    progress = None if args.quiet else RunProgress(sys.stderr)
    try:
        run = run_suite(
            suite, jobs=args.jobs, trace=args.report is not None, progress=progress, ray=args.ray
        )
    finally:
        if progress is not None:
            progress.close()
    print(format_suite_summary(run))

    reasons = suite_verdict(run.records, suite.tolerances)
    comparison_text = None
    if baseline is not None:
        cmp = compare(baseline.records, run.records, suite.tolerances)
        comparison_text = format_comparison(cmp, args.baseline, "this run")
        print()
        print(comparison_text)
        reasons += [f"regression in {m.metric}" for m in cmp.regressions]
    if args.json:
        write_results(args.json, run)
    if args.junit:
        write_junit(args.junit, suite, run.records, run.wall_s)
    if args.report:
        write_html(args.report, run, verdict=reasons, comparison=comparison_text)
    print(f"verdict: {'FAIL: ' + '; '.join(reasons) if reasons else 'PASS'}")
    return 1 if reasons else 0
