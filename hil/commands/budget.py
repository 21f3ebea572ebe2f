"""Judge a log's stage timings against the FPS budget."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.argtypes import in_bound
from hil.commands.options import (
    add_detector_argument,
    add_device_argument,
    add_json_argument,
    add_topic_map_argument,
    add_zenoh_config_argument,
)
from hil.errors import UsageError
from hil.tomltable import SEED, Bound

if TYPE_CHECKING:
    from hil.core.budget import BudgetReport
    from hil.report.latency_tolerance import LatencyTolerance, ToleranceVerdict
    from hil.up.launch import Launch

__all__ = ["BUDGET_FPS", "add_arguments", "run"]

#: ``--fps``: the frame rate judged; its period is each frame's deadline (10 s to 1 µs).
BUDGET_FPS = Bound(0.1, 1e6, "Hz")

_LIVE = "with --live"
_TIMING = "StageTiming"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil budget``'s options."""
    parser.add_argument(
        "log",
        nargs="?",
        help="a log: its hil_msgs/msg/StageTiming, or without any its capture and command stamps",
    )
    parser.add_argument(
        "--live",
        nargs="?",
        const="",
        metavar="LAUNCH",
        help="run hil up (optionally with LAUNCH.toml) and judge its timings instead",
    )
    parser.add_argument("--scenario", help="with --live: the scenario (default linear)")
    parser.add_argument("--seed", type=in_bound(SEED), help="with --live: the seed")
    add_detector_argument(parser, default=None, when=_LIVE)
    add_device_argument(parser, when=_LIVE)
    add_zenoh_config_argument(parser)  # used with --live
    add_topic_map_argument(
        parser, use="with a LOG, its camera and commands, read as hil replay reads them"
    )
    parser.add_argument(
        "--fps",
        type=in_bound(BUDGET_FPS),
        default=8.0,
        help=f"processed frame rate, {BUDGET_FPS.expected} (8)",
    )
    parser.add_argument(
        "--stage-budget",
        action="append",
        default=[],
        metavar="STAGE=DURATION",
        help="e.g. detect=50ms; repeatable",
    )
    parser.add_argument(
        "--tolerance",
        metavar="ENVELOPE.json",
        help="judge the p99 end to end against the latency the landings tolerate at --fps: "
        "a hil envelope results file over process latency x processed FPS (docs/budget.md)",
    )
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil budget`` over a log, or over a live ``hil up`` run with ``--live``.

    Returns:
        0 when every stage is within its budget, no frame missed its deadline (and,
        with ``--live``, the run neither stalled nor lost frames, and with
        ``--tolerance``, the p99 end to end is below the tolerated latency), else 1.
    """
    from hil.budget import SOURCE_STAGE_TIMING, detector_of_log, log_budget, parse_stage_budget
    from hil.jsonout import dumps

    budgets = dict(parse_stage_budget(text) for text in args.stage_budget)
    if (args.log is None) == (args.live is None):
        raise UsageError("hil budget: give a LOG or --live [LAUNCH], not both or neither")
    if args.live is not None and args.topic_map is not None:
        raise UsageError("hil budget: --topic-map names a LOG's topics, not --live's")
    tolerance = _tolerance(args.tolerance, args.fps) if args.tolerance else None
    if args.live is not None:
        from hil.up.live_budget import live_budget

        live = live_budget(_launch(args), args.fps, budgets)
        report, skipped, detector = live.report, live.skipped, live.detector
        args.log = "live run"
        source, unmatched = SOURCE_STAGE_TIMING, 0
        faults, passed = live.faults, live.passed
        extra_live: dict[str, object] = {
            "stalls": live.stalls,
            "frames_lost": live.frames_lost,
            "faults": faults,
            "pass": passed,
        }
    else:
        found = log_budget(args.log, args.fps, budgets, args.topic_map)
        report, skipped, source, unmatched = (
            found.report,
            found.skipped,
            found.source,
            found.unmatched,
        )
        detector = detector_of_log(args.log)
        faults, passed, extra_live = [], report.passed, {}
    verdict = None
    if tolerance is not None:
        from hil.report.latency_tolerance import judge_tolerance

        verdict = judge_tolerance(tolerance, report.e2e.p99_ns)
        passed = passed and verdict.passed
    if args.json:
        extra: dict[str, object] = {
            "skipped_messages": skipped,
            "detector": detector,
            "source": source,
            "unmatched_commands": unmatched,
        }
        if verdict is not None:
            extra["tolerance"] = verdict.to_json()
            extra["pass"] = passed  # the exit code's verdict: the budget and the tolerance
        body = {**report.to_json(), **extra, **extra_live}
        if "pass" in body:  # --live or --tolerance: the exit code's verdict, both checks
            body["pass"] = passed
        print(dumps("hil-budget", body))
    else:
        note = ""
        if source != SOURCE_STAGE_TIMING:
            note = (
                f"capture and command stamps (no {_TIMING} in the log: end to end only; "
                f"{unmatched} commands without their frame)"
            )
        _print(args.log, args.fps, report, skipped, detector, note, faults, verdict)
    return 0 if passed else 1


def _tolerance(path: str, fps: float) -> LatencyTolerance:
    """``--tolerance``'s row at ``fps``, read before any log or node (one line when bad)."""
    from hil.report.envelope import read_envelope
    from hil.report.latency_tolerance import latency_tolerance

    return latency_tolerance(read_envelope(path), fps)


def _launch(args: argparse.Namespace) -> Launch:
    """The launch of ``--live [LAUNCH]`` with the options given, checked before any node."""
    from dataclasses import replace

    from hil.bus.config import ZenohConfig, config_file_from_env
    from hil.detect.registry import check_detector
    from hil.up import Launch, load_launch
    from hil.up.launch import with_runner_options

    launch = load_launch(args.live) if args.live else Launch()
    if args.scenario is not None or launch.scenario is None:
        launch = replace(launch, scenario=args.scenario or "linear")
    if args.seed is not None:
        launch = replace(launch, seed=args.seed)
    if args.detector is not None:
        check_detector(args.detector, args.device or "auto")  # one line, before any node
    launch = with_runner_options(launch, detector=args.detector, device=args.device)
    zenoh_config = args.zenoh_config or config_file_from_env()
    if zenoh_config is not None:
        ZenohConfig(file=zenoh_config)  # a bad file is one line, before any node starts
        launch = replace(launch, zenoh_config=zenoh_config)
    return launch


def _print(
    log: str,
    fps: float,
    report: BudgetReport,
    skipped: int,
    detector: dict[str, str],
    source: str = "",
    faults: list[str] | None = None,
    tolerance: ToleranceVerdict | None = None,
) -> None:
    print(f"hil budget: {log}, {fps:g} FPS, {report.period_ns / 1e6:.1f} ms a frame")
    print(
        f"  {'stage':<12} {'p50 ms':>8} {'p95 ms':>8} {'p99 ms':>8} {'max ms':>8} "
        f"{'p50 share':>9}  budget"
    )
    rows = [*report.stages.items(), ("end-to-end", report.e2e)]
    for name, st in rows:
        budget = "" if st.budget_ns is None else f"{st.budget_ns / 1e6:.2f} ms"
        if st.budget_ns is not None:
            budget += "  ok" if st.within_budget else "  OVER"
        share = f"{st.p50_ns / report.period_ns:.1%}"  # of the frame period
        print(
            f"  {name:<12} {st.p50_ns / 1e6:>8.2f} {st.p95_ns / 1e6:>8.2f} "
            f"{st.p99_ns / 1e6:>8.2f} {st.max_ns / 1e6:>8.2f} {share:>9}  {budget}"
        )
    print(f"  deadline misses {report.deadline_misses} of {report.e2e.count} frames")
    if detector:
        print(f"  detector  {detector['detector']} on {detector['device'] or 'an unknown device'}")
    if skipped:
        print(f"  skipped   {skipped} malformed timing messages")
    if source:
        print(f"  source    {source}")
    for fault in faults or ():
        print(f"  {fault}")
    why = []
    if report.failed_stages:
        why.append("over budget: " + ", ".join(report.failed_stages))
    elif not report.passed:
        why.append("deadline misses")
    if faults:  # each "kind: what and when" (`hil.up.live_budget.LiveBudget.faults`)
        why.append("the run's faults: " + ", ".join(dict.fromkeys(f.split(":")[0] for f in faults)))
    if tolerance is not None:
        print(_tolerance_lines(tolerance))
        if not tolerance.passed:
            why.append("p99 end to end not below the tolerated latency")
    print(f"  verdict {'FAIL: ' + '; '.join(why) if why else 'PASS'}")


def _tolerance_lines(v: ToleranceVerdict) -> str:
    """The envelope's row at the run's FPS, the tolerated latency and the margin."""
    t = v.tolerance
    cells = ", ".join(
        f"{lat:g} ms {k}/{n}" for lat, k, n in zip(t.latencies_ms, t.inside, t.runs, strict=True)
    )
    lines = [f"  tolerance {t.source} at {t.fps:g} FPS, floor {t.floor:.0%} inside: {cells}"]
    if t.tolerated_ms is None:
        lines.append(
            f"  tolerated none: below the floor at {t.latencies_ms[0]:g} ms already; "
            f"p99 end to end {v.p99_ms:.1f} ms  FAIL"
        )
        return "\n".join(lines)
    at_least = "at least " if t.beyond else ""
    sign = "<" if v.passed else ">="
    lines.append(
        f"  tolerated {at_least}{t.tolerated_ms:g} ms; p99 end to end {v.p99_ms:.1f} ms {sign} "
        f"{t.tolerated_ms:g} ms: margin {v.margin_ms:+.1f} ms  {'PASS' if v.passed else 'FAIL'}"
    )
    return "\n".join(lines)
