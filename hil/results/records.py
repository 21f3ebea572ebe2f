"""The records of a set of runs: a landing (`LandingResult`) or a `RunError`."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

from hil.results.landing import LandingResult

__all__ = ["Record", "RunError", "landings", "run_id"]


@dataclass(frozen=True, slots=True)
class RunError:
    """A run that raised instead of landing or failing to land.

    Attributes:
        scenario: Scenario name.
        seed: Seed.
        policy: Policy spec.
        error: ``ExceptionType: message`` (one line).
        detail: The traceback, for the HTML and JUnit reports.
    """

    scenario: str
    seed: int
    policy: str
    error: str
    detail: str = ""

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict (``error`` marks it as an error record)."""
        return dataclasses.asdict(self)


#: One run's outcome: a landing (inside the target or not) or an error.
Record = LandingResult | RunError


def landings(records: Sequence[Record]) -> list[LandingResult]:
    """The records that are landings (not errors)."""
    return [r for r in records if isinstance(r, LandingResult)]


def run_id(scenario: str, seed: int) -> str:
    """The readable id of one run, e.g. ``linear-seed3``."""
    return f"{scenario}-seed{seed}"
