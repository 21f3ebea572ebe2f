"""Per-stage timings of the pipeline and of the closed loop, on this machine.

Usage: python tools/bench_pipeline.py [--frames 200] [--scenario linear]
                                     [--policies ppo,ppo-float,...]

Prints the median (and p95) of: HSV detection on a rendered 1280x720 frame,
geometry + policy per decision (the pure controller step), rendering, frame encode
and decode, one world step, policy inference per decision (the shipped PPO policy
int8 and float, or the specs given); then the wall time of rendered closed-loop landings
scaled to 60 simulated seconds, and the machine's reference figure.
Targets (issue 2): detection <= 3 ms median, geometry + policy <= 50 us,
60 simulated seconds <= 3 s wall (>= 20x real time); (issue 5) policy inference
<= 20 us per decision.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from benchref import reference_figure

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.geometry import BBox
from hil.detect.hsv import HsvDetector
from hil.errors import HilError
from hil.land import run_landing
from hil.policy.baseline import BaselinePolicy
from hil.policy.registry import load_policy
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import PlatformPose, Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import load_scenario
from hil.sim.world import STREAM_RENDER, World, stream_rng


def timed(fn: Callable[[], object], n: int) -> tuple[float, float]:
    """Median and p95 of ``n`` calls, in milliseconds."""
    fn()
    samples = []
    for _ in range(n):
        t0 = time.perf_counter_ns()
        fn()
        samples.append((time.perf_counter_ns() - t0) / 1e6)
    samples.sort()
    return statistics.median(samples), samples[int(0.95 * (len(samples) - 1))]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--scenario", default="linear")
    parser.add_argument(
        "--policies", default="ppo,ppo-float", help="comma-separated policy specs to time"
    )
    args = parser.parse_args()
    n = args.frames

    scenario = load_scenario(args.scenario)
    options = scenario.render
    renderer = Renderer(MAVIC_AIR_LIVE, options, 1)
    rng = stream_rng(1, STREAM_RENDER)
    poses = [((-2.0 + 0.01 * k, 0.3, 2.0 + 0.14 * k), 0.0, -60.0 - 0.15 * k) for k in range(n)]
    frames = [renderer.render(p, y, g, PlatformPose(0.0, 0.0, 10.0), rng) for p, y, g in poses]
    detector = HsvDetector()
    it = iter(range(10**9))

    def detect() -> object:
        return detector.detect(frames[next(it) % n])

    def render() -> object:
        k = next(it) % n
        p, y, g = poses[k]
        return renderer.render(p, y, g, PlatformPose(0.0, 0.0, 10.0), rng)

    jpeg = [encode_frame(f, 85) for f in frames[:20]]

    def encode() -> object:
        return encode_frame(frames[next(it) % n], 85)

    def decode() -> object:
        fmt, data = jpeg[next(it) % 20]
        return decode_frame(fmt, data)

    png = [encode_frame(f, 0) for f in frames[:20]]

    def decode_png() -> object:
        fmt, data = png[next(it) % 20]
        return decode_frame(fmt, data)

    params = ControllerParams()
    policy = BaselinePolicy()
    state = initial_state()
    box = BBox(600.0, 300.0, 680.0, 380.0)
    tel = Telemetry(5.0, -70.0)
    clock = iter(range(0, 10**18, 125_000_000))

    def control() -> object:
        nonlocal state
        state, out = controller_step(
            state, ControllerInput(next(clock), box, tel), params, MAVIC_AIR_LIVE, policy.act
        )
        return out

    world = World(scenario, 1)

    def world_step() -> object:
        world.step(10_000_000)
        return None

    policy_rows = []
    rng = np.random.default_rng(0)
    observations = [tuple(o) for o in rng.uniform([-0.2, 0.05, 0.1], [0.2, 0.4, 1.2], (64, 3))]
    for spec in [s for s in args.policies.split(",") if s]:
        try:
            candidate = load_policy(spec)
        except HilError as exc:
            print(f"(policy {spec} skipped: {exc})")
            continue
        obs_it = iter(range(10**12))

        def infer(candidate: object = candidate, obs_it: object = obs_it) -> object:
            return candidate.act(observations[next(obs_it) % 64])  # type: ignore[attr-defined]

        policy_rows.append(
            (f"policy inference per decision ({spec})", timed(infer, 20 * n), "<= 0.020 ms")
        )

    rows = [
        ("HSV detection, 1280x720 rendered frame", timed(detect, n), "<= 3 ms"),
        ("geometry + policy per decision", timed(control, 5 * n), "<= 0.050 ms"),
        (f"render 1280x720 ({args.scenario} options)", timed(render, n), ""),
        ("JPEG q85 encode", timed(encode, n), ""),
        ("JPEG q85 decode", timed(decode, n), ""),
        ("PNG decode (lossless codec, for logs)", timed(decode_png, n // 4 + 1), ""),
        ("world step (10 ms of physics)", timed(world_step, 5 * n), ""),
        *policy_rows,
    ]
    print(f"{'stage':<52} {'median ms':>10} {'p95 ms':>9}  target")
    for name, (med, p95), target in rows:
        print(f"{name:<52} {med:>10.3f} {p95:>9.3f}  {target}")

    print(
        f"(in-process frames travel raw by default, jpeg_quality = "
        f"{RenderOptions().jpeg_quality}: no codec stage; {args.scenario} uses "
        f"{options.jpeg_quality})"
    )
    cold = run_landing(scenario, 100)
    print(
        f"\ncold first landing (builds the ground texture): {cold.time_s:.1f} s simulated "
        f"in {cold.wall_s:.2f} s wall"
    )
    sim_s = wall_s = 0.0
    seed = 1
    landings = []
    while sim_s < 60.0:
        result = run_landing(scenario, seed)
        sim_s += result.time_s
        wall_s += result.wall_s
        landings.append(f"seed {seed}: {result.time_s:.1f} s sim / {result.wall_s:.2f} s wall")
        seed += 1
    print(
        f"closed loop, warm ({args.scenario}, rendered, HSV): {sim_s:.1f} s simulated "
        f"in {wall_s:.2f} s "
        f"wall = {sim_s / wall_s:.1f}x real time; 60 simulated s take {60 * wall_s / sim_s:.2f} s "
        "(target <= 3 s, >= 20x)"
    )
    print("  " + "; ".join(landings))
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
