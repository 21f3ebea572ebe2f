"""The 8 FPS latency budget: percentiles, deadline misses and the verdict (docs/architecture.md §9).

Inputs are latencies in int nanoseconds: per stage (decode, detect, control,
transport, ...) and end to end (frame capture → command applied). The definitions:

* percentiles are **nearest rank**: the p-th percentile of n sorted samples is the
  sample at rank ``ceil(p/100 · n)`` (1-based); the maximum is p100;
* a **deadline miss** is a processed frame whose end-to-end latency exceeds the
  period (``1e9 / fps``: 125 ms at 8 FPS);
* the **verdict passes** when there is no deadline miss and every stage that has a
  budget has its p99 within it (``p99 <= budget``).

The same function judges a live run, a replay and a field log: only where the
samples come from differs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

__all__ = [
    "BudgetReport",
    "LatencyStats",
    "budget_report",
    "latency_stats",
    "nearest_rank",
]

_NS_PER_MS = 1_000_000


def nearest_rank(sorted_samples: Sequence[int], percent: float) -> int:
    """The nearest-rank percentile of already sorted samples (non-empty)."""
    if not sorted_samples:
        raise ValueError("no samples")
    if not 0.0 < percent <= 100.0:
        raise ValueError(f"percent={percent!r}, expected in (0, 100]")
    rank = max(1, math.ceil(percent / 100.0 * len(sorted_samples)))
    return sorted_samples[rank - 1]


@dataclass(frozen=True, slots=True)
class LatencyStats:
    """Percentiles of one stage (or of end to end), in nanoseconds.

    Attributes:
        count: Number of samples.
        p50_ns: Median.
        p95_ns: 95th percentile.
        p99_ns: 99th percentile.
        max_ns: Maximum.
        budget_ns: The stage's budget, or None.
    """

    count: int
    p50_ns: int
    p95_ns: int
    p99_ns: int
    max_ns: int
    budget_ns: int | None = None

    @property
    def within_budget(self) -> bool:
        """p99 within the budget (True when there is none)."""
        return self.budget_ns is None or self.p99_ns <= self.budget_ns

    def to_json(self) -> dict[str, object]:
        """Milliseconds, as ``hil budget --json`` prints them."""
        out: dict[str, object] = {
            "count": self.count,
            "p50_ms": self.p50_ns / _NS_PER_MS,
            "p95_ms": self.p95_ns / _NS_PER_MS,
            "p99_ms": self.p99_ns / _NS_PER_MS,
            "max_ms": self.max_ns / _NS_PER_MS,
        }
        if self.budget_ns is not None:
            out["budget_ms"] = self.budget_ns / _NS_PER_MS
            out["pass"] = self.within_budget
        return out


def latency_stats(samples: Sequence[int], budget_ns: int | None = None) -> LatencyStats:
    """Percentiles of a non-empty list of latencies."""
    ordered = sorted(samples)
    return LatencyStats(
        count=len(ordered),
        p50_ns=nearest_rank(ordered, 50),
        p95_ns=nearest_rank(ordered, 95),
        p99_ns=nearest_rank(ordered, 99),
        max_ns=ordered[-1],
        budget_ns=budget_ns,
    )


@dataclass(frozen=True, slots=True)
class BudgetReport:
    """The verdict on a run's latencies.

    Attributes:
        fps: Processed frame rate the budget is for.
        period_ns: ``1e9 / fps``.
        stages: Stage name → its statistics.
        e2e: End-to-end statistics.
        deadline_misses: Frames whose end-to-end latency exceeded the period.
        passed: No deadline miss and every budgeted stage within its budget.
        failed_stages: Names of the stages over budget, in order.
    """

    fps: float
    period_ns: int
    stages: dict[str, LatencyStats]
    e2e: LatencyStats
    deadline_misses: int
    passed: bool
    failed_stages: tuple[str, ...]

    def shares(self) -> dict[str, float]:
        """Each stage's median as a share of the frame period: what of the budget it eats."""
        return {name: s.p50_ns / self.period_ns for name, s in self.stages.items()}

    def to_json(self) -> dict[str, object]:
        """The ``hil budget --json`` object."""
        return {
            "fps": self.fps,
            "budget_ms": self.period_ns / _NS_PER_MS,
            "stages": {name: s.to_json() for name, s in self.stages.items()},
            "e2e": self.e2e.to_json(),
            "stage_shares": self.shares(),
            "deadline_misses": self.deadline_misses,
            "failed_stages": list(self.failed_stages),
            "pass": self.passed,
        }


def budget_report(
    stage_samples: Mapping[str, Sequence[int]],
    e2e_samples: Sequence[int],
    fps: float = 8.0,
    stage_budgets_ns: Mapping[str, int] | None = None,
) -> BudgetReport:
    """Judge a run's latencies against the budget.

    Args:
        stage_samples: Stage name → latencies (ns), in the order to report them.
        e2e_samples: End-to-end latency (ns) of each processed frame.
        fps: Processed frame rate; the period is ``1e9 / fps``.
        stage_budgets_ns: Stage name → budget (ns); stages without one are reported
            but not judged.

    Returns:
        The report.

    Raises:
        ValueError: No end-to-end sample, a stage without samples, or fps <= 0.
    """
    if fps <= 0:
        raise ValueError(f"fps={fps!r}, expected > 0")
    if not e2e_samples:
        raise ValueError("no end-to-end samples")
    budgets = dict(stage_budgets_ns or {})
    period = round(1e9 / fps)
    stages = {
        name: latency_stats(samples, budgets.get(name)) for name, samples in stage_samples.items()
    }
    failed = tuple(name for name, s in stages.items() if not s.within_budget)
    misses = sum(1 for v in e2e_samples if v > period)
    return BudgetReport(
        fps=fps,
        period_ns=period,
        stages=stages,
        e2e=latency_stats(e2e_samples),
        deadline_misses=misses,
        passed=misses == 0 and not failed,
        failed_stages=failed,
    )
