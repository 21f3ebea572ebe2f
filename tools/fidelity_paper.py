"""Fidelity against the paper's real flights: its network flown in hil with its latencies.

Usage: python tools/fidelity_paper.py NETWORK.onnx [--seeds 5] [--jobs 2]
       [--setups laptop,onboard,none] [--json OUT.json]

The paper reports 40 real moving-platform landings in eight groups of five: 75 %
inside the target, 15 cm mean distance from the centre. This flies the paper's own
network (ML-Agents' ``AutoLanding.onnx``, which loads with no sidecar; not
redistributable, so it is an argument, never a fixture) on eight moving-platform
built-ins × ``--seeds`` seeds (one group of five per scenario), once per latency
setup, and prints the paper's table for each and the fidelity table of
docs/budget.md ("Fidelity against the paper's real flights"):

- ``laptop``: the paper's setup. The live view goes aircraft → remote controller →
  phone (Mobile SDK) → laptop over Wi-Fi, the laptop decodes and detects, and the
  command goes back laptop → phone → remote controller → aircraft at the virtual
  stick's rate. Each figure's public source is in docs/budget.md.
- ``onboard``: the paper's plan, a Jetson on the aircraft: no camera-to-laptop link,
  the paper's ~50 ms detection, the command over the serial link.
- ``none``: hil's loop without latency (the reference of every other suite).

Each latency is a seeded normal per camera frame (`hil.sim.pipeline_timing`), so two
runs give the same figures. A path that is no file is one line, exit 2.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from hil.report.runner import run_suite
from hil.report.suite import Suite
from hil.report.table import paper_table
from hil.results import LandingResult, Record
from hil.results.totals import record_totals
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.scenario import load_scenario

#: The paper's 40 real moving-platform landings (eight groups of five).
PAPER = {"runs": 40, "inside": 0.75, "mean_cm": 15.0}

#: One group of five per scenario: the built-ins whose platform moves at a walking
#: or driving pace, as in the paper's field runs (none of the adversarial ones).
SCENARIOS = (
    "linear",
    "circle",
    "waypoints",
    "random-walk",
    "stop-and-turn",
    "windy",
    "gusty",
    "high-altitude",
)


def _normal(mean: float, sd: float) -> LatencyDist:
    return LatencyDist("normal", mean, sd)


#: The latency setups (ms; docs/budget.md gives the source of each figure).
SETUPS: dict[str, PipelineParams] = {
    # camera: aircraft -> RC -> phone screen ~200 + phone -> second screen over Wi-Fi ~100;
    # process: H.264 decode ~50 + detection ~50; command: the RC link's ~10 Hz
    # (mean wait 50) + the radio uplink ~85 + Wi-Fi laptop -> phone ~15.
    "laptop": PipelineParams(
        camera_latency_ms=_normal(300.0, 40.0),
        process_latency_ms=_normal(100.0, 15.0),
        command_latency_ms=_normal(150.0, 30.0),
    ),
    # camera: sensor readout + H.264 encode ~55; process: the paper's ~50 ms on the
    # Jetson; command: the Onboard SDK's serial link, ~10.
    "onboard": PipelineParams(
        camera_latency_ms=_normal(55.0, 12.0),
        process_latency_ms=_normal(50.0, 8.0),
        command_latency_ms=_normal(10.0, 3.0),
    ),
    "none": PipelineParams(),
}


def mean_total_ms(params: PipelineParams) -> float:
    """The setup's mean capture → command acting, in ms (the sum of the three means)."""
    return sum(d.mean_ms for d in params.latencies)


def setup_suite(network: str, setup: str, seeds: int) -> Suite:
    """The eight scenarios × ``seeds`` seeds with ``setup``'s ``[pipeline]``, flying ``network``."""
    params = SETUPS[setup]
    scenarios = tuple(
        dataclasses.replace(load_scenario(name), pipeline=params) for name in SCENARIOS
    )
    return Suite(
        name=f"paper-fidelity-{setup}",
        source="tools/fidelity_paper.py",
        scenarios=scenarios,
        scenario_specs=SCENARIOS,
        seeds=tuple(range(1, seeds + 1)),
        policy=network,
    )


def summary(records: Sequence[Record]) -> dict[str, float | int]:
    """Runs, inside rate, mean distance (cm, over touchdowns) and the errors of a setup."""
    t = record_totals(records)
    landed = [r for r in records if isinstance(r, LandingResult)]
    return {
        "runs": t.runs,
        "inside": t.success_rate,
        "mean_cm": 100 * t.mean_deviation_m,
        "landed": t.landed,
        "errors": len(records) - len(landed),
        "mean_time_s": t.mean_time_s,
    }


def fidelity_table(rows: dict[str, dict[str, float | int]]) -> str:
    """The markdown table of docs/budget.md: the paper's figures beside hil's."""
    lines = [
        "| flights | latency, mean capture → acting | runs | inside | mean distance |",
        "| --- | --- | --- | --- | --- |",
        f"| the paper, real (laptop) | - | {PAPER['runs']} | {PAPER['inside']:.0%} | "
        f"{PAPER['mean_cm']:.0f} cm |",
    ]
    for setup, row in rows.items():
        lines.append(
            f"| hil, {setup} | {mean_total_ms(SETUPS[setup]):.0f} ms | {row['runs']} | "
            f"{row['inside']:.1%} | {row['mean_cm']:.1f} cm |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Fly every setup, print the tables; exit 2 on a bad argument."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("network", help="the paper's network (AutoLanding.onnx)")
    parser.add_argument("--seeds", type=int, default=5, help="runs per scenario (5)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (2)")
    parser.add_argument("--setups", default="laptop,onboard,none", help="comma list")
    parser.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    args = parser.parse_args(argv)
    setups = [s for s in args.setups.split(",") if s]
    bad = [s for s in setups if s not in SETUPS]
    if not Path(args.network).is_file():
        print(f"fidelity_paper: {args.network}: no such file", file=sys.stderr)
        return 2
    if bad or not setups or not 1 <= args.seeds <= 100 or not 1 <= args.jobs <= 64:
        print(
            f"fidelity_paper: --setups: one or more of {', '.join(SETUPS)}; --seeds 1-100; "
            f"--jobs 1-64 (found {args.setups!r}, {args.seeds}, {args.jobs})",
            file=sys.stderr,
        )
        return 2
    rows: dict[str, dict[str, float | int]] = {}
    for setup in setups:
        run = run_suite(setup_suite(args.network, setup, args.seeds), jobs=args.jobs)
        rows[setup] = summary(run.records)
        landed = [r for r in run.records if isinstance(r, LandingResult)]
        print(f"\n{setup}: {mean_total_ms(SETUPS[setup]):.0f} ms mean, {run.wall_s:.0f} s wall")
        print(paper_table(landed, group=args.seeds))
    print()
    print(fidelity_table(rows))
    if "laptop" in rows and "onboard" in rows:
        lap, jet = rows["laptop"], rows["onboard"]
        print(
            f"\non board instead of the laptop: inside {lap['inside']:.1%} -> {jet['inside']:.1%} "
            f"({100 * (jet['inside'] - lap['inside']):+.1f} points), mean distance "
            f"{lap['mean_cm']:.1f} -> {jet['mean_cm']:.1f} cm"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
