"""Metrics over landings, regression suites and the reports that show them.

`hil.report.table` holds the paper's table and the totals; `hil.report.suite` the
suite files, the parallel runner and the results JSON; `hil.report.regress` the
comparison of a candidate with a baseline (scipy); `hil.report.junit` and
`hil.report.html` (with `hil.report.plots`, matplotlib) the reports. Only the light
modules are re-exported here, so that importing this package does not pull in
scipy or matplotlib.
"""

from __future__ import annotations

from hil.report.errors import ReportError, ResultsFormatError, SuiteError
from hil.report.suite import (
    RunError,
    Suite,
    SuiteResults,
    SuiteRun,
    Tolerances,
    load_suite,
    read_results,
    run_suite,
    write_results,
)
from hil.report.table import Totals, paper_table, totals, wilson_interval

__all__ = [
    "ReportError",
    "ResultsFormatError",
    "RunError",
    "Suite",
    "SuiteError",
    "SuiteResults",
    "SuiteRun",
    "Tolerances",
    "Totals",
    "load_suite",
    "paper_table",
    "read_results",
    "run_suite",
    "totals",
    "wilson_interval",
    "write_results",
]
