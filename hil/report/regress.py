"""Compare a candidate release's suite results with a baseline's.

Each metric is flagged as a regression only when the candidate is worse by more
than its tolerance *and* a one-sided test finds the difference significant at the
tolerances' ``alpha`` (so a handful of seeds cannot fail a release on noise, and
a significant but negligible change does not either):

* success rate (landings inside the target over runs; an error counts as a run
  that missed): Fisher's exact test on the 2x2 table (baseline, candidate) x
  (inside, not inside), ``alternative="greater"`` (the baseline's odds of success
  are higher). Exact at any sample size, unlike the two-proportion z-test, which is
  unreliable with the 0 or 100 % rates that suites often have.
* deviation from the platform centre over the touchdowns: Mann-Whitney U test,
  ``alternative="greater"`` (the candidate's deviations are stochastically larger),
  with the mean deviation's increase against ``max_deviation_increase_m``.
* time to land over the touchdowns: the same test, against ``max_time_increase_s``.
* error records: more than ``max_new_errors`` extra errors (a count, no test).

The per-run digests are compared for the (scenario, seed) pairs both files hold:
the counts of unchanged and changed digests, and the runs whose outcome changed,
are reported but never fail the comparison (a new release is expected to change
its outputs).
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from scipy import stats  # type: ignore[import-untyped]

from hil.results import LandingResult, Record, RunError, Tolerances, landings, run_id

__all__ = [
    "Comparison",
    "MetricChange",
    "compare",
    "format_comparison",
    "rank_change",
    "success_change",
]


@dataclass(frozen=True, slots=True)
class MetricChange:
    """One metric of the baseline and the candidate.

    Attributes:
        metric: ``success_rate``, ``mean_deviation_m``, ``mean_time_s`` or ``errors``.
        baseline: The baseline's value (NaN when undefined).
        candidate: The candidate's value.
        worse_by: How much worse the candidate is, in the metric's unit (negative:
            better; for the success rate, the drop as a fraction).
        tolerance: How much worse it may be.
        test: The test used.
        p_value: Its one-sided p-value (None when the test does not apply).
        regressed: Worse beyond the tolerance and significant at alpha.
    """

    metric: str
    baseline: float
    candidate: float
    worse_by: float
    tolerance: float
    test: str
    p_value: float | None
    regressed: bool


@dataclass(frozen=True, slots=True)
class Comparison:
    """The outcome of `compare`.

    Attributes:
        metrics: One entry per metric, in a fixed order.
        alpha: The significance level used.
        baseline_runs: Records in the baseline.
        candidate_runs: Records in the candidate.
        digests_unchanged: Common runs whose digest is the same.
        digests_changed: Ids of common runs whose digest changed.
        only_in_baseline: Ids of runs the candidate lacks.
        only_in_candidate: Ids of runs the baseline lacks.
        outcome_changes: ``id: before -> after`` for common runs whose outcome
            (inside, outside, timeout, error) changed.
        scenarios: Per scenario: (name, baseline inside, baseline runs, candidate
            inside, candidate runs, baseline mean deviation, candidate mean deviation).
    """

    metrics: tuple[MetricChange, ...]
    alpha: float
    baseline_runs: int
    candidate_runs: int
    digests_unchanged: int
    digests_changed: tuple[str, ...]
    only_in_baseline: tuple[str, ...]
    only_in_candidate: tuple[str, ...]
    outcome_changes: tuple[str, ...]
    scenarios: tuple[tuple[str, int, int, int, int, float, float], ...]

    @property
    def regressions(self) -> tuple[MetricChange, ...]:
        """The metrics that regressed."""
        return tuple(m for m in self.metrics if m.regressed)

    @property
    def regressed(self) -> bool:
        """Whether any metric regressed."""
        return bool(self.regressions)

    @property
    def missing(self) -> int:
        """Runs on one side only: the two suites did not fly the same runs."""
        return len(self.only_in_baseline) + len(self.only_in_candidate)

    def failed(self, *, allow_missing: bool = False) -> bool:
        """Whether `hil regress` fails: a metric regressed, or runs are missing.

        Args:
            allow_missing: Runs on one side only do not fail (``--allow-missing``).
        """
        return self.regressed or (self.missing > 0 and not allow_missing)


def _inside(records: Sequence[Record]) -> int:
    return sum(r.inside_target for r in landings(records))


def _outcome(record: Record) -> str:
    if isinstance(record, RunError):
        return "error"
    if not record.landed:
        return "timeout"
    return "inside" if record.inside_target else "outside"


def _mean(values: Sequence[float]) -> float:
    return statistics.fmean(values) if values else math.nan


def success_change(base: Sequence[Record], cand: Sequence[Record], tol: Tolerances) -> MetricChange:
    """The success rate of two sets of runs, with Fisher's exact test (one-sided).

    Args:
        base: The baseline's records.
        cand: The candidate's records.
        tol: ``max_success_drop`` and ``alpha``.

    Returns:
        The change; ``regressed`` when the drop exceeds the tolerance and p < alpha.
    """
    n1, n2 = len(base), len(cand)
    k1, k2 = _inside(base), _inside(cand)
    r1 = k1 / n1 if n1 else math.nan
    r2 = k2 / n2 if n2 else math.nan
    p: float | None = None
    if n1 and n2:
        p = float(stats.fisher_exact([[k1, n1 - k1], [k2, n2 - k2]], alternative="greater").pvalue)
    drop = r1 - r2
    regressed = p is not None and drop > tol.max_success_drop and p < tol.alpha
    return MetricChange(
        "success_rate",
        r1,
        r2,
        drop,
        tol.max_success_drop,
        "Fisher exact, one-sided",
        p,
        regressed,
    )


def rank_change(
    metric: str, base: Sequence[float], cand: Sequence[float], tolerance: float, alpha: float
) -> MetricChange:
    """The mean of two samples, with the Mann-Whitney U test (candidate larger).

    Args:
        metric: Its name (``mean_deviation_m``).
        base: The baseline's values.
        cand: The candidate's values.
        tolerance: How much larger the candidate's mean may be.
        alpha: The significance level.

    Returns:
        The change; ``regressed`` when the increase exceeds the tolerance and p < alpha.
    """
    m1, m2 = _mean(base), _mean(cand)
    p: float | None = None
    if base and cand:
        p = float(stats.mannwhitneyu(cand, base, alternative="greater").pvalue)
    worse = m2 - m1
    regressed = p is not None and worse > tolerance and p < alpha
    return MetricChange(metric, m1, m2, worse, tolerance, "Mann-Whitney U, one-sided", p, regressed)


def compare(
    baseline: Sequence[Record], candidate: Sequence[Record], tolerances: Tolerances
) -> Comparison:
    """Compare two sets of suite records.

    Args:
        baseline: The last release's records.
        candidate: The candidate's records.
        tolerances: How much worse the candidate may be, and ``alpha``.

    Returns:
        Every metric with its test, and the digest and outcome changes.
    """
    tol = tolerances
    b_land, c_land = landings(baseline), landings(candidate)
    b_dev = [r.deviation_m for r in b_land if r.landed]
    c_dev = [r.deviation_m for r in c_land if r.landed]
    b_time = [r.time_s for r in b_land if r.landed]
    c_time = [r.time_s for r in c_land if r.landed]
    b_err = len(baseline) - len(b_land)
    c_err = len(candidate) - len(c_land)
    metrics = (
        success_change(baseline, candidate, tol),
        rank_change("mean_deviation_m", b_dev, c_dev, tol.max_deviation_increase_m, tol.alpha),
        rank_change("mean_time_s", b_time, c_time, tol.max_time_increase_s, tol.alpha),
        MetricChange(
            "errors",
            float(b_err),
            float(c_err),
            float(c_err - b_err),
            float(tol.max_new_errors),
            "count",
            None,
            c_err - b_err > tol.max_new_errors,
        ),
    )

    b_by = {run_id(r.scenario, r.seed): r for r in baseline}
    c_by = {run_id(r.scenario, r.seed): r for r in candidate}
    common = [k for k in b_by if k in c_by]
    changed: list[str] = []
    unchanged = 0
    outcomes: list[str] = []
    for key in common:
        b, c = b_by[key], c_by[key]
        if isinstance(b, LandingResult) and isinstance(c, LandingResult) and b.digest == c.digest:
            unchanged += 1
        else:
            changed.append(key)
        if _outcome(b) != _outcome(c):
            outcomes.append(f"{key}: {_outcome(b)} -> {_outcome(c)}")

    names = list(dict.fromkeys([r.scenario for r in baseline] + [r.scenario for r in candidate]))
    scenarios = []
    for name in names:
        mine_b = [r for r in baseline if r.scenario == name]
        mine_c = [r for r in candidate if r.scenario == name]
        scenarios.append(
            (
                name,
                _inside(mine_b),
                len(mine_b),
                _inside(mine_c),
                len(mine_c),
                _mean([r.deviation_m for r in landings(mine_b) if r.landed]),
                _mean([r.deviation_m for r in landings(mine_c) if r.landed]),
            )
        )
    return Comparison(
        metrics=metrics,
        alpha=tol.alpha,
        baseline_runs=len(baseline),
        candidate_runs=len(candidate),
        digests_unchanged=unchanged,
        digests_changed=tuple(changed),
        only_in_baseline=tuple(k for k in b_by if k not in c_by),
        only_in_candidate=tuple(k for k in c_by if k not in b_by),
        outcome_changes=tuple(outcomes),
        scenarios=tuple(scenarios),
    )


_LABELS = {
    "success_rate": "success rate",
    "mean_deviation_m": "mean deviation",
    "mean_time_s": "mean time to land",
    "errors": "errors",
}


def _value(metric: str, value: float) -> str:
    if not math.isfinite(value):
        return "-"
    if metric == "success_rate":
        return f"{100 * value:.1f}%"
    if metric == "mean_deviation_m":
        return f"{100 * value:.1f} cm"
    if metric == "mean_time_s":
        return f"{value:.1f} s"
    return f"{value:.0f}"


def _delta(metric: str, worse_by: float) -> str:
    if not math.isfinite(worse_by):
        return "-"
    if metric == "success_rate":
        return f"{-100 * worse_by + 0.0:+.1f} pt"
    if metric == "mean_deviation_m":
        return f"{100 * worse_by:+.1f} cm"
    if metric == "mean_time_s":
        return f"{worse_by:+.1f} s"
    return f"{worse_by:+.0f}"


def _tolerance(metric: str, tolerance: float) -> str:
    if metric == "success_rate":
        return f"-{100 * tolerance:.1f} pt"
    return "+" + _value(metric, tolerance)


def _verdict(m: MetricChange, alpha: float) -> str:
    if m.regressed:
        return "WORSE"
    if not math.isfinite(m.worse_by) or m.worse_by == 0:
        return "same" if m.worse_by == 0 else "-"
    if m.worse_by < 0:
        return "better"
    if m.worse_by <= m.tolerance:
        return "within tolerance"
    return f"worse, not significant at {alpha:g}"


def format_comparison(
    cmp: Comparison, baseline: str, candidate: str, *, allow_missing: bool = False
) -> str:
    """The readable table `hil regress` prints.

    Args:
        cmp: The comparison.
        baseline: How to name the baseline (its file).
        candidate: How to name the candidate.
        allow_missing: Runs on one side only do not fail (``--allow-missing``).

    Returns:
        Lines ending with the verdict, which names each regressed metric and the
        runs missing from one side.
    """
    lines = [
        f"hil regress: baseline {baseline} ({cmp.baseline_runs} runs) "
        f"vs candidate {candidate} ({cmp.candidate_runs} runs)",
        "",
    ]
    header = (
        f"{'metric':<18} {'baseline':>10} {'candidate':>10} {'change':>10} {'tolerance':>10}"
        f"  {'test':<26} {'p':>7}  verdict"
    )
    lines += [header, "-" * len(header)]
    for m in cmp.metrics:
        p = f"{m.p_value:.4f}" if m.p_value is not None else "-"
        lines.append(
            f"{_LABELS[m.metric]:<18} {_value(m.metric, m.baseline):>10} "
            f"{_value(m.metric, m.candidate):>10} {_delta(m.metric, m.worse_by):>10} "
            f"{_tolerance(m.metric, m.tolerance):>10}  {m.test:<26} {p:>7}  "
            f"{_verdict(m, cmp.alpha)}"
        )
    lines += ["", f"{'scenario':<16} {'baseline':>10} {'candidate':>10} {'mean dev':>20}"]
    for name, k1, n1, k2, n2, d1, d2 in cmp.scenarios:
        devs = f"{_value('mean_deviation_m', d1)} -> {_value('mean_deviation_m', d2)}"
        lines.append(f"{name:<16} {f'{k1}/{n1}':>10} {f'{k2}/{n2}':>10} {devs:>20}")
    lines += [
        "",
        f"digests: {cmp.digests_unchanged} unchanged, {len(cmp.digests_changed)} changed, "
        f"{len(cmp.only_in_baseline)} only in baseline, "
        f"{len(cmp.only_in_candidate)} only in candidate",
    ]
    if cmp.outcome_changes:
        lines.append("outcome changes: " + _some(cmp.outcome_changes))
    for side, ids in (("baseline", cmp.only_in_baseline), ("candidate", cmp.only_in_candidate)):
        if ids:
            lines.append(f"only in {side} ({len(ids)} runs): {_some(ids)}")
    verdicts = []
    if cmp.regressed:
        verdicts.append("REGRESSION in " + ", ".join(m.metric for m in cmp.regressions))
    if cmp.missing and not allow_missing:
        verdicts.append(
            f"INCOMPLETE: {cmp.missing} runs missing from one side (the suites flew different "
            "runs; --allow-missing compares them anyway)"
        )
    if verdicts:
        lines.append("verdict: " + "; ".join(verdicts))
    elif cmp.missing:
        lines.append(
            f"verdict: no regression beyond the tolerances, {cmp.missing} runs missing from "
            "one side allowed (--allow-missing)"
        )
    else:
        lines.append("verdict: no regression beyond the tolerances")
    return "\n".join(lines)


def _some(items: Sequence[str], shown: int = 20) -> str:
    """The first ``shown`` items, and how many more."""
    more = len(items) - shown
    return ", ".join(items[:shown]) + (f" (+{more} more)" if more > 0 else "")
