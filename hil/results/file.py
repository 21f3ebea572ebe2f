"""The results file of a suite run (``hil suite --json``): written and read back.

The document is ``{"format": "hil-suite", "format_version": 1, "suite": {...},
"totals": {...}, "scenarios": {name: {...}}, "wall_s", "jobs", "results": [...]}``;
each result is a `LandingResult` or a `RunError` as JSON. `results_json` takes any
object shaped like `hil.report.runner.SuiteRun` (`SuiteRunLike`), so that this
module sits below the suite runner.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from hil.results.errors import ResultsFormatError
from hil.results.landing import LandingResult
from hil.results.records import Record, RunError
from hil.results.tolerances import TOLERANCE_KEYS, Tolerances
from hil.results.totals import totals_json
from hil.tomltable import check_value, is_number

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "SuiteLike",
    "SuiteResults",
    "SuiteRunLike",
    "read_results",
    "record_from_json",
    "results_json",
    "write_results",
]

#: ``format`` and ``format_version`` of the results file.
FORMAT = "hil-suite"
FORMAT_VERSION = 1


class _Named(Protocol):
    @property
    def name(self) -> str: ...


class SuiteLike(Protocol):
    """What the results file needs of a suite (`hil.report.suite.Suite`)."""

    @property
    def scenarios(self) -> Sequence[_Named]:
        """The scenarios, in file order."""
        ...

    def to_json(self) -> dict[str, object]:
        """The suite's settings as recorded in the results file."""
        ...


class SuiteRunLike(Protocol):
    """What the results file needs of a run (`hil.report.runner.SuiteRun`)."""

    @property
    def suite(self) -> SuiteLike:
        """The suite that ran."""
        ...

    @property
    def records(self) -> Sequence[Record]:
        """One record per job, in job order."""
        ...

    @property
    def wall_s(self) -> float:
        """Wall-clock duration."""
        ...

    @property
    def jobs(self) -> int:
        """Worker processes used."""
        ...


def results_json(run: SuiteRunLike) -> dict[str, object]:
    """The ``hil suite --json`` document of a run."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "suite": run.suite.to_json(),
        "totals": totals_json(run.records),
        "scenarios": {
            s.name: totals_json([r for r in run.records if r.scenario == s.name])
            for s in run.suite.scenarios
        },
        "wall_s": run.wall_s,
        "jobs": run.jobs,
        "results": [r.to_json() for r in run.records],
    }


def write_results(path: str | os.PathLike[str], run: SuiteRunLike) -> None:
    """Write the results JSON of a run (overwrites: it is an output, like a report)."""
    Path(path).write_text(json.dumps(results_json(run), indent=1, sort_keys=True) + "\n")


@dataclass(frozen=True, slots=True)
class SuiteResults:
    """A results file read back.

    Attributes:
        source: The file.
        suite: Its ``suite`` object, as written.
        tolerances: Its suite's tolerances (defaults where absent).
        records: The runs, in file order.
    """

    source: str
    suite: dict[str, Any]
    tolerances: Tolerances
    records: tuple[Record, ...]


_LANDING_FIELDS = {f.name: f for f in dataclasses.fields(LandingResult)}
#: Fields a results file of an earlier release lacks: their defaults stand in (an
#: unknown excursion is NaN, not a fly-away).
_LATER_FIELDS = {
    "version",
    "detector",
    "first_seen_s",
    "first_seen_distance_m",
    "excursion_m",
    "fly_away",
    "end_distance_m",
    "estimate_error_m",
}
_FLOAT_FIELDS = {
    "deviation_m",
    "dx_m",
    "dy_m",
    "time_s",
    "wall_s",
    "first_seen_s",
    "first_seen_distance_m",
    "excursion_m",
    "end_distance_m",
    "estimate_error_m",
}
_INT_FIELDS = {"seed", "frames_processed", "target_lost_frames", "bbox_rejected"}
_BOOL_FIELDS = {"landed", "inside_target", "on_platform", "fly_away"}


def record_from_json(source: str, i: int, raw: Any, *, at: str = "results") -> Record:
    """One record of a results file (a landing or an error record), checked.

    Args:
        source: The file (for the message).
        i: Its index in the list.
        raw: The parsed JSON value.
        at: The list's key, for the message.

    Returns:
        The record.

    Raises:
        ResultsFormatError: Not a record of this format.
    """
    key = f"{at}[{i}]"
    if not isinstance(raw, dict):
        raise ResultsFormatError(source, key, "an object", raw)
    if "error" in raw:
        try:
            return RunError(
                scenario=str(raw["scenario"]),
                seed=int(raw["seed"]),
                policy=str(raw.get("policy", "")),
                error=str(raw["error"]),
                detail=str(raw.get("detail", "")),
            )
        except (KeyError, TypeError, ValueError):
            raise ResultsFormatError(
                source, key, "an error record with scenario, seed and error", raw
            ) from None
    values: dict[str, Any] = {}
    for name in _LANDING_FIELDS:
        if name not in raw:
            if name in _LATER_FIELDS:  # written by later releases
                continue
            raise ResultsFormatError(
                source, f"{key}.{name}", "a value", None, found_text="no such key"
            )
        value = raw[name]
        ok: bool
        if name in _FLOAT_FIELDS:
            ok = value is None or is_number(value)
            value = math.nan if value is None else value
        elif name in _INT_FIELDS:
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif name in _BOOL_FIELDS:
            ok = isinstance(value, bool)
        else:
            ok = isinstance(value, str)
        if not ok:
            raise ResultsFormatError(source, f"{key}.{name}", "a value of the right type", value)
        values[name] = float(value) if name in _FLOAT_FIELDS else value
    return LandingResult(**values)


def read_results(path: str | os.PathLike[str]) -> SuiteResults:
    """Read a ``hil suite --json`` file.

    Args:
        path: The file.

    Returns:
        Its records and tolerances.

    Raises:
        ResultsFormatError: Not JSON, another format or format version, or a bad
            record.
        OSError: The file cannot be read.
    """
    source = str(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ResultsFormatError(
            source, f"line {exc.lineno}, column {exc.colno}", "JSON", exc.msg, found_text=exc.msg
        ) from None
    except UnicodeDecodeError as exc:
        raise ResultsFormatError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    if not isinstance(doc, dict):
        raise ResultsFormatError(source, "", f"a {FORMAT!r} object", type(doc).__name__)
    if doc.get("format") != FORMAT:
        raise ResultsFormatError(source, "format", repr(FORMAT), doc.get("format"))
    if doc.get("format_version") != FORMAT_VERSION:
        raise ResultsFormatError(
            source, "format_version", str(FORMAT_VERSION), doc.get("format_version")
        )
    suite = doc.get("suite", {})
    if not isinstance(suite, dict):
        raise ResultsFormatError(source, "suite", "an object", suite)
    raw_tol = suite.get("tolerances", {})
    tolerances: dict[str, Any] = {}
    if isinstance(raw_tol, dict):
        for tkey, traw in raw_tol.items():
            checker = TOLERANCE_KEYS.get(tkey)
            if checker is None:
                continue  # a newer writer's tolerance: this reader does not apply it
            key = f"suite.tolerances.{tkey}"
            tolerances[tkey] = check_value(source, key, traw, checker, ResultsFormatError)
    results = doc.get("results")
    if not isinstance(results, list):
        raise ResultsFormatError(source, "results", "a list of run records", results)
    records = tuple(record_from_json(source, i, r) for i, r in enumerate(results))
    return SuiteResults(source, suite, Tolerances(**tolerances), records)
