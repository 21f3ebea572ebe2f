"""The cost of the ``[pipeline]`` knobs: `hil land`'s wall time with and without them.

Usage: python tools/bench_latency_knobs.py [--scenario linear] [--seeds 3] [--repeat 2]

Flies the scenario over a few seeds as it is and with latencies drawn per frame
(normal camera, lognormal process, constant command latency, 5 % frame drops), each
landing ``--repeat`` times, and prints the best wall time of each seed, the total
ratio (issue 32 asks for at most 5 % more; the knobs also change the flight, so the
frames processed are printed beside it) and the machine's reference figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.land import run_landing
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.scenario import load_scenario

KNOBS = PipelineParams(
    camera_latency_ms=LatencyDist("normal", 120.0, 20.0),
    process_latency_ms=LatencyDist("lognormal", 50.0, 10.0),
    command_latency_ms=LatencyDist(mean_ms=40.0),
    frame_drop_rate=0.05,
)


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="linear")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=2)
    args = parser.parse_args()
    plain = load_scenario(args.scenario)
    knobs = dataclasses.replace(plain, pipeline=KNOBS)
    totals = {"plain": 0.0, "knobs": 0.0}
    for seed in range(1, args.seeds + 1):
        row = []
        for name, scenario in (("plain", plain), ("knobs", knobs)):
            best, frames = float("inf"), 0
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                result = run_landing(scenario, seed)
                best, frames = min(best, time.perf_counter() - t0), result.frames_processed
            totals[name] += best
            row.append(f"{name} {best:.3f} s ({frames} frames, {best / frames * 1e3:.2f} ms/frame)")
        print(f"seed {seed}: " + ", ".join(row))
    ratio = totals["knobs"] / totals["plain"]
    print(f"total: plain {totals['plain']:.3f} s, knobs {totals['knobs']:.3f} s, ratio {ratio:.3f}")
    print(reference_figure())


if __name__ == "__main__":
    main()
