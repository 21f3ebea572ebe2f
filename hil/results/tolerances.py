"""How much worse a candidate may be: `Tolerances`, and the checks of their values.

The suite file's ``[tolerances]`` table and the results file's
``suite.tolerances`` object both go through `TOLERANCE_KEYS`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from hil.tomltable import Checker, integer, number

__all__ = ["TOLERANCE_KEYS", "Tolerances"]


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


#: The check of each tolerance key (a `hil.tomltable` checker).
TOLERANCE_KEYS: dict[str, Checker[Any]] = {
    "min_success_rate": number(0.0, 1.0),
    "max_success_drop": number(0.0, 1.0),
    "max_deviation_increase_m": number(0.0),
    "max_time_increase_s": number(0.0),
    "max_new_errors": integer(0),
    "alpha": number(0.0, 1.0, lo_open=True, hi_open=True),
}
