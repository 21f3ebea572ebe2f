"""Land every built-in scenario x N seeds and print the paper's table.

Usage: python tools/bench_landing.py [--seeds 10] [--jobs N] [--policy baseline]
       [--scenarios a,b] [--json PATH]

The same runner as ``hil suite`` (`hil.report.runner.run_suite`) over an ad-hoc suite
of the named scenarios: prints, per scenario and for all runs, the paper's table
(groups of 5 runs: mean distance from the platform centre, landings inside the
target) and the totals, then the machine's reference figure. ``--json`` writes the
``hil-suite`` results file, which ``hil regress`` reads.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.report.runner import run_suite
from hil.report.suite import Suite
from hil.report.summary import format_suite_summary
from hil.results import write_results
from hil.sim.scenario import builtin_scenarios, load_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--policy", default="baseline")
    parser.add_argument("--scenarios", default=",".join(builtin_scenarios()))
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    names = [n for n in args.scenarios.split(",") if n]
    suite = Suite(
        name="bench",
        source="tools/bench_landing.py",
        scenarios=tuple(load_scenario(n) for n in names),
        scenario_specs=tuple(names),
    )
    suite = suite.with_seeds(args.seeds).with_policy(args.policy)
    run = run_suite(suite, jobs=args.jobs)
    print(format_suite_summary(run))
    print(reference_figure())
    if args.json:
        write_results(args.json, run)
    return 0


if __name__ == "__main__":
    sys.exit(main())
