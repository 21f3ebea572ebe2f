"""Compare a candidate's suite results with a baseline's.

Compare two hil suite --json files. Exit 0 no regression, 1 a metric is worse beyond
its tolerance (and significant) or runs are missing from one side (unless
--allow-missing), 2 bad input. Tolerances come from the candidate's
suite unless given here.
"""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.argtypes import in_bound
from hil.errors import UsageError
from hil.results.tolerances import TOLERANCE_BOUNDS

if TYPE_CHECKING:
    from hil.results import Tolerances

__all__ = ["add_arguments", "run"]

#: The same ranges as a suite file's ``[tolerances]`` (docs/suites.md).
_TOLERANCE = {key: in_bound(bound) for key, bound in TOLERANCE_BOUNDS.items()}


def _alpha(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), found {text!r}") from None
    if not 0 < value < 1:
        raise argparse.ArgumentTypeError(f"expected a number in (0, 1), found {text!r}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil regress``'s options."""
    parser.add_argument(
        "--baseline", metavar="BASE.json", help="the baseline's results (hil suite --json)"
    )
    parser.add_argument(
        "candidate", metavar="CANDIDATE.json", nargs="?", help="the candidate's results"
    )
    parser.add_argument(
        "--golden", metavar="MANIFEST", help="replay the golden logs and check their digests"
    )
    parser.add_argument("--alpha", type=_alpha, help="significance level of the tests")
    parser.add_argument(
        "--max-success-drop", type=_TOLERANCE["max_success_drop"], help="fraction, e.g. 0.05"
    )
    parser.add_argument(
        "--max-deviation-increase",
        type=_TOLERANCE["max_deviation_increase_m"],
        metavar="METRES",
        help="tolerated rise of the mean deviation from the platform centre",
    )
    parser.add_argument(
        "--max-time-increase",
        type=_TOLERANCE["max_time_increase_s"],
        metavar="SECONDS",
        help="tolerated rise of the mean time to land",
    )
    parser.add_argument(
        "--max-new-errors",
        type=_TOLERANCE["max_new_errors"],
        metavar="N",
        help="tolerated extra runs that raised",
    )
    parser.add_argument(
        "--allow-missing",
        action="store_true",
        help="do not fail on runs flown by one side only (default: they fail, listed)",
    )


def run(args: argparse.Namespace) -> int:
    """Run ``hil regress`` on two suite results, two envelopes, or the golden logs.

    Returns:
        0 when no metric regressed (and every golden digest matched), 1 when one did
        or when runs are missing from one side without ``--allow-missing`` (the last
        line names each).
    """
    from hil.report.regress import compare, format_comparison
    from hil.results import read_results

    if args.golden:
        from hil.report.golden import check_golden, format_golden

        checks = check_golden(args.golden)
        print(format_golden(checks))
        golden_ok = all(c.ok for c in checks)
        if args.baseline is None and args.candidate is None:
            return 0 if golden_ok else 1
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
    print(format_comparison(cmp, args.baseline, args.candidate, allow_missing=args.allow_missing))
    return 1 if (cmp.failed(allow_missing=args.allow_missing) or not golden_ok) else 0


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
    return 1 if cmp.worse else 0
