"""Compare two flight envelopes cell by cell: which cells got worse?

Cells are matched by their (x, y) values; both files must sweep the same two keys.
In each common cell, the success rate is compared with the suites' test
(`hil.report.regress.success_change`: Fisher's exact test, one-sided, with
``max_success_drop``) and the mean deviation with theirs (Mann-Whitney U,
``max_deviation_increase_m``), at the tolerances' ``alpha``. A cell *got worse*
when either regressed; the verdict names each such cell. A drop that is not
significant is printed as such (add seeds to decide it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.report.envelope import EnvelopeResults
from hil.report.errors import EnvelopeError
from hil.report.regress import MetricChange, rank_change, success_change
from hil.results import Tolerances, landings

__all__ = ["CellChange", "EnvelopeComparison", "compare_envelopes", "format_envelope_comparison"]


@dataclass(frozen=True, slots=True)
class CellChange:
    """One cell of both envelopes.

    Attributes:
        label: ``speed_mps=0.4, gust_mps=2``.
        x: The x value.
        y: The y value.
        success: The success rate's change (Fisher).
        deviation: The mean deviation's change (Mann-Whitney).
        base_counts: (inside, runs) of the baseline.
        cand_counts: (inside, runs) of the candidate.
    """

    label: str
    x: float
    y: float
    success: MetricChange
    deviation: MetricChange
    base_counts: tuple[int, int]
    cand_counts: tuple[int, int]

    @property
    def worse(self) -> bool:
        """The success rate or the mean deviation regressed."""
        return self.success.regressed or self.deviation.regressed


@dataclass(frozen=True, slots=True)
class EnvelopeComparison:
    """The outcome of `compare_envelopes`.

    Attributes:
        cells: The common cells, row by row.
        only_in_baseline: Labels of the cells the candidate lacks.
        only_in_candidate: Labels of the cells the baseline lacks.
        alpha: The significance level.
    """

    cells: tuple[CellChange, ...]
    only_in_baseline: tuple[str, ...]
    only_in_candidate: tuple[str, ...]
    alpha: float

    @property
    def worse(self) -> tuple[CellChange, ...]:
        """The cells that got worse."""
        return tuple(c for c in self.cells if c.worse)


def compare_envelopes(
    base: EnvelopeResults, cand: EnvelopeResults, tolerances: Tolerances
) -> EnvelopeComparison:
    """Compare two envelopes cell by cell.

    Args:
        base: The baseline's envelope.
        cand: The candidate's.
        tolerances: ``max_success_drop``, ``max_deviation_increase_m``, ``alpha``.

    Returns:
        Each common cell's changes.

    Raises:
        EnvelopeError: The candidate sweeps other keys than the baseline.
    """
    for which, a, b in (("x", base.x, cand.x), ("y", base.y, cand.y)):
        if a.key != b.key:
            raise EnvelopeError(
                cand.source, f"envelope.{which}.key", f"{a.key!r}, the baseline's", b.key
            )

    def label(x: float, y: float) -> str:
        return f"{base.x.label(x)}, {base.y.label(y)}"

    cells = []
    for (x, y), b_records in base.cells.items():
        c_records = cand.cells.get((x, y))
        if c_records is None:
            continue
        b_dev = [r.deviation_m for r in landings(b_records) if r.landed]
        c_dev = [r.deviation_m for r in landings(c_records) if r.landed]
        cells.append(
            CellChange(
                label(x, y),
                x,
                y,
                success_change(b_records, c_records, tolerances),
                rank_change(
                    "mean_deviation_m",
                    b_dev,
                    c_dev,
                    tolerances.max_deviation_increase_m,
                    tolerances.alpha,
                ),
                (sum(r.inside_target for r in landings(b_records)), len(b_records)),
                (sum(r.inside_target for r in landings(c_records)), len(c_records)),
            )
        )
    return EnvelopeComparison(
        cells=tuple(cells),
        only_in_baseline=tuple(label(*k) for k in base.cells if k not in cand.cells),
        only_in_candidate=tuple(label(*k) for k in cand.cells if k not in base.cells),
        alpha=tolerances.alpha,
    )


def _cm(value: float) -> str:
    return f"{100 * value:.1f}" if math.isfinite(value) else "-"


def _p(m: MetricChange) -> str:
    return f"{m.p_value:.4f}" if m.p_value is not None else "-"


def _verdict(c: CellChange, alpha: float) -> str:
    if c.worse:
        what = [n for n, m in (("success", c.success), ("deviation", c.deviation)) if m.regressed]
        return "WORSE (" + ", ".join(what) + ")"
    drop, more = c.success.worse_by, c.deviation.worse_by
    if (math.isfinite(drop) and drop > c.success.tolerance) or (
        math.isfinite(more) and more > c.deviation.tolerance
    ):
        return f"worse, not significant at {alpha:g}"
    return "ok"


def format_envelope_comparison(cmp: EnvelopeComparison, baseline: str, candidate: str) -> str:
    """The table `hil regress` prints for two envelopes, ending in the verdict.

    Args:
        cmp: The comparison.
        baseline: How to name the baseline (its file).
        candidate: How to name the candidate.

    Returns:
        The lines; the last names every cell that got worse.
    """
    lines = [
        f"hil regress: envelope {baseline} vs {candidate}, {len(cmp.cells)} common cells",
        "",
    ]
    width = max([len("cell"), *(len(c.label) for c in cmp.cells)])
    header = (
        f"{'cell':<{width}} {'baseline':>9} {'candidate':>9} {'p':>7} "
        f"{'mean dev cm':>15} {'p':>7}  verdict"
    )
    lines += [header, "-" * len(header)]
    for c in cmp.cells:
        (k1, n1), (k2, n2) = c.base_counts, c.cand_counts
        dev = f"{_cm(c.deviation.baseline)} -> {_cm(c.deviation.candidate)}"
        lines.append(
            f"{c.label:<{width}} {f'{k1}/{n1}':>9} {f'{k2}/{n2}':>9} {_p(c.success):>7} "
            f"{dev:>15} {_p(c.deviation):>7}  {_verdict(c, cmp.alpha)}"
        )
    if cmp.only_in_baseline or cmp.only_in_candidate:
        lines += [
            "",
            f"cells only in the baseline: {len(cmp.only_in_baseline)}, "
            f"only in the candidate: {len(cmp.only_in_candidate)}",
        ]
    worse = cmp.worse
    if worse:
        names = "; ".join(c.label for c in worse)
        lines.append(f"verdict: REGRESSION in {len(worse)} cell(s): {names}")
    else:
        lines.append("verdict: no cell worse beyond the tolerances")
    return "\n".join(lines)
