"""The DJI bridge's report (``--report``): a versioned JSON record of the flight it flew.

The bridge writes it when it stops (`hil_adapters.dji_bridge`); ``hil up`` reads it
for its verdict, and ``hil verdict REPORT.json`` judges it for nodes started by hand
(docs/json.md, ``hil-bridge-report``). This module holds the format's name and
version, reads a report back with one-line errors (`read_bridge_report`), and turns
it into the landing it describes (`landing_of_report`) and the publishers other than
the runner that tried to command (`foreign_publishers`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from hil.results.errors import BridgeReportError
from hil.results.landing import LandingResult

__all__ = [
    "BRIDGE_FORMAT",
    "BRIDGE_FORMAT_VERSION",
    "REQUIRED_KEYS",
    "foreign_publishers",
    "landing_of_report",
    "read_bridge_report",
    "touchdown_fields",
]

#: The report's ``format`` (docs/json.md).
BRIDGE_FORMAT = "hil-bridge-report"
#: Its ``format_version``: raised when a key is removed or changes its meaning.
BRIDGE_FORMAT_VERSION = 1

#: The keys the verdict reads, with the JSON types each must have.
REQUIRED_KEYS: dict[str, tuple[type, ...]] = {
    "landed": (bool,),
    "timed_out": (bool,),
    "time_s": (int, float),
    "inside_target": (bool,),
    "on_platform": (bool,),
    "commands_accepted": (int,),
    "commands_rejected": (dict,),
    "commands_by_publisher": (dict,),
    "stalls": (list,),
    "scenario": (str,),
    "seed": (int,),
}


def read_bridge_report(path: str | Path) -> dict[str, Any]:
    """Read a bridge report and check its envelope and the keys the verdict needs.

    Args:
        path: The ``--report`` file.

    Returns:
        The report.

    Raises:
        BridgeReportError: The file cannot be read, is not JSON, is not a
            ``hil-bridge-report`` of this version, or lacks a key (one line naming it).
    """
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise BridgeReportError(
            source, "", "a readable UTF-8 file", None, found_text=exc.strerror or str(exc)
        ) from None
    except UnicodeDecodeError as exc:
        raise BridgeReportError(
            source, "", "a readable UTF-8 file", None, found_text=f"byte {exc.start}: not UTF-8"
        ) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise BridgeReportError(
            source, "", "JSON", None, found_text=f"line {exc.lineno}: {exc.msg}"
        ) from None
    if not isinstance(doc, dict):
        raise BridgeReportError(source, "", "a JSON object", None, found_text=type(doc).__name__)
    if doc.get("format") != BRIDGE_FORMAT:
        raise BridgeReportError(source, "format", repr(BRIDGE_FORMAT), doc.get("format"))
    version = doc.get("format_version")
    if version != BRIDGE_FORMAT_VERSION:
        raise BridgeReportError(source, "format_version", str(BRIDGE_FORMAT_VERSION), version)
    for key, types in REQUIRED_KEYS.items():
        value = doc.get(key)
        # bool is an int in Python: a count must not be true/false.
        if not isinstance(value, types) or (bool not in types and isinstance(value, bool)):
            expected = " or ".join(t.__name__ for t in types)
            found = "nothing (missing)" if key not in doc else repr(value)
            raise BridgeReportError(source, key, expected, value, found_text=found)
    return doc


def touchdown_fields(report: Mapping[str, Any]) -> dict[str, Any]:
    """The touchdown a bridge's report (or touchdown message) gives, as `LandingResult` fields.

    ``landed``, ``inside_target``, ``on_platform``, ``deviation_m``, ``dx_m``, ``dy_m``
    (NaN unless landed) and ``time_s``: the world the bridge flew, the one source of
    every verdict (`hil.up.run.collect`, `landing_of_report`).
    """

    def num(value: object) -> float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        return float(value) if ok else math.nan  # type: ignore[arg-type]

    landed = bool(report.get("landed"))
    return {
        "landed": landed,
        "inside_target": landed and bool(report.get("inside_target")),
        "on_platform": landed and bool(report.get("on_platform")),
        "deviation_m": num(report.get("deviation_m")) if landed else math.nan,
        "dx_m": num(report.get("dx_m")) if landed else math.nan,
        "dy_m": num(report.get("dy_m")) if landed else math.nan,
        "time_s": num(report.get("time_s")),
    }


def landing_of_report(report: dict[str, Any]) -> LandingResult:
    """The landing a bridge report describes (what the bridge's world flew).

    The bridge knows neither the runner's policy nor its frames: ``policy`` and
    ``geometry`` are ``unknown`` and ``frames_processed`` counts the commands the
    gate let through (none: nobody flew it).
    """
    touchdown = touchdown_fields(report)
    landed = touchdown["landed"]
    return LandingResult(
        scenario=str(report.get("scenario", "")),
        seed=int(report.get("seed", 0)),
        policy="unknown",
        geometry="unknown",
        **touchdown,
        frames_processed=int(report.get("commands_accepted", 0)),
        target_lost_frames=0,
        bbox_rejected=0,
        final_phase="LANDED" if landed else "UNKNOWN",
        digest="",
        wall_s=math.nan,
        detector="unknown",
    )


def foreign_publishers(report: dict[str, Any]) -> dict[str, int]:
    """Publishers other than the runner whose commands reached the bridge: GID -> count.

    A publisher is the runner when the gate obeyed it (``runner`` true in
    ``commands_by_publisher``); every other one, ``none`` (no attachment) included,
    spoke on the aircraft's command topics and was refused.
    """
    out: dict[str, int] = {}
    for gid, counts in (report.get("commands_by_publisher") or {}).items():
        if not isinstance(counts, dict) or counts.get("runner"):
            continue
        rejected = counts.get("rejected") or {}
        total = int(counts.get("accepted", 0)) + sum(int(v) for v in rejected.values())
        if total:
            out[str(gid)] = total
    return out
