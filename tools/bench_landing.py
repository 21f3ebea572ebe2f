"""Land every built-in scenario x N seeds and print the paper's table.

Usage: python tools/bench_landing.py [--seeds 10] [--jobs N] [--policy baseline]
       [--scenarios a,b] [--json PATH]

Prints, per scenario and for all runs, the paper's table (groups of 5 runs: mean
distance from the platform centre, landings inside the target) and the totals,
then the machine's reference figure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.land import LandingResult, run_landing
from hil.policy.baseline import BaselinePolicy
from hil.report.table import paper_table, totals
from hil.sim.scenario import builtin_scenarios, load_scenario


def _run(job: tuple[str, int, str]) -> LandingResult:
    name, seed, policy = job
    if policy != "baseline":
        raise SystemExit(f"error: unknown policy {policy!r}")
    return run_landing(load_scenario(name), seed, BaselinePolicy())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--policy", default="baseline")
    parser.add_argument("--scenarios", default=",".join(builtin_scenarios()))
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()

    names = [n for n in args.scenarios.split(",") if n]
    jobs = [(n, s, args.policy) for n in names for s in range(1, args.seeds + 1)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(_run, jobs))
    wall = time.perf_counter() - t0

    print(f"policy {args.policy}: {len(names)} scenarios x {args.seeds} seeds, {args.jobs} jobs")
    for name in names:
        mine = [r for r in results if r.scenario == name]
        t = totals(mine)
        print(f"\n## {name}: {t.inside_target}/{t.runs} inside the target")
        print(paper_table(mine))
    t = totals(results)
    print(f"\n## all scenarios: {t.inside_target}/{t.runs} inside the target")
    print(
        f"\nruns {t.runs}, landed {t.landed}, inside target {t.inside_target} "
        f"({100 * t.success_rate:.1f}%, 95% CI {100 * t.ci95[0]:.1f}-{100 * t.ci95[1]:.1f}%)\n"
        f"deviation mean {100 * t.mean_deviation_m:.1f} cm, median "
        f"{100 * t.median_deviation_m:.1f} cm, p95 {100 * t.p95_deviation_m:.1f} cm\n"
        f"mean time to land {t.mean_time_s:.1f} s, target-lost frames {t.target_lost_frames}\n"
        f"wall {wall:.1f} s"
    )
    failed = [f"{r.scenario}/{r.seed}" for r in results if not r.inside_target]
    if failed:
        print("outside the target: " + ", ".join(failed))
    print(reference_figure())
    if args.json:
        args.json.write_text(json.dumps([r.to_json() for r in results], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
