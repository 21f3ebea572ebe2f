"""The figures over a set of runs: `Totals`, with the JSON of ``hil suite --json``.

`totals` computes them over landings; `record_totals` over suite records, where a
run that raised counts as a run that did not land inside the target; `totals_json`
is the ``totals`` object of the results file.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from hil.results.landing import LandingResult
from hil.results.records import Record, landings

__all__ = ["Totals", "record_totals", "totals", "totals_json", "wilson_interval"]


@dataclass(frozen=True, slots=True)
class Totals:
    """Figures over a set of landings.

    Attributes:
        runs: Number of landings attempted.
        landed: Touchdowns before the timeout.
        inside_target: Touchdowns inside the 60x60 cm target.
        success_rate: inside_target / runs.
        ci95: Wilson 95% interval of the success rate.
        mean_deviation_m: Mean distance from the platform centre over touchdowns.
        median_deviation_m: Median of the same.
        p95_deviation_m: 95th percentile of the same (nearest rank).
        mean_time_s: Mean time to touchdown.
        target_lost_frames: Sum over runs.
    """

    runs: int
    landed: int
    inside_target: int
    success_rate: float
    ci95: tuple[float, float]
    mean_deviation_m: float
    median_deviation_m: float
    p95_deviation_m: float
    mean_time_s: float
    target_lost_frames: int


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95% by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def totals(results: Sequence[LandingResult]) -> Totals:
    """Compute the figures of a set of landings."""
    devs = sorted(r.deviation_m for r in results if r.landed)
    times = [r.time_s for r in results if r.landed]
    inside = sum(r.inside_target for r in results)
    n = len(results)
    nan = math.nan
    return Totals(
        runs=n,
        landed=len(devs),
        inside_target=inside,
        success_rate=inside / n if n else nan,
        ci95=wilson_interval(inside, n),
        mean_deviation_m=statistics.fmean(devs) if devs else nan,
        median_deviation_m=statistics.median(devs) if devs else nan,
        p95_deviation_m=devs[max(0, math.ceil(0.95 * len(devs)) - 1)] if devs else nan,
        mean_time_s=statistics.fmean(times) if times else nan,
        target_lost_frames=sum(r.target_lost_frames for r in results),
    )


def record_totals(records: Sequence[Record]) -> Totals:
    """`totals` over the landings, with the error records counted as runs."""
    t = totals(landings(records))
    n = len(records)
    if n == t.runs:
        return t
    return dataclasses.replace(
        t,
        runs=n,
        success_rate=t.inside_target / n if n else math.nan,
        ci95=wilson_interval(t.inside_target, n),
    )


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def totals_json(records: Sequence[Record]) -> dict[str, object]:
    """The totals of a set of records, JSON-ready (NaN becomes None).

    ``runs`` counts every record; ``errors`` the error records; the figures of
    `totals` are over the landings, and ``success_rate`` (with its Wilson ``ci95``)
    counts an error as a run that did not land inside the target.
    """
    t = record_totals(records)
    errors = len(records) - len(landings(records))
    return {
        "runs": t.runs,
        "errors": errors,
        "landed": t.landed,
        "inside_target": t.inside_target,
        "success_rate": _finite(t.success_rate),
        "ci95": list(t.ci95),
        "mean_deviation_m": _finite(t.mean_deviation_m),
        "median_deviation_m": _finite(t.median_deviation_m),
        "p95_deviation_m": _finite(t.p95_deviation_m),
        "mean_time_s": _finite(t.mean_time_s),
        "target_lost_frames": t.target_lost_frames,
    }
