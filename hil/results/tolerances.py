"""How much worse a candidate may be: `Tolerances`, and the checks of their values.

The suite file's ``[tolerances]`` table and the results file's
``suite.tolerances`` object both go through `TOLERANCE_KEYS`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from hil.results.values import BadValueError, is_number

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


def _fraction(value: Any) -> float:
    if not is_number(value) or not 0.0 <= value <= 1.0:
        raise BadValueError("a number in [0, 1]")
    return float(value)


def _nonnegative(value: Any) -> float:
    if not is_number(value) or not math.isfinite(value) or value < 0:
        raise BadValueError("a number >= 0")
    return float(value)


def _count(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise BadValueError("an integer >= 0")
    return value


def _alpha(value: Any) -> float:
    if not is_number(value) or not 0.0 < value < 1.0:
        raise BadValueError("a number in (0, 1)")
    return float(value)


#: The check of each tolerance key (raises `hil.results.values.BadValueError`).
TOLERANCE_KEYS: dict[str, Callable[[Any], Any]] = {
    "min_success_rate": _fraction,
    "max_success_drop": _fraction,
    "max_deviation_increase_m": _nonnegative,
    "max_time_increase_s": _nonnegative,
    "max_new_errors": _count,
    "alpha": _alpha,
}
