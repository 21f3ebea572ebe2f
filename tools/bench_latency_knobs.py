"""The cost of the ``[pipeline]`` knobs in `hil land` (issue 32: at most 5 %).

Usage: python tools/bench_latency_knobs.py [--scenarios linear,circle] [--seeds 3]
       [--repeat 3] [--baseline REV]

Two comparisons, each landing flown by a worker process of its own code and the
workers taken in turn (old, new, old, new, ...) so that the shared machine's noise
falls on both sides alike; each figure is the best of ``--repeat`` (by wall time; the
process's CPU time of that landing is printed too, less sensitive to a loaded machine):

(a) no knob, this code against the code before the knobs landed (``--baseline``, a
    git revision exported to a temporary folder): total wall time and time per
    processed frame over the same scenarios × seeds; the digests must be equal.
(b) with knobs against without, on this code: time per processed frame (the knobs
    lengthen the flight, so total wall time alone would charge them the longer
    flight, not the cost per step; the flight also differs, which moves the per-frame
    render and detection cost either way).
(c) the same flight with and without the knobs' machinery: knobs drawn per frame
    whose every draw is 0 ms (``{dist = "normal", mean = 0, sd = 0}`` for the three
    latencies), so the landing is the plain one, digest for digest, while the draws,
    the timing rule and the queued stepping all run: the knobs' cost per frame
    without (b)'s other flight. The bound of issue 32 (at most 5 %) is read here.
(d) the knobs' own work in (b)'s knob landings: the CPU time of their decision
    schedule (the timing rule and the per-frame draws,
    `hil.sim.pipeline_timing.LoopSchedule`, recomputed for the landing's decisions)
    as a share of the landing's CPU time.

Prints the figures and the machine's reference figure.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
from io import BytesIO
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

ROOT = Path(__file__).resolve().parent.parent

#: The knobs of (b): latencies drawn per frame and 5 % of the frames dropped.
KNOBS = """
import dataclasses
from hil.sim.pipeline_params import LatencyDist, PipelineParams
KNOBS = PipelineParams(
    camera_latency_ms=LatencyDist("normal", 120.0, 20.0),
    process_latency_ms=LatencyDist("lognormal", 50.0, 10.0),
    command_latency_ms=LatencyDist(mean_ms=40.0),
    frame_drop_rate=0.05,
)
ZERO = LatencyDist("normal", 0.0, 0.0)
ZERO_KNOBS = PipelineParams(
    camera_latency_ms=ZERO, process_latency_ms=ZERO, command_latency_ms=ZERO
)
"""

#: A worker: reads ``scenario seed knobs`` lines, flies each, answers one JSON line.
WORKER = """
import json, sys, time
from hil.land import run_landing
from hil.sim.scenario import load_scenario
cache = {}
for line in sys.stdin:
    name, seed, knobs = line.split()
    scenario = cache.get(name) or cache.setdefault(name, load_scenario(name))
    if knobs != "0":
        exec(KNOBS_SRC)
        scenario = dataclasses.replace(scenario, pipeline=KNOBS if knobs == "1" else ZERO_KNOBS)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_landing(scenario, int(seed))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    own = 0.0
    if knobs == "1":  # (d): the schedule of the landing just flown, once more
        from hil.sim.pipeline_timing import LoopSchedule
        c1 = time.process_time()
        schedule = LoopSchedule(scenario.pipeline, int(seed), scenario.timeout_ns)
        for k in range(r.frames_processed + 1):
            schedule.decision(k)
        own = time.process_time() - c1
    print(json.dumps({"wall": wall, "cpu": cpu, "frames": r.frames_processed, "digest": r.digest,
                      "own": own}))
    sys.stdout.flush()
"""


class Worker:
    """One process flying landings with the ``hil`` found at ``code``."""

    def __init__(self, code: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(code))
        source = f"KNOBS_SRC = {KNOBS!r}\n" + WORKER
        self.proc = subprocess.Popen(
            [sys.executable, "-c", source],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=env,
            cwd=code,
        )

    def fly(self, scenario: str, seed: int, knobs: int) -> dict[str, float | int | str]:
        """One landing: its wall time, frames processed and digest."""
        assert self.proc.stdin is not None
        assert self.proc.stdout is not None
        self.proc.stdin.write(f"{scenario} {seed} {int(knobs)}\n")
        self.proc.stdin.flush()
        answer = self.proc.stdout.readline()
        if not answer:
            raise SystemExit(f"the worker at {self.proc.args} died")
        result: dict[str, float | int | str] = json.loads(answer)
        return result

    def close(self) -> None:
        """End the worker."""
        assert self.proc.stdin is not None
        self.proc.stdin.close()
        self.proc.wait()


def _export(rev: str, into: Path) -> None:
    """The ``hil`` package (and its detector files) of revision ``rev``, under ``into``."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "hil", "fixtures/detector"],
        check=True,
        capture_output=True,
    ).stdout
    with tarfile.open(fileobj=BytesIO(data)) as tar:
        tar.extractall(into, filter="data")


def _best(
    sides: dict[str, tuple[Worker, int]], scenario: str, seed: int, repeat: int
) -> dict[str, dict[str, float | int | str]]:
    """Each side's fastest of ``repeat`` landings, the sides taken in turn."""
    best: dict[str, dict[str, float | int | str]] = {}
    for _ in range(repeat):
        for name, (worker, knobs) in sides.items():
            run = worker.fly(scenario, seed, knobs)
            if name not in best or float(run["wall"]) < float(best[name]["wall"]):
                best[name] = run
    return best


def _compare(
    title: str,
    sides: dict[str, tuple[Worker, int]],
    cases: list[tuple[str, int]],
    repeat: int,
    same_digest: bool,
) -> None:
    """Fly every case on both sides and print the per-case and total figures."""
    print(title, flush=True)
    (a, b) = sides
    totals = {name: [0.0, 0, 0.0] for name in sides}
    knob_runs = []
    for scenario, seed in cases:
        best = _best(sides, scenario, seed, repeat)
        knob_runs.append(best[b])
        row = []
        for name in sides:
            wall, frames = float(best[name]["wall"]), int(best[name]["frames"])
            totals[name][0] += wall
            totals[name][1] += frames
            totals[name][2] += float(best[name]["cpu"])
            row.append(f"{name} {wall:.3f} s / {frames} frames = {wall / frames * 1e3:.2f} ms")
        if same_digest and best[a]["digest"] != best[b]["digest"]:
            raise SystemExit(f"{scenario} seed {seed}: the digests differ")
        print(f"  {scenario} seed {seed}: " + "; ".join(row), flush=True)
    (wa, fa, ca), (wb, fb, cb) = totals[a], totals[b]
    print(f"  total wall: {a} {wa:.3f} s, {b} {wb:.3f} s, ratio {b}/{a} {wb / wa:.3f}")
    per_a, per_b = wa / fa * 1e3, wb / fb * 1e3
    print(
        f"  per frame: {a} {per_a:.3f} ms ({fa} frames), {b} {per_b:.3f} ms ({fb} frames), "
        f"ratio {b}/{a} {per_b / per_a:.3f}"
    )
    print(
        f"  CPU per frame (less the machine's other load): {a} {ca / fa * 1e3:.3f} ms, "
        f"{b} {cb / fb * 1e3:.3f} ms, ratio {b}/{a} {(cb / fb) / (ca / fa):.3f}"
    )
    own = sum(float(r.get("own", 0.0)) for r in knob_runs)
    if own:
        print(
            f"(d) the knobs' own work (schedule: rule and draws): {own / fb * 1e3:.3f} ms per "
            f"frame, {own / cb * 100:.2f} % of the knob landings' CPU time"
        )


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default="linear,circle,random-walk")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--baseline",
        default="69f6953^",
        help="the git revision before the knobs (default: %(default)s)",
    )
    args = parser.parse_args()
    cases = [(s, seed) for s in args.scenarios.split(",") for seed in range(1, args.seeds + 1)]
    with tempfile.TemporaryDirectory() as tmp:
        _export(args.baseline, Path(tmp))
        old, new = Worker(Path(tmp)), Worker(ROOT)
        try:
            _compare(
                f"(a) no knob: before the knobs ({args.baseline}) vs this code",
                {"before": (old, 0), "now": (new, 0)},
                cases,
                args.repeat,
                same_digest=True,
            )
            _compare(
                "(b) this code: without knobs vs with knobs",
                {"plain": (new, 0), "knobs": (new, 1)},
                cases,
                args.repeat,
                same_digest=False,
            )
            _compare(
                "(c) this code, the same flight: without knobs vs knobs that draw 0 ms",
                {"plain": (new, 0), "zero-knobs": (new, 2)},
                cases,
                args.repeat,
                same_digest=True,
            )
        finally:
            old.close()
            new.close()
    print(reference_figure())


if __name__ == "__main__":
    main()
