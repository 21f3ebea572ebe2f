"""How long the acquisition search takes to find a target that starts out of view.

Usage: python tools/bench_search.py [--seeds 10] [--jobs N] [--policy baseline]
       [--scenarios behind,beside,gimbal-level]

Flies each scenario x seeds 1..N (rendered frames, the default detector, as ``hil land``)
and prints, per scenario, the time from the start to the first processed frame on
which the target was seen (the search's acquisition time: median and max), how many
runs found it, how many landed inside the target, and the largest turn between two
processed frames while searching; then the machine's reference figure.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.core.controller import Phase
from hil.land import run_landing
from hil.pipeline import StepResult
from hil.policy.registry import load_policy
from hil.sim.scenario import load_scenario
from hil.sim.world import World

_NS = 1e9


def _one(job: tuple[str, int, str]) -> tuple[str, int, float | None, bool, float]:
    """Fly one landing; return (scenario, seed, acquisition s or None, inside, max turn)."""
    name, seed, policy = job
    seen: list[float] = []
    turns: list[float] = []
    last: list[tuple[float, Phase]] = []

    def watch(step: StepResult, world: World) -> None:
        yaw = world.state.uav.yaw_deg
        if last and last[-1][1] == Phase.SEARCH:
            turns.append(abs((yaw - last[-1][0] + 180.0) % 360.0 - 180.0))
        last.append((yaw, step.output.phase))
        if not seen and not step.output.target_lost:
            seen.append(step.stamp_ns / _NS)

    result = run_landing(load_scenario(name), seed, load_policy(policy), on_step=watch)
    return name, seed, (seen[0] if seen else None), result.inside_target, max(turns, default=0.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--policy", default="baseline")
    parser.add_argument("--scenarios", default="behind,beside,gimbal-level")
    args = parser.parse_args()
    names = [n for n in args.scenarios.split(",") if n]
    jobs = [(n, s, args.policy) for n in names for s in range(1, args.seeds + 1)]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(_one, jobs))
    print(f"acquisition search, policy {args.policy}, seeds 1-{args.seeds}")
    print(f"{'scenario':<14}{'found':>7}{'median':>9}{'max':>8}{'inside':>8}{'max turn':>10}")
    for name in names:
        rows = [r for r in results if r[0] == name]
        found = [r[2] for r in rows if r[2] is not None]
        median = statistics.median(found) if found else math.nan
        worst = max(found) if found else math.nan
        inside = sum(r[3] for r in rows)
        turn = max(r[4] for r in rows)
        print(
            f"{name:<14}{len(found):>4}/{len(rows):<2}{median:>8.1f}s{worst:>7.1f}s"
            f"{inside:>5}/{len(rows):<2}{turn:>9.1f}°"
        )
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
