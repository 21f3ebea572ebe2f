"""The results of landings and suites: records, totals, tolerances and the results file.

`hil.results.landing` holds `LandingResult` (``hil land --json``);
`hil.results.records` the records of a suite (a landing or a `RunError`);
`hil.results.totals` the figures over them; `hil.results.tolerances` the verdict's
thresholds; `hil.results.file` the ``hil suite --json`` file, written and read back.
This package sits below `hil.land`, `hil.report`, `hil.up` and `hil.cli`, and
imports none of them.
"""

from __future__ import annotations

from hil.results.errors import ResultsFormatError
from hil.results.file import (
    FORMAT,
    FORMAT_VERSION,
    SuiteResults,
    read_results,
    results_json,
    write_results,
)
from hil.results.landing import FLY_AWAY_M, LandingResult, is_fly_away
from hil.results.records import Record, RunError, landings, run_id
from hil.results.tolerances import Tolerances
from hil.results.totals import Totals, record_totals, totals, totals_json, wilson_interval

__all__ = [
    "FLY_AWAY_M",
    "FORMAT",
    "FORMAT_VERSION",
    "LandingResult",
    "Record",
    "ResultsFormatError",
    "RunError",
    "SuiteResults",
    "Tolerances",
    "Totals",
    "is_fly_away",
    "landings",
    "read_results",
    "record_totals",
    "results_json",
    "run_id",
    "totals",
    "totals_json",
    "wilson_interval",
    "write_results",
]
