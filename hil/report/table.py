"""The paper's results table.

The paper reports real landings in groups of 5 runs: "Runs", "Average distance from
the center of the platform", "Landings inside the target". `paper_table` prints the
same columns for any list of landings (the figures of a whole set are
`hil.results.totals`).
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence

from hil.results import LandingResult

__all__ = ["paper_table"]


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
