"""Judge a DJI bridge's report: the verdict of nodes started by hand.

REPORT is the file the bridge wrote with --report (a hil-bridge-report, docs/json.md).
The verdict is hil up's: it passes when the aircraft landed inside the target, the
runner's commands flew it, no stall and no intrusion came, and no other publisher
tried to command the aircraft. Exit 0 on a PASS, 1 on a FAIL, 2 for a file that is not
a bridge report (one line).
"""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["add_arguments", "reasons_of_report", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil verdict``'s argument."""
    parser.add_argument("report", metavar="REPORT", help="the bridge's --report JSON file")


def reasons_of_report(report: dict[str, Any]) -> list[str]:
    """Why a bridge report's flight fails, one line each; empty: it passes.

    `hil.up.faults.verdict_reasons` over the landing the report describes, its
    intrusion and stalls; then each publisher other than the runner that sent commands.
    """
    from hil.results.bridge_report import foreign_publishers, landing_of_report
    from hil.up.faults import verdict_reasons

    extras = {"intrusion": report.get("intrusion"), "stalls": report.get("stalls")}
    reasons = verdict_reasons(landing_of_report(report), extras)
    for gid, count in foreign_publishers(report).items():
        who = "a publisher without an attachment" if gid == "none" else f"publisher {gid}"
        reasons.append(f"{count} commands from {who}, not the runner")
    return reasons


def _publishers(report: dict[str, Any]) -> list[str]:
    lines = []
    for gid, counts in sorted((report.get("commands_by_publisher") or {}).items()):
        rejected = {k: int(v) for k, v in (counts.get("rejected") or {}).items() if v}
        why = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items()))
        role = " (runner)" if counts.get("runner") else ""
        role += f" on {', '.join(counts.get('topics') or ())}"
        refused = f", {sum(rejected.values())} refused ({why})" if rejected else ""
        lines.append(f"  publisher {gid}{role}: {int(counts.get('accepted', 0))} accepted{refused}")
    return lines


def run(args: argparse.Namespace) -> int:
    """Print the summary of a bridge report and its verdict.

    Returns:
        0 on a PASS, 1 on a FAIL.
    """
    from hil.results.bridge_report import landing_of_report, read_bridge_report

    report = read_bridge_report(args.report)  # a bad file: one line, exit 2
    landing = landing_of_report(report)
    reasons = reasons_of_report(report)
    rejected = {k: int(v) for k, v in report["commands_rejected"].items() if v}
    why = ", ".join(f"{k} {v}" for k, v in sorted(rejected.items()))
    print(f"hil verdict: {args.report} (scenario {report['scenario']}, seed {report['seed']})")
    print(f"  result   {landing.outcome()}")
    refused = f"{sum(rejected.values())} refused" + (f" ({why})" if why else "")
    print(f"  commands {report['commands_accepted']} accepted by the bridge, {refused}")
    for line in _publishers(report):
        print(line)
    for stall in report["stalls"]:
        length, at = float(stall.get("length_s", 0.0)), float(stall.get("at_s", 0.0))
        print(
            f"  stall    {stall.get('node')}: {stall.get('topic')} "
            f"silent {length:.2f} s at {at:.2f} s"
        )
    print("  verdict  " + ("FAIL: " + "; ".join(reasons) if reasons else "PASS"))
    return 1 if reasons else 0
