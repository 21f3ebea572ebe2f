"""JUnit XML of a suite run, the format CI systems render (Jenkins, GitLab, GitHub).

One ``<testsuite>`` per scenario and one ``<testcase>`` per run, named like
``linear-seed3``: a landing outside the target (or no landing before the timeout)
is a ``<failure>``, a run that raised is an ``<error>``. Each test case carries
``<properties>`` (deviation, time, digest, ...), as pytest's ``record_property``
writes them. A failure's message is the reason in words
(`hil.results.LandingResult.miss`: where it landed, or what it was following at the
timeout and how far from the platform, and a fly-away). The tree is built with
`xml.etree.ElementTree`, which escapes every value.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from hil.report.suite import Suite
from hil.results import LandingResult, Record, RunError, landings, run_id

__all__ = ["junit_xml", "write_junit"]


def _properties(parent: ET.Element, values: Sequence[tuple[str, object]]) -> None:
    props = ET.SubElement(parent, "properties")
    for name, value in values:
        if isinstance(value, float):
            text = f"{value:.6g}" if math.isfinite(value) else "nan"
        else:
            text = str(value)
        ET.SubElement(props, "property", name=name, value=text)


def _testcase(parent: ET.Element, classname: str, record: Record) -> None:
    case = ET.SubElement(
        parent,
        "testcase",
        classname=classname,
        name=run_id(record.scenario, record.seed),
        time=f"{record.wall_s:.3f}" if isinstance(record, LandingResult) else "0",
    )
    if isinstance(record, RunError):
        _properties(case, [("seed", record.seed), ("policy", record.policy)])
        error = ET.SubElement(case, "error", message=record.error, type="RunError")
        error.text = record.detail or record.error
        return
    _properties(
        case,
        [
            ("seed", record.seed),
            ("policy", record.policy),
            ("landed", record.landed),
            ("inside_target", record.inside_target),
            ("deviation_m", record.deviation_m),
            ("time_s", record.time_s),
            ("target_lost_frames", record.target_lost_frames),
            ("excursion_m", record.excursion_m),
            ("fly_away", record.fly_away),
            ("digest", record.digest),
        ],
    )
    if not record.inside_target:
        failure = ET.SubElement(case, "failure", message=record.miss(), type="OutsideTarget")
        failure.text = record.miss()


def junit_xml(suite: Suite, records: Sequence[Record], wall_s: float = 0.0) -> str:
    """Build the JUnit XML document of a suite's records.

    Args:
        suite: The suite (names the test suites).
        records: Its records, in job order.
        wall_s: Wall-clock duration of the whole run.

    Returns:
        The XML text, with its declaration.
    """
    root = ET.Element("testsuites", name=f"hil suite {suite.name}")
    n_fail = n_err = 0
    names = list(dict.fromkeys([s.name for s in suite.scenarios] + [r.scenario for r in records]))
    for name in names:
        mine = [r for r in records if r.scenario == name]
        errors = len(mine) - len(landings(mine))
        failures = sum(not r.inside_target for r in landings(mine))
        n_fail += failures
        n_err += errors
        elapsed = sum(r.wall_s for r in landings(mine))
        ts = ET.SubElement(
            root,
            "testsuite",
            name=f"{suite.name}.{name}",
            tests=str(len(mine)),
            failures=str(failures),
            errors=str(errors),
            skipped="0",
            time=f"{elapsed:.3f}",
        )
        _properties(
            ts,
            [
                ("policy", suite.policy_spec),
                ("detector", suite.detector),
                ("geometry", suite.geometry),
            ],
        )
        for record in mine:
            _testcase(ts, f"hil.{suite.name}.{name}", record)
    root.set("tests", str(len(records)))
    root.set("failures", str(n_fail))
    root.set("errors", str(n_err))
    root.set("time", f"{wall_s:.3f}")
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_junit(
    path: str | os.PathLike[str], suite: Suite, records: Sequence[Record], wall_s: float = 0.0
) -> None:
    """Write `junit_xml` to a file (overwrites: it is an output)."""
    Path(path).write_text(junit_xml(suite, records, wall_s), encoding="utf-8")
