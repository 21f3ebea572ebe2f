"""The text ``hil suite`` prints, and the verdict of a suite on its own.

`format_suite_summary` prints per scenario the paper's table, then a row per
scenario, the totals and the reason of every failed run in words
(`hil.results.LandingResult.outcome`); `suite_verdict` gives the reasons a suite
fails without a baseline; `run_counts` is the "scenarios x seeds = runs" header of
the summary and the HTML report, counted from the runs that were flown.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from hil.report.runner import SuiteRun
from hil.report.suite import Suite
from hil.report.table import paper_table
from hil.results import (
    FLY_AWAY_M,
    Record,
    RunError,
    Tolerances,
    landings,
    record_totals,
    run_id,
)

__all__ = ["format_suite_summary", "run_counts", "suite_verdict"]


def run_counts(suite: Suite, records: Sequence[Record], times: str = "x") -> str:
    """``2 scenarios x 3 seeds = 6 runs``, from the runs flown, not the file's words.

    The seeds are those the records hold (``--seeds N`` or the file's list); a run
    cut short says how many were planned.

    Args:
        suite: The suite that ran.
        records: Its records.
        times: The multiplication sign (``&times;`` in HTML).

    Returns:
        The header's counts.
    """
    seeds = sorted({r.seed for r in records})
    scenarios = list(dict.fromkeys(r.scenario for r in records))
    planned = len(suite.scenarios) * len(suite.seeds)
    n_sc = len(scenarios) if records else len(suite.scenarios)
    n_seeds = len(seeds) if records else len(suite.seeds)
    text = (
        f"{n_sc} scenario{'s' if n_sc != 1 else ''} {times} {n_seeds} seed"
        f"{'s' if n_seeds != 1 else ''} = {len(records)} runs"
    )
    if len(records) != planned:
        text += f" ({planned} planned)"
    return text


def suite_verdict(records: Sequence[Record], tolerances: Tolerances) -> list[str]:
    """The reasons a suite fails on its own (no baseline); empty when it passes.

    A suite fails when any run raised, or when its success rate is below
    ``min_success_rate``. Single landings outside the target do not fail it.
    """
    reasons = []
    errors = len(records) - len(landings(records))
    if errors:
        reasons.append(f"errors: {errors} run(s) raised")
    t = record_totals(records)
    if t.runs and t.success_rate < tolerances.min_success_rate:
        reasons.append(
            f"success_rate: {100 * t.success_rate:.1f}% is below min_success_rate "
            f"{100 * tolerances.min_success_rate:.1f}%"
        )
    return reasons


def _cm(value: float) -> str:
    return f"{100 * value:.1f} cm" if math.isfinite(value) else "-"


def _scenario_row(name: str, records: Sequence[Record]) -> str:
    t = record_totals(records)
    errors = len(records) - len(landings(records))
    rate = f"{100 * t.success_rate:.0f}%" if t.runs else "-"
    time_s = f"{t.mean_time_s:.1f} s" if math.isfinite(t.mean_time_s) else "-"
    return (
        f"{name:<16} {t.runs:>5} {errors:>6} {t.inside_target:>7} {rate:>6} "
        f"{_cm(t.mean_deviation_m):>9} {_cm(t.p95_deviation_m):>9} {time_s:>8} "
        f"{t.target_lost_frames:>6}"
    )


def format_suite_summary(run: SuiteRun) -> str:
    """The text `hil suite` prints: per scenario the paper's table, then the totals."""
    suite, records = run.suite, run.records
    lines = [
        f"hil suite {suite.name}: {run_counts(suite, records)}, "
        f"policy {suite.policy_spec}, detector {suite.detector}, "
        f"geometry {suite.geometry}"
    ]
    by_scenario = {s.name: [r for r in records if r.scenario == s.name] for s in suite.scenarios}
    for name, mine in by_scenario.items():
        done = landings(mine)
        t = record_totals(mine)
        lines += ["", f"## {name}: {t.inside_target}/{t.runs} inside the target"]
        lines.append(paper_table(done) if done else "(no landing finished)")
        errors = [r for r in mine if isinstance(r, RunError)]
        if errors:
            lines.append(f"errors: {', '.join(run_id(r.scenario, r.seed) for r in errors)}")
    header = (
        f"{'scenario':<16} {'runs':>5} {'errors':>6} {'inside':>7} {'rate':>6} "
        f"{'mean dev':>9} {'p95 dev':>9} {'time':>8} {'lost':>6}"
    )
    lines += ["", header, "-" * len(header)]
    lines += [_scenario_row(name, mine) for name, mine in by_scenario.items()]
    lines += ["-" * len(header), _scenario_row("all", records)]
    t = record_totals(records)
    n_err = len(records) - len(landings(records))
    rate = (
        f"{100 * t.success_rate:.1f}%, 95% CI {100 * t.ci95[0]:.1f}-{100 * t.ci95[1]:.1f}%"
        if t.runs
        else "-"
    )
    lines += [
        "",
        f"runs {t.runs} ({n_err} errors), landed {t.landed}, "
        f"inside target {t.inside_target} ({rate})",
        f"deviation mean {_cm(t.mean_deviation_m)}, median {_cm(t.median_deviation_m)}, "
        f"p95 {_cm(t.p95_deviation_m)}",
        f"mean time to land {t.mean_time_s:.1f} s, target-lost frames {t.target_lost_frames}",
        f"wall {run.wall_s:.1f} s with {run.jobs} job(s)",
    ]
    missed = [r for r in landings(records) if not r.inside_target]
    if missed:
        lines.append(f"outside the target ({len(missed)}):")
        lines += [f"  {run_id(r.scenario, r.seed)}: {r.outcome()}" for r in missed]
    flown = [r for r in landings(records) if r.fly_away]
    if flown:
        lines.append(
            f"fly-aways: {len(flown)} run(s) got more than {FLY_AWAY_M:.0f} m farther from "
            "the platform than at first sight: "
            + ", ".join(f"{run_id(r.scenario, r.seed)} ({r.excursion_m:.1f} m)" for r in flown)
        )
    for r in records:
        if isinstance(r, RunError):
            lines.append(f"error {run_id(r.scenario, r.seed)}: {r.error}")
    return "\n".join(lines)
