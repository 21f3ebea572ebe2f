"""Regression suites and the reports that show them.

`hil.report.table` holds the paper's table; `hil.report.suite` the suite model,
`hil.report.suite_file` its TOML file, `hil.report.runner` the parallel runner (with
`hil.report.trace`, what the plots need of each run) and `hil.report.summary` the
text ``hil suite`` prints; `hil.report.regress` the comparison of a candidate with a
baseline (scipy); `hil.report.junit` and `hil.report.html` (with
`hil.report.plots`, matplotlib) the reports. The records, totals and results files
they work on are `hil.results`. Only the light modules are re-exported here, so
that importing this package does not pull in scipy or matplotlib.
"""

from __future__ import annotations

from hil.report.errors import ReportError, SuiteError
from hil.report.runner import SuiteRun, run_suite
from hil.report.suite import Suite
from hil.report.suite_file import load_suite
from hil.report.table import paper_table

__all__ = [
    "ReportError",
    "Suite",
    "SuiteError",
    "SuiteRun",
    "load_suite",
    "paper_table",
    "run_suite",
]
