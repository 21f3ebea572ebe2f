"""The paper's results table and the totals beside it.

The paper reports real landings in groups of 5 runs: "Runs", "Average distance from
the center of the platform", "Landings inside the target". `paper_table` prints the
same columns for any list of landings, and `totals` the figures of a whole set.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Sequence
from dataclasses import dataclass

from hil.land import LandingResult

__all__ = ["Totals", "paper_table", "totals", "wilson_interval"]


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


def paper_table(results: Sequence[LandingResult], group: int = 5) -> str:
    """Format landings as the paper's table, ``group`` runs per row, plus a total row."""
    header = (
        f"{'Runs':>9} | {'Average distance from the center':>33} | {'Landings inside target':>22}"
    )
    lines = [header, "-" * len(header)]

    def row(label: str, chunk: Sequence[LandingResult]) -> str:
        devs = [r.deviation_m for r in chunk if r.landed]
        mean = f"{100 * statistics.fmean(devs):.1f} cm" if devs else "-"
        inside = sum(r.inside_target for r in chunk)
        return f"{label:>9} | {mean:>33} | {f'{inside}/{len(chunk)}':>22}"

    for start in range(0, len(results), group):
        chunk = results[start : start + group]
        lines.append(row(f"{start + 1}-{start + len(chunk)}", chunk))
    lines.append("-" * len(header))
    lines.append(row("total", results))
    return "\n".join(lines)
