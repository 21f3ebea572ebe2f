"""Flight envelopes: where does the controller still land? A grid of two scenario numbers.

An envelope file (TOML; every key but ``scenario``, ``[x]`` and ``[y]`` optional)::

    name = "speed-gust"                # default: the file's stem
    description = "platform speed x gusts"
    scenario = "linear"                # a built-in name or a .toml path (relative to this file)
    seeds = 5                          # per cell: a count N (1..N) or a list, as in suites
    policy = "baseline"                # as in suites
    detector = "hsv"
    geometry = "linear"

    [x]                                # the columns
    key = "[platform] speed_mps"       # a key of `hil.sim.scenario.SWEEP_KEYS`
    values = [0.0, 0.4, 0.8, 1.2]

    [y]                                # the rows
    key = "[wind] gust_mps"
    from = 0.0                         # or evenly spaced: from, to, steps
    to = 3.0
    steps = 4

    [tolerances]                       # `hil regress`, cell by cell (as in suites)
    max_success_drop = 0.05
    alpha = 0.05

Each cell is the scenario with the two numbers set (`override_scenario`), flown
with the same seeds as every other cell; all cells x seeds are one suite
(`to_suite`) that `hil.report.runner.run_suite` runs on its pool, so records come
back in cell order, then seed order, for any ``jobs``. A value outside its key's
scenario bound, a key that is not a scenario number, or any other problem is one
`EnvelopeError` line.

Per cell, `cell_json` gives the suite totals (success rate inside the 60x60 cm
target with its Wilson 95 % interval) and the mean deviation's Student-t 95 %
interval. The results file is ``{"format": "hil-envelope", "format_version": 1,
"envelope", "cells", "totals", "wall_s", "jobs", "results"}``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.report.errors import EnvelopeError
from hil.report.runner import SuiteRun
from hil.report.suite import GEOMETRIES, Suite
from hil.report.suite_file import check_detector_key, check_policy, check_seeds, is_bare_name
from hil.results import Record, Tolerances, landings, totals_json
from hil.results.file import record_from_json
from hil.results.tolerances import TOLERANCE_KEYS
from hil.sim.errors import ScenarioError
from hil.sim.scenario import SWEEP_KEYS, Scenario, load_scenario, override_scenario
from hil.tomlfile import parse_toml, read_toml_bytes
from hil.tomltable import BadValueError, Bound, Checker, choice, read_table, sub_table, text

__all__ = [
    "ENVELOPE_BOUNDS",
    "FORMAT",
    "FORMAT_VERSION",
    "Axis",
    "Cell",
    "Envelope",
    "EnvelopeResults",
    "cell_json",
    "deviation_interval",
    "envelope_json",
    "envelope_results",
    "load_envelope",
    "parse_envelope",
    "read_envelope",
    "write_envelope",
]

#: ``format`` and ``format_version`` of the results file.
FORMAT = "hil-envelope"
FORMAT_VERSION = 1

#: The range of each count of an envelope file (docs/envelope.md shows this table).
ENVELOPE_BOUNDS: dict[str, Bound] = {
    "[x], [y] values: length": Bound(1, 100, "values", "", integer=True),
    "[x], [y] steps": Bound(1, 100, "values", "", integer=True),
}
_LENGTH = ENVELOPE_BOUNDS["[x], [y] values: length"]
_STEPS = ENVELOPE_BOUNDS["[x], [y] steps"]
_KEY_WORDS = "a scenario number, one of " + ", ".join(repr(k) for k in SWEEP_KEYS)


@dataclass(frozen=True, slots=True)
class Axis:
    """One swept scenario number.

    Attributes:
        key: A key of `SWEEP_KEYS`, e.g. ``[platform] speed_mps``.
        values: Its values, in order.
    """

    key: str
    values: tuple[float, ...]

    @property
    def name(self) -> str:
        """The short name cells carry: ``speed_mps``, ``start_m.z``."""
        return self.key.partition("] ")[2].replace(" ", ".")

    @property
    def unit(self) -> str:
        """The key's unit (empty for a plain number)."""
        return SWEEP_KEYS[self.key].unit

    def label(self, value: float) -> str:
        """``speed_mps=0.4``."""
        return f"{self.name}={value:g}"

    def to_json(self) -> dict[str, object]:
        """The axis as the results file records it."""
        return {"key": self.key, "values": list(self.values), "unit": self.unit}


@dataclass(frozen=True, slots=True)
class Cell:
    """One grid cell: the scenario with both numbers set.

    Attributes:
        i: Column (index into the x values).
        j: Row (index into the y values).
        x: The x value.
        y: The y value.
        scenario: The scenario, named ``<base>@<x label>,<y label>``.
    """

    i: int
    j: int
    x: float
    y: float
    scenario: Scenario


@dataclass(frozen=True, slots=True)
class Envelope:
    """A parsed envelope file.

    Attributes:
        name: Envelope name.
        source: The file it came from.
        scenario: The base scenario.
        scenario_spec: How the file names it.
        x: The columns' number.
        y: The rows' number.
        seeds: The seeds of every cell.
        description: Free text.
        policy: Policy spec.
        detector: Detector spec.
        geometry: Geometry model.
        tolerances: The thresholds of `hil regress`.
    """

    name: str
    source: str
    scenario: Scenario
    scenario_spec: str
    x: Axis
    y: Axis
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    description: str = ""
    policy: str = DEFAULT_POLICY
    detector: str = DEFAULT_DETECTOR
    geometry: str = DEFAULT_GEOMETRY
    tolerances: Tolerances = field(default_factory=Tolerances)

    def cells(self) -> list[Cell]:
        """Every cell, row by row (y order), then column (x order)."""
        out = []
        for j, yv in enumerate(self.y.values):
            for i, xv in enumerate(self.x.values):
                scenario = override_scenario(self.scenario, self.x.key, xv)
                scenario = override_scenario(scenario, self.y.key, yv)
                name = f"{self.scenario.name}@{self.x.label(xv)},{self.y.label(yv)}"
                out.append(Cell(i, j, xv, yv, dataclasses.replace(scenario, name=name)))
        return out

    def to_suite(self) -> Suite:
        """The cells x seeds as one suite, for `hil.report.runner.run_suite`."""
        cells = self.cells()
        return Suite(
            name=self.name,
            source=self.source,
            scenarios=tuple(c.scenario for c in cells),
            scenario_specs=tuple(c.scenario.name for c in cells),
            seeds=self.seeds,
            description=self.description,
            policy=self.policy,
            detector=self.detector,
            geometry=self.geometry,
            tolerances=self.tolerances,
        )

    def with_seeds(self, count: int) -> Envelope:
        """The same envelope with seeds 1..count."""
        return dataclasses.replace(self, seeds=tuple(range(1, count + 1)))

    def with_policy(self, spec: str) -> Envelope:
        """The same envelope with another policy (checked as a suite's)."""
        return dataclasses.replace(self, policy=self.to_suite().with_policy(spec).policy)

    def with_detector(self, spec: str) -> Envelope:
        """The same envelope with another detector (checked as a suite's)."""
        return dataclasses.replace(self, detector=self.to_suite().with_detector(spec).detector)

    def to_json(self) -> dict[str, object]:
        """The envelope's settings as recorded in the results file."""
        return {
            "name": self.name,
            "source": self.source,
            "description": self.description,
            "scenario": self.scenario.name,
            "scenario_spec": self.scenario_spec,
            "x": self.x.to_json(),
            "y": self.y.to_json(),
            "seeds": list(self.seeds),
            "policy": self.policy,
            "detector": self.detector,
            "geometry": self.geometry,
            "tolerances": self.tolerances.to_json(),
        }


# --- the file ------------------------------------------------------------------------


def _axis(source: str, doc: dict[str, Any], which: str) -> Axis:
    table = sub_table(source, doc, which, EnvelopeError)
    fields: dict[str, Checker[Any]] = {
        "key": text(nonempty=True),
        "values": lambda v: v,  # checked below, against the key's bound
        "from": lambda v: v,
        "to": lambda v: v,
        "steps": _STEPS.check,
    }
    values = read_table(source, which, table, fields, EnvelopeError)
    if "key" not in values:
        raise EnvelopeError(source, f"[{which}] key", _KEY_WORDS, None, found_text="no key")
    key = values["key"]
    bound = SWEEP_KEYS.get(key)
    if bound is None:
        raise EnvelopeError(source, f"[{which}] key", _KEY_WORDS, key)
    expected = f"{bound.expected} ({key})"
    if "values" in values:
        if {"from", "to", "steps"} & values.keys():
            raise EnvelopeError(
                source, f"[{which}]", "values, or from, to and steps", sorted(values)
            )
        raw = values["values"]
        if not isinstance(raw, list) or not _LENGTH.contains(len(raw)):
            raise EnvelopeError(
                source, f"[{which}] values", f"a list of 1 to {int(_LENGTH.hi)} numbers", raw
            )
        points = list(raw)
    else:
        for name in ("from", "to", "steps"):
            if name not in values:
                raise EnvelopeError(
                    source,
                    f"[{which}] {name}",
                    "values, or from, to and steps",
                    None,
                    found_text=f"no {name}",
                )
        n = values["steps"]
        lo, hi = values["from"], values["to"]
        for name, v in (("from", lo), ("to", hi)):
            if not bound.contains(v):
                raise EnvelopeError(source, f"[{which}] {name}", expected, v)
        points = [lo + (hi - lo) * k / (n - 1) if n > 1 else lo for k in range(n)]
        # 12 figures: 0.1 * 3 is 0.3 in the cells' names and in the JSON.
        points = [round(p) if bound.integer else float(f"{p:.12g}") for p in points]
    for k, v in enumerate(points):
        if not bound.contains(v):
            raise EnvelopeError(source, f"[{which}] values[{k}]", expected, v)
    checked = tuple(bound.check(v) for v in points)
    if len(set(checked)) != len(checked):
        raise EnvelopeError(source, f"[{which}] values", "distinct values", list(checked))
    return Axis(key, checked)


_TOP_KEYS: dict[str, Checker[Any]] = {
    "name": text(nonempty=True),
    "description": text(),
    "scenario": text(nonempty=True, expected="a built-in scenario name or a .toml path"),
    "seeds": check_seeds,
    "policy": check_policy,
    "detector": text(nonempty=True, expected="a detector spec: hsv, a plugin or a PATH.onnx"),
    "geometry": choice(GEOMETRIES),
}


def _scenario(source: str, base: Path, spec: str) -> Scenario:
    try:
        return load_scenario(spec if is_bare_name(spec) else base / spec)
    except ScenarioError as exc:
        text = f"{exc.source}: {exc.key}: " if exc.key else ""
        raise EnvelopeError(
            source,
            "scenario",
            exc.expected if not exc.key else "a valid scenario",
            spec,
            found_text=f"{text}{exc.found_text}" if exc.key else None,
        ) from None


def parse_envelope(
    text_: str, source: str = "<string>", base: Path | None = None, default_name: str = "envelope"
) -> Envelope:
    """Parse the TOML text of an envelope and load its scenario.

    Args:
        text_: The file's contents.
        source: Where it came from, for error messages.
        base: Directory a relative scenario or detector path starts from (default: cwd).
        default_name: The name when the text sets none.

    Returns:
        The envelope.

    Raises:
        EnvelopeError: Bad TOML, an unknown key, a bad value, a grid key that is not a
            scenario number or a value outside its bound, a scenario that does not load.
    """
    doc = parse_toml(text_, source, EnvelopeError)
    base = base or Path.cwd()

    def read_tolerances(raw: Any) -> dict[str, Any]:
        table = sub_table(source, doc, "tolerances", EnvelopeError)
        return read_table(source, "tolerances", table, TOLERANCE_KEYS, EnvelopeError)

    known = "one of the keys " + ", ".join(sorted(_TOP_KEYS)) + " or [x], [y], [tolerances]"
    fields = {**_TOP_KEYS, "tolerances": read_tolerances}
    values = read_table(
        source, None, doc, fields, EnvelopeError, known=known, skip=("x", "y"), unknown_tables=True
    )
    if "scenario" not in values:
        raise EnvelopeError(
            source,
            "scenario",
            "a built-in scenario name or a .toml path",
            None,
            found_text="no scenario key",
        )
    x, y = _axis(source, doc, "x"), _axis(source, doc, "y")
    if x.key == y.key:
        raise EnvelopeError(source, "[y] key", f"a key other than [x]'s ({x.key})", y.key)
    spec = values.pop("scenario")
    scenario = _scenario(source, base, spec)
    if "detector" in values:
        values["detector"] = check_detector_key(source, base, values["detector"], EnvelopeError)
    tolerances = values.pop("tolerances", {})
    return Envelope(
        name=values.pop("name", default_name),
        source=source,
        scenario=scenario,
        scenario_spec=spec,
        x=x,
        y=y,
        tolerances=Tolerances(**tolerances),
        **values,
    )


def load_envelope(path: str | os.PathLike[str]) -> Envelope:
    """Load an envelope file.

    Args:
        path: The ``.toml`` file.

    Returns:
        The envelope; a relative scenario path is resolved against its directory.

    Raises:
        EnvelopeError: Missing file or a bad envelope (see `parse_envelope`).
    """
    p = Path(path)
    source = str(p)
    if not p.is_file():
        what = "no such file" if not p.exists() else "not a file"
        raise EnvelopeError(source, "", "an envelope .toml file", source, found_text=what)
    try:
        data = read_toml_bytes(p, EnvelopeError).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise EnvelopeError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_envelope(data, source, p.resolve().parent, p.stem)


# --- the figures and the results file --------------------------------------------------


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def deviation_interval(deviations: Sequence[float]) -> tuple[float, float] | None:
    """Student-t 95 % interval of the mean deviation; None with fewer than 2 touchdowns.

    Args:
        deviations: The touchdowns' deviations, m.

    Returns:
        (low, high), m, the low end at least 0.
    """
    n = len(deviations)
    if n < 2:
        return None
    from scipy import stats  # type: ignore[import-untyped]

    mean = statistics.fmean(deviations)
    half = float(stats.t.ppf(0.975, n - 1)) * statistics.stdev(deviations) / math.sqrt(n)
    return (max(0.0, mean - half), mean + half)


def cell_json(
    cell_i: int, cell_j: int, x: float, y: float, name: str, records: Sequence[Record]
) -> dict[str, object]:
    """One cell of the results file: where it is, and its suite totals.

    ``ci95`` is the success rate's Wilson 95 % interval, ``deviation_ci95`` the mean
    deviation's Student-t 95 % interval (null with fewer than two touchdowns).
    """
    devs = [r.deviation_m for r in landings(records) if r.landed]
    interval = deviation_interval(devs)
    return {
        "i": cell_i,
        "j": cell_j,
        "x": x,
        "y": y,
        "scenario": name,
        **totals_json(records),
        "deviation_ci95": list(interval) if interval is not None else None,
    }


def envelope_json(envelope: Envelope, run: SuiteRun) -> dict[str, object]:
    """The ``hil envelope --json`` document of a run of ``envelope.to_suite()``."""
    per = len(envelope.seeds)
    cells = []
    for k, cell in enumerate(envelope.cells()):
        records = run.records[k * per : (k + 1) * per]
        cells.append(cell_json(cell.i, cell.j, cell.x, cell.y, cell.scenario.name, records))
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "envelope": envelope.to_json(),
        "cells": cells,
        "totals": totals_json(run.records),
        "wall_s": run.wall_s,
        "jobs": run.jobs,
        "results": [r.to_json() for r in run.records],
    }


def write_envelope(path: str | os.PathLike[str], doc: dict[str, object]) -> None:
    """Write an envelope results document (overwrites: it is an output)."""
    Path(path).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")


@dataclass(frozen=True, slots=True)
class EnvelopeResults:
    """An envelope results file read back.

    Attributes:
        source: The file.
        envelope: Its ``envelope`` object, as written.
        x: The columns' axis.
        y: The rows' axis.
        tolerances: Its tolerances (defaults where absent).
        cells: Per (x, y) value pair, that cell's records.
    """

    source: str
    envelope: dict[str, Any]
    x: Axis
    y: Axis
    tolerances: Tolerances
    cells: dict[tuple[float, float], tuple[Record, ...]]


def _read_axis(source: str, env: dict[str, Any], which: str) -> Axis:
    raw = env.get(which)
    ok = (
        isinstance(raw, dict)
        and raw.get("key") in SWEEP_KEYS
        and isinstance(raw.get("values"), list)
        and all(SWEEP_KEYS[raw["key"]].contains(v) for v in raw["values"])
    )
    if not ok or not isinstance(raw, dict):
        raise EnvelopeError(source, f"envelope.{which}", "a key and its values", raw)
    return Axis(raw["key"], tuple(raw["values"]))


def read_envelope(path: str | os.PathLike[str]) -> EnvelopeResults:
    """Read a ``hil envelope --json`` file.

    Args:
        path: The file.

    Returns:
        Its axes, tolerances and each cell's records.

    Raises:
        EnvelopeError: Not JSON, another format or version, or a bad cell or record.
        ResultsFormatError: A bad record.
        OSError: The file cannot be read.
    """
    source = str(path)
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise EnvelopeError(source, "", "JSON", None, found_text=str(exc)) from None
    return envelope_results(doc, source)


def envelope_results(doc: Any, source: str) -> EnvelopeResults:
    """An envelope results document (`envelope_json`, or a file's JSON), checked.

    Args:
        doc: The document.
        source: Where it came from, for the messages.

    Returns:
        Its axes, tolerances and each cell's records.

    Raises:
        EnvelopeError: Another format or version, or a bad cell.
        ResultsFormatError: A bad record.
    """
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise EnvelopeError(source, "format", repr(FORMAT), found)
    if doc.get("format_version") != FORMAT_VERSION:
        raise EnvelopeError(
            source, "format_version", str(FORMAT_VERSION), doc.get("format_version")
        )
    env = doc.get("envelope")
    if not isinstance(env, dict):
        raise EnvelopeError(source, "envelope", "an object", env)
    x, y = _read_axis(source, env, "x"), _read_axis(source, env, "y")
    tol_raw = env.get("tolerances", {})
    tolerances: dict[str, Any] = {}
    if isinstance(tol_raw, dict):
        for key, raw in tol_raw.items():
            checker = TOLERANCE_KEYS.get(key)
            if checker is None:
                continue
            try:
                tolerances[key] = checker(raw)
            except BadValueError as bad:
                raise EnvelopeError(
                    source, f"envelope.tolerances.{key}", bad.expected, raw
                ) from None
    results = doc.get("results")
    if not isinstance(results, list):
        raise EnvelopeError(source, "results", "a list of run records", results)
    records = [record_from_json(source, i, r) for i, r in enumerate(results)]
    cells_raw = doc.get("cells")
    if not isinstance(cells_raw, list):
        raise EnvelopeError(source, "cells", "a list of cells", cells_raw)
    cells: dict[tuple[float, float], tuple[Record, ...]] = {}
    for k, c in enumerate(cells_raw):
        if not (isinstance(c, dict) and isinstance(c.get("scenario"), str)):
            raise EnvelopeError(source, f"cells[{k}]", "a cell with x, y and scenario", c)
        if c.get("x") not in x.values or c.get("y") not in y.values:
            raise EnvelopeError(source, f"cells[{k}]", "x and y among the axes' values", c)
        mine = tuple(r for r in records if r.scenario == c["scenario"])
        cells[(float(c["x"]), float(c["y"]))] = mine
    return EnvelopeResults(source, env, x, y, Tolerances(**tolerances), cells)
