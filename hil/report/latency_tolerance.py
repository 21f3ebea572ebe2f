"""The latency a controller tolerates, from an envelope's landings (``hil budget --tolerance``).

An envelope over ``[pipeline] process_latency_ms`` × ``[pipeline] processed_fps``
(``fixtures/envelopes/latency-fps.toml``) holds, per latency and frame rate, the
share of landings inside the target. At one frame rate, the **tolerated latency** is
the largest swept latency up to which every cell's landing rate stays at or above the
floor (the release suite's 90 % unless the envelope's ``[tolerances]
min_success_rate`` says another): the first cell below the floor ends it, so a lucky
cell past a failing one does not count. A run's measured p99 end to end is then
judged against it: the margin is tolerated − p99, and it passes when p99 < tolerated.

The true limit lies between the tolerated latency and the next one swept, so the
margin is conservative by up to one grid step; when every swept latency holds, the
tolerance is at least the largest swept (``beyond`` set).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hil.errors import UsageError
from hil.report.envelope import EnvelopeResults
from hil.results import record_totals

__all__ = [
    "DEFAULT_FLOOR",
    "FPS_KEY",
    "LATENCY_KEY",
    "LatencyTolerance",
    "ToleranceVerdict",
    "judge_tolerance",
    "latency_tolerance",
]

#: The release suite's floor (fixtures/suites/release.toml's ``min_success_rate``).
DEFAULT_FLOOR = 0.9
LATENCY_KEY = "[pipeline] process_latency_ms"
FPS_KEY = "[pipeline] processed_fps"


@dataclass(frozen=True, slots=True)
class LatencyTolerance:
    """The latencies one frame rate's row of an envelope holds.

    Attributes:
        source: The envelope results file.
        fps: The frame rate of the row.
        floor: The landing rate that must hold.
        latencies_ms: The swept latencies, ascending.
        inside: Landings inside the target per latency.
        runs: Runs per latency.
        tolerated_ms: The largest latency up to which every cell holds the floor;
            None when the smallest already falls below it.
        beyond: Every swept latency holds: the tolerance is at least ``tolerated_ms``.
    """

    source: str
    fps: float
    floor: float
    latencies_ms: tuple[float, ...]
    inside: tuple[int, ...]
    runs: tuple[int, ...]
    tolerated_ms: float | None
    beyond: bool

    def to_json(self) -> dict[str, object]:
        """The row and its tolerance, as ``hil budget --json`` prints them."""
        return {
            "envelope": self.source,
            "fps": self.fps,
            "floor": self.floor,
            "cells": [
                {"latency_ms": lat, "inside_target": k, "runs": n}
                for lat, k, n in zip(self.latencies_ms, self.inside, self.runs, strict=True)
            ],
            "tolerated_ms": self.tolerated_ms,
            "at_least": self.beyond,
        }


@dataclass(frozen=True, slots=True)
class ToleranceVerdict:
    """A run's p99 end to end against the tolerated latency.

    Attributes:
        tolerance: The envelope's row.
        p99_ms: The run's measured p99 end to end.
        margin_ms: ``tolerated_ms - p99_ms``; None without a tolerated latency.
        passed: ``p99_ms < tolerated_ms``.
    """

    tolerance: LatencyTolerance
    p99_ms: float
    margin_ms: float | None
    passed: bool

    def to_json(self) -> dict[str, object]:
        """The verdict, as ``hil budget --json`` prints it."""
        return {
            **self.tolerance.to_json(),
            "p99_ms": self.p99_ms,
            "margin_ms": self.margin_ms,
            "passed": self.passed,
        }


def latency_tolerance(results: EnvelopeResults, fps: float) -> LatencyTolerance:
    """The tolerated latency of ``results`` at ``fps``.

    Raises:
        UsageError: The envelope does not sweep the process latency against the
            processed FPS, or has no row at ``fps``.
    """
    src = results.source
    axes = {results.x.key: results.x, results.y.key: results.y}
    if set(axes) != {LATENCY_KEY, FPS_KEY}:
        raise UsageError(
            f"--tolerance {src}: expected an envelope over {LATENCY_KEY} x {FPS_KEY} "
            f"(fixtures/envelopes/latency-fps.toml), found {results.x.key} x {results.y.key}"
        )
    rates = axes[FPS_KEY].values
    if not any(math.isclose(v, fps) for v in rates):
        shown = ", ".join(f"{v:g}" for v in rates)
        raise UsageError(f"--tolerance {src}: no cells at {fps:g} FPS (it sweeps {shown} FPS)")
    row = next(v for v in rates if math.isclose(v, fps))
    latency_is_x = results.x.key == LATENCY_KEY
    floor = results.tolerances.min_success_rate or DEFAULT_FLOOR
    latencies = tuple(sorted(axes[LATENCY_KEY].values))
    inside, runs = [], []
    for lat in latencies:
        cell = (lat, row) if latency_is_x else (row, lat)
        t = record_totals(results.cells.get((float(cell[0]), float(cell[1])), ()))
        inside.append(t.inside_target)
        runs.append(t.runs)
    tolerated: float | None = None
    for lat, k, n in zip(latencies, inside, runs, strict=True):
        if n == 0 or k / n < floor:
            break
        tolerated = lat
    beyond = tolerated is not None and tolerated == latencies[-1]
    return LatencyTolerance(
        src, float(row), floor, latencies, tuple(inside), tuple(runs), tolerated, beyond
    )


def judge_tolerance(tolerance: LatencyTolerance, p99_ns: int) -> ToleranceVerdict:
    """Judge a run's p99 end to end (ns) against the tolerated latency."""
    p99_ms = p99_ns / 1e6
    if tolerance.tolerated_ms is None:
        return ToleranceVerdict(tolerance, p99_ms, None, False)
    margin = tolerance.tolerated_ms - p99_ms
    return ToleranceVerdict(tolerance, p99_ms, margin, margin > 0)
