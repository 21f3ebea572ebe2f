"""Land every built-in scenario (or a suite file's) x N seeds and print the paper's table.

Usage: python tools/bench_landing.py [--seeds 10] [--jobs N] [--policy baseline]
       [--detector SPEC] [--scenarios a,b | --suite FILE] [--budget-s 900] [--json PATH]

       python tools/bench_landing.py --suite fixtures/suites/release.toml --jobs 2

The same runner as ``hil suite`` (`hil.report.runner.run_suite`) over an ad-hoc suite
of the named scenarios, or over a suite file with its own seeds, policy and detector
(``--seeds``, ``--policy`` and ``--detector`` override them): prints, per scenario and
for all runs, the paper's table (groups of 5 runs: mean distance from the platform
centre, landings inside the target) and the totals, then the wall time against the
release gate's budget (15 minutes on 2 cores: the gate runs on every release) and the
machine's reference figure, so that a wall time from a slower machine can be scaled.
``--json`` writes the ``hil-suite`` results file, which ``hil regress`` reads.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.report.runner import SuiteRun, run_suite
from hil.report.suite import Suite
from hil.report.suite_file import load_suite
from hil.report.summary import format_suite_summary
from hil.results import write_results
from hil.sim.scenario import builtin_scenarios, load_scenario

#: The release gate's wall-time budget: the full release suite on 2 cores.
GATE_BUDGET_S = 15 * 60.0


def wall_line(run: SuiteRun, budget_s: float = GATE_BUDGET_S) -> str:
    """One line: the suite's wall time, per run, and whether it fits the budget."""
    n = len(run.records)
    per_run = run.wall_s / n if n else 0.0
    verdict = "within" if run.wall_s <= budget_s else "OVER"
    return (
        f"wall {run.wall_s:.1f} s ({run.wall_s / 60:.1f} min) for {n} runs on "
        f"{run.jobs} job(s), {per_run:.2f} s a run; {verdict} the "
        f"{budget_s / 60:.0f} min budget"
    )


def _suite(args: argparse.Namespace) -> Suite:
    if args.suite is not None:
        suite = load_suite(args.suite)
    else:
        names = [n for n in args.scenarios.split(",") if n]
        suite = Suite(
            name="bench",
            source="tools/bench_landing.py",
            scenarios=tuple(load_scenario(n) for n in names),
            scenario_specs=tuple(names),
        ).with_seeds(10)
    if args.seeds is not None:
        suite = suite.with_seeds(args.seeds)
    if args.policy is not None:
        suite = suite.with_policy(args.policy)
    if args.detector is not None:
        suite = suite.with_detector(args.detector)
    return suite


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, help="seeds 1..N (default 10, or the suite's)")
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--policy", help="default baseline, or the suite's")
    parser.add_argument("--detector", help="default hil's default, or the suite's")
    which = parser.add_mutually_exclusive_group()
    which.add_argument("--scenarios", default=",".join(builtin_scenarios()))
    which.add_argument("--suite", type=Path, help="a suite .toml file (its settings)")
    parser.add_argument("--budget-s", type=float, default=GATE_BUDGET_S)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    run = run_suite(_suite(args), jobs=args.jobs)
    print(format_suite_summary(run))
    print(wall_line(run, args.budget_s))
    print(reference_figure())
    if args.json:
        write_results(args.json, run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
