"""``hil budget``: the 8 FPS latency verdict over the stage timings a log carries.

Reads every ``hil_msgs/msg/StageTiming`` message (one per processed frame: stage
names and wall-clock durations) and judges them with `hil.core.budget`. End to end
is, per frame, the sum of its stages; a log whose timings include a ``transport``
or ``apply`` stage (a run over Zenoh, where the bridge stamps when it applied the
command) therefore measures capture → command applied, and a log from an
in-process run measures the runner's own work.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

from hil import topics
from hil.core.budget import BudgetReport, budget_report
from hil.errors import UsageError
from hil.log.reader import open_log
from hil.tomltable import shown

__all__ = ["budget_from_log", "detector_of_log", "parse_duration_ns", "parse_stage_budget"]

_DURATION = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*(ns|us|µs|ms|s)\s*$")
#: The longest stage budget: an hour (a longer one is a typo, and 1e400 s overflows).
MAX_DURATION_NS = 3600 * 10**9
_UNIT_NS = {"ns": 1, "us": 1_000, "µs": 1_000, "ms": 1_000_000, "s": 1_000_000_000}


def parse_duration_ns(text: str) -> int:
    """Parse ``50ms``, ``1.5 ms``, ``800us``, ``0.1s`` into nanoseconds."""
    m = _DURATION.match(text)
    if m is None:
        raise UsageError(f"bad duration {text!r}, expected a number with ns, us, ms or s")
    value = float(m.group(1)) * _UNIT_NS[m.group(2)]
    if not value <= MAX_DURATION_NS:  # also inf: 400 nines overflow a float
        raise UsageError(f"bad duration {shown(text)}, expected at most 3600 s")
    return round(value)


def parse_stage_budget(text: str) -> tuple[str, int]:
    """Parse ``--stage-budget detect=50ms``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise UsageError(f"bad --stage-budget {text!r}, expected STAGE=DURATION, e.g. detect=50ms")
    try:
        return name.strip(), parse_duration_ns(value)
    except UsageError as exc:
        raise UsageError(f"--stage-budget {shown(name.strip())}: {exc}") from None


def budget_from_log(
    path: str | Path, fps: float = 8.0, stage_budgets_ns: Mapping[str, int] | None = None
) -> tuple[BudgetReport, int]:
    """Judge the stage timings recorded in a log.

    Returns:
        The report, and how many malformed timing messages (stage names and
        durations of different lengths, negative durations, messages the log reader
        could not use) were counted and skipped.

    Raises:
        UsageError: The log has no usable stage timings.
    """
    stages: dict[str, list[int]] = {}
    e2e: list[int] = []
    skipped = 0
    with open_log(path) as reader:
        for msg in reader.messages(topics=[topics.STAGE_TIMING]):
            timing = msg.decode()
            durations = [int(d) for d in timing.duration_ns]
            if len(durations) != len(timing.stage) or any(d < 0 for d in durations):
                skipped += 1
                continue
            for name, d in zip(timing.stage, durations, strict=True):
                stages.setdefault(str(name), []).append(d)
            e2e.append(sum(durations))
        # A timing message the reader had to skip (it does not decode) is a frame not
        # judged either: counted, never dropped in silence; so is a damaged part of the
        # file that lost messages (once: how many of them were timings is unknown).
        for problem in reader.problems:
            if problem.topic == topics.STAGE_TIMING:
                skipped += 1 if problem.messages is None else problem.messages
            elif problem.topic is None and problem.messages != 0:
                skipped += 1
    if not e2e:
        raise UsageError(f"{path}: no {topics.STAGE_TIMING} messages to judge")
    unknown = set(stage_budgets_ns or {}) - set(stages)
    if unknown:
        raise UsageError(
            f"--stage-budget names {sorted(unknown)}, but {path} times only {sorted(stages)}"
        )
    return budget_report(stages, e2e, fps, stage_budgets_ns), skipped


def detector_of_log(path: str | Path) -> dict[str, str]:
    """Which detector a recording ran, and on what device (its metadata; docs/decisions.md).

    ``hil land --record`` writes ``detector`` and ``detector_device`` into the ``hil``
    record, ``hil up --record`` a ``hil_detector`` record from the runner's report.

    Returns:
        ``detector``, ``device`` (and ``device_note`` when known); empty for a log
        that says neither (older recordings, field logs).
    """
    with open_log(path) as reader:
        live = reader.metadata.get("hil_detector", {})
        own = reader.metadata.get("hil", {})
    if live.get("detector"):
        found = {"detector": live["detector"], "device": live.get("detector_device", "")}
        if live.get("detector_device_note"):
            found["device_note"] = live["detector_device_note"]
        return found
    if own.get("detector"):
        return {"detector": own["detector"], "device": own.get("detector_device", "")}
    return {}
