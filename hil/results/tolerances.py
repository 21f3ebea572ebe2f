"""How much worse a candidate may be: `Tolerances`, and the checks of their values.

The suite file's ``[tolerances]`` table and the results file's
``suite.tolerances`` object both go through `TOLERANCE_KEYS`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from hil.tomltable import Bound, Checker

__all__ = ["TOLERANCE_BOUNDS", "TOLERANCE_KEYS", "Tolerances"]


@dataclass(frozen=True, slots=True)
class Tolerances:
    """How much worse a candidate may be, and the suite's own floor.

    Attributes:
        min_success_rate: `hil suite` fails when the success rate (landings inside
            the target over runs) is below this.
        max_success_drop: `hil regress` flags a success-rate drop larger than this
            (a fraction, 0.05 = 5 points) when Fisher's exact test finds it
            significant at ``alpha``.
        max_deviation_increase_m: Flags a mean-deviation increase larger than this
            when the Mann-Whitney U test finds the deviations larger at ``alpha``.
        max_time_increase_s: The same for the mean time to land.
        max_new_errors: Flags more than this many extra error records.
        alpha: Significance level of the one-sided tests.
    """

    min_success_rate: float = 0.0
    max_success_drop: float = 0.05
    max_deviation_increase_m: float = 0.02
    max_time_increase_s: float = 2.0
    max_new_errors: int = 0
    alpha: float = 0.05

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict."""
        return dataclasses.asdict(self)


#: The range of each tolerance (docs/suites.md shows this table).
TOLERANCE_BOUNDS: dict[str, Bound] = {
    "min_success_rate": Bound(0.0, 1.0, "", "a fraction"),
    "max_success_drop": Bound(0.0, 1.0, "", "a fraction"),
    "max_deviation_increase_m": Bound(0.0, 100.0, "m", ""),
    "max_time_increase_s": Bound(0.0, 3600.0, "s", "an hour"),
    "max_new_errors": Bound(0, 1_000_000, "", "", integer=True),
    "alpha": Bound(0.0, 1.0, "", "a significance level", lo_open=True, hi_open=True),
}
#: The check of each tolerance key (a `hil.tomltable` checker).
TOLERANCE_KEYS: dict[str, Checker[Any]] = {k: b.check for k, b in TOLERANCE_BOUNDS.items()}
