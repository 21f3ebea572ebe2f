"""List the detectors and policies by name: the built-in ones and installed plugins'.

Prints each name that --detector and --policy take: the built-in ones, then what
installed distributions declare under the entry-point groups hil.detectors and
hil.policies, with the value each points at and the distribution and version that
declares it. An entry point that its name does not load (a built-in of that name
wins, or two distributions declare it) says why. With --json it prints the
hil-plugins document (docs/json.md).
"""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

from hil.commands.options import add_json_argument
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_POLICY
from hil.jsonout import dumps
from hil.plugins import DETECTORS, POLICIES, installed

__all__ = ["add_arguments", "run"]

EXIT_OK = 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """``hil plugins [--json]``."""
    add_json_argument(parser)


def _rows(group: str, builtins: list[str], default: str) -> list[dict[str, Any]]:
    """One row per name: the built-ins, then the group's entry points."""
    rows: list[dict[str, Any]] = [
        {
            "name": name,
            "builtin": True,
            "default": name == default,
            "value": None,
            "distribution": None,
            "version": None,
            "note": "",
        }
        for name in builtins
    ]
    plugins = installed(group)
    declared = Counter(p.name for p in plugins)
    for p in plugins:
        note = ""
        if p.name in builtins:
            note = "not loaded by this name: the built-in of that name wins"
        elif declared[p.name] > 1:
            note = "not loaded by this name: more than one distribution declares it"
        rows.append(
            {
                "name": p.name,
                "builtin": False,
                "default": False,
                "value": p.value,
                "distribution": p.distribution or None,
                "version": p.version or None,
                "note": note,
            }
        )
    return rows


def _lines(title: str, group: str, rows: list[dict[str, Any]]) -> list[str]:
    width = max(len(r["name"]) for r in rows)
    lines = [f"{title} ({group})"]
    for r in rows:
        if r["builtin"]:
            what = "built-in, the default" if r["default"] else "built-in"
        else:
            dist = " ".join(x for x in (r["distribution"], r["version"]) if x)
            what = f"{r['value']}" + (f" ({dist})" if dist else "")
        note = f"  [{r['note']}]" if r["note"] else ""
        lines.append(f"  {r['name']:<{width}}  {what}{note}")
    if not any(not r["builtin"] for r in rows):
        lines.append(f"  (no {group} entry point installed)")
    return lines


def run(args: argparse.Namespace) -> int:
    """List the detectors and policies; exit 0."""
    from hil.detect.registry import detector_names
    from hil.policy.registry import policy_names

    detectors = _rows(DETECTORS, detector_names(installed=False), DEFAULT_DETECTOR)
    policies = _rows(POLICIES, policy_names(installed=False), DEFAULT_POLICY)
    if args.json:
        groups = {"detectors": DETECTORS, "policies": POLICIES}
        body = {"detectors": detectors, "policies": policies, "groups": groups}
        print(dumps("hil-plugins", body))
        return EXIT_OK
    lines = [
        *_lines("detectors, --detector NAME", DETECTORS, detectors),
        *_lines("policies, --policy NAME[:no-BRANCH,...]", POLICIES, policies),
        "Any importable pkg.mod:factory loads as well: --detector pkg.mod:factory, "
        "--policy pkg.mod:factory[:no-yaw] (docs/plugins.md).",
    ]
    print("\n".join(lines))
    return EXIT_OK
