"""The ``hil suite`` and ``hil regress`` subcommands.

Exit codes (docs/architecture.md §10):

* ``hil suite``: 0 when the suite passes; 1 when a run raised (an error record),
  the success rate is below the suite's ``min_success_rate``, or, with
  ``--baseline``, a metric regressed beyond the tolerances; 2 for bad input (a bad
  suite file, a baseline of another format). A single landing outside the target
  is a failed test case in the reports, not a failed suite: the success-rate floor
  and the baseline comparison decide.
* ``hil regress``: 0 when no metric regressed, 1 when one did (the last line names
  each), 2 for bad input.

Heavy imports (numpy, scipy, matplotlib) happen inside the command functions, so
that ``hil --help`` stays fast.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TYPE_CHECKING, Any, TextIO

from hil.argtypes import integer_at_least, number_at_least
from hil.errors import UsageError

if TYPE_CHECKING:
    from hil.progress import Progress
    from hil.results import Record, Tolerances

__all__ = ["ProgressBar", "add_commands", "add_run_options", "add_where_options", "cpu_count"]

EXIT_OK = 0
EXIT_FAILED = 1


def _alpha(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), found {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), found {text!r}")
    return value


_positive = integer_at_least(1)
_nonnegative = number_at_least(0.0)
_count = integer_at_least(0)


def cpu_count() -> int:
    """The CPUs this process may run on (the default of ``--jobs``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def add_run_options(parser: Any) -> None:
    """``--jobs``, ``--policy`` and ``--detector``: what every run of a suite or envelope flies."""
    parser.add_argument(
        "--jobs", type=_positive, default=cpu_count(), help="worker processes (default: the CPUs)"
    )
    parser.add_argument("--policy", help="policy spec, e.g. baseline or baseline:no-side")
    parser.add_argument("--detector", metavar="SPEC", help="detector: hsv, cnn or PATH.onnx")


def add_where_options(parser: Any) -> None:
    """``--ray`` and ``--quiet``: where the runs go, and whether progress is shown."""
    parser.add_argument(
        "--ray", metavar="auto|ADDRESS", help="run every job on this Ray cluster (hil[ray])"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")


def add_commands(sub: Any) -> None:
    """Add ``suite`` and ``regress`` to the ``hil`` command's subparsers.

    Args:
        sub: The ``add_subparsers()`` object of the ``hil`` parser.
    """
    suite = sub.add_parser(
        "suite",
        help="run a regression suite: every scenario x seed, in parallel",
        description="Run every (scenario, seed) of a suite file; print the paper's table "
        "and the totals. Exit 0 pass, 1 a run raised / success rate below "
        "min_success_rate / regression against --baseline, 2 bad input.",
    )
    suite.add_argument("suite", help="the suite .toml file")
    suite.add_argument("--seeds", type=_positive, help="run seeds 1..N instead of the file's")
    add_run_options(suite)
    suite.add_argument("--json", metavar="PATH", help="write the results (hil-suite v1 JSON)")
    suite.add_argument("--junit", metavar="PATH", help="write JUnit XML, one test case per run")
    suite.add_argument("--report", metavar="PATH.html", help="write the HTML report")
    suite.add_argument("--baseline", metavar="BASE.json", help="compare with these results")
    add_where_options(suite)
    suite.set_defaults(func=_cmd_suite)

    regress = sub.add_parser(
        "regress",
        help="compare a candidate's suite results with a baseline's",
        description="Compare two hil suite --json files. Exit 0 no regression, "
        "1 a metric is worse beyond its tolerance (and significant), 2 bad input. "
        "Tolerances come from the candidate's suite unless given here.",
    )
    regress.add_argument(
        "--baseline", metavar="BASE.json", help="the baseline's results (hil suite --json)"
    )
    regress.add_argument(
        "candidate", metavar="CANDIDATE.json", nargs="?", help="the candidate's results"
    )
    regress.add_argument(
        "--golden", metavar="MANIFEST", help="replay the golden logs and check their digests"
    )
    regress.add_argument("--alpha", type=_alpha, help="significance level of the tests")
    regress.add_argument("--max-success-drop", type=_nonnegative, help="fraction, e.g. 0.05")
    regress.add_argument(
        "--max-deviation-increase",
        type=_nonnegative,
        metavar="METRES",
        help="tolerated rise of the mean deviation from the platform centre",
    )
    regress.add_argument(
        "--max-time-increase",
        type=_nonnegative,
        metavar="SECONDS",
        help="tolerated rise of the mean time to land",
    )
    regress.add_argument(
        "--max-new-errors", type=_count, metavar="N", help="tolerated extra runs that raised"
    )
    regress.set_defaults(func=_cmd_regress)


class ProgressBar:
    """A bar of runs on a terminal (`hil.progress`); one line per run elsewhere.

    Off a terminal each finished run is a line of its own (a CI log keeps them), the
    one place where hil writes progress to a pipe; ``--quiet`` turns it off.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self._bar: Progress | None = None

    def close(self) -> None:
        """Take the bar off the terminal (after the last run, or on an error)."""
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None

    def __call__(self, done: int, total: int, record: Record) -> None:
        """Show one finished run."""
        from hil.results import RunError, run_id

        rid = run_id(record.scenario, record.seed)
        if isinstance(record, RunError):
            what = "error"
        elif record.inside_target:
            what = f"inside {100 * record.deviation_m:.1f} cm"
        else:
            what = "outside" if record.landed else "timeout"
        if self.tty:
            if self._bar is None:
                from hil.progress import progress

                self._bar = progress(
                    "suite", total=total, unit="runs", fields=("last",), stream=self.stream
                ).__enter__()
            self._bar.update(done, last=f"{rid}: {what}")
            if done == total:
                self.close()
            return
        self.stream.write(f"[{done:>{len(str(total))}}/{total}] {rid}: {what}\n")
        self.stream.flush()


def _cmd_suite(args: argparse.Namespace) -> int:
    from hil.report.html import write_html
    from hil.report.junit import write_junit
    from hil.report.regress import compare, format_comparison
    from hil.report.runner import run_suite
    from hil.report.suite_file import load_suite
    from hil.report.summary import format_suite_summary, suite_verdict
    from hil.results import read_results, write_results

    suite = load_suite(args.suite)
    if args.seeds is not None:
        suite = suite.with_seeds(args.seeds)
    if args.policy is not None:
        suite = suite.with_policy(args.policy)
    if args.detector is not None:
        suite = suite.with_detector(args.detector)
    baseline = read_results(args.baseline) if args.baseline else None  # fail before running
    progress = None if args.quiet else ProgressBar(sys.stderr)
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
    return EXIT_FAILED if reasons else EXIT_OK


def _tolerances(args: argparse.Namespace, base: Tolerances) -> Tolerances:
    import dataclasses

    overrides = {
        "alpha": args.alpha,
        "max_success_drop": args.max_success_drop,
        "max_deviation_increase_m": args.max_deviation_increase,
        "max_time_increase_s": args.max_time_increase,
        "max_new_errors": args.max_new_errors,
    }
    return dataclasses.replace(base, **{k: v for k, v in overrides.items() if v is not None})


def _cmd_regress(args: argparse.Namespace) -> int:
    from hil.report.regress import compare, format_comparison
    from hil.results import read_results

    if args.golden:
        from hil.report.golden import check_golden, format_golden

        checks = check_golden(args.golden)
        print(format_golden(checks))
        golden_ok = all(c.ok for c in checks)
        if args.baseline is None and args.candidate is None:
            return EXIT_OK if golden_ok else EXIT_FAILED
    else:
        golden_ok = True
    if args.baseline is None or args.candidate is None:
        raise UsageError("hil regress: needs --baseline BASE.json CANDIDATE.json, or --golden")

    if _is_envelope(args.baseline):
        return _regress_envelopes(args)
    baseline = read_results(args.baseline)
    candidate = read_results(args.candidate)
    tolerances = _tolerances(args, candidate.tolerances)
    cmp = compare(baseline.records, candidate.records, tolerances)
    print(format_comparison(cmp, args.baseline, args.candidate))
    return EXIT_FAILED if (cmp.regressed or not golden_ok) else EXIT_OK


def _is_envelope(path: str) -> bool:
    """Whether a file is a ``hil envelope --json`` document (anything else: a suite's)."""
    import json

    from hil.report.envelope import FORMAT

    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return False  # read_results says what is wrong with it
    return isinstance(doc, dict) and doc.get("format") == FORMAT


def _regress_envelopes(args: argparse.Namespace) -> int:
    from hil.report.envelope import read_envelope
    from hil.report.envelope_regress import compare_envelopes, format_envelope_comparison

    baseline = read_envelope(args.baseline)
    candidate = read_envelope(args.candidate)
    cmp = compare_envelopes(baseline, candidate, _tolerances(args, candidate.tolerances))
    print(format_envelope_comparison(cmp, args.baseline, args.candidate))
    return EXIT_FAILED if cmp.worse else EXIT_OK
