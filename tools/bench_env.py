"""Throughput of the training environments: agent steps per second.

Usage: python tools/bench_env.py [--steps 4000] [--n 16,64] [--policy random]
       [--episode-end handover] [--repeats 1] [--config TRAIN.toml]

Steps `hil.learn.env.LandingEnv` (one landing, looped, reset at each end, as
``DummyVecEnv`` does) and `hil.learn.batch_env.BatchLandingEnv` at each ``--n``
(SAME_STEP autoreset) for about ``--steps`` agent steps each, with uniformly random
actions (``--policy baseline``: `hil.policy.baseline.BaselinePolicy` through the
observations) over the default scenario mix, and prints agent steps per second by
the wall clock and by this process's CPU time (steadier on a shared machine), the
best of ``--repeats`` runs, the batch's speed-up over the scalar env, and then the
machine's reference figure.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.learn.batch_env import BatchLandingEnv
from hil.learn.config import load_train_config
from hil.learn.detection import DetectionModel
from hil.learn.detection_config import load_detection_model
from hil.learn.env import EnvConfig, LandingEnv
from hil.policy.baseline import BaselinePolicy

Policy = Callable[[np.ndarray, np.random.Generator], np.ndarray]


def _random(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    return rng.integers(0, 3, (len(obs), 4))


def _baseline(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    policy = BaselinePolicy()
    return np.array([policy.act(o.tolist()).as_tuple() for o in obs])


def _timed(run: Callable[[], int]) -> tuple[float, float]:
    """Agent steps per second of ``run`` (which returns its step count): wall, CPU."""
    wall, cpu = time.perf_counter(), time.process_time()
    steps = run()
    return steps / (time.perf_counter() - wall), steps / (time.process_time() - cpu)


def bench_scalar(
    config: EnvConfig, detection: DetectionModel, steps: int, policy: Policy
) -> tuple[float, float]:
    env = LandingEnv(config, detection)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)

    def run(count: int) -> int:
        nonlocal obs
        for _ in range(count):
            obs, _, terminated, truncated, _ = env.step(policy(obs[None], rng)[0])
            if terminated or truncated:
                obs, _ = env.reset()
        return count

    run(20)
    return _timed(lambda: run(steps))


def bench_batch(
    config: EnvConfig, detection: DetectionModel, n: int, steps: int, policy: Policy
) -> tuple[float, float]:
    env = BatchLandingEnv(config, n, detection)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)

    def run(count: int) -> int:
        nonlocal obs
        for _ in range(count):
            obs, *_ = env.step(policy(obs, rng))
        return count * n

    run(5)
    return _timed(lambda: run(max(1, steps // n)))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--n", default="16,64")
    parser.add_argument("--policy", choices=("random", "baseline"), default="random")
    parser.add_argument("--episode-end", choices=("handover", "touchdown"), default="handover")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--config", help="a training config: its environment")
    args = parser.parse_args()
    sizes = [int(v) for v in args.n.split(",") if v]
    env = load_train_config(args.config).env if args.config else EnvConfig()
    config = replace(env, episode_end=args.episode_end)
    detection = load_detection_model()
    policy = _random if args.policy == "random" else _baseline

    def best(fn: Callable[[], tuple[float, float]]) -> tuple[float, float]:
        runs = [fn() for _ in range(max(1, args.repeats))]
        return max(r[0] for r in runs), max(r[1] for r in runs)

    print(
        f"agent steps/s, {args.policy} actions, episode_end={args.episode_end}, "
        f"~{args.steps} steps each, config {args.config or 'default'} (wall clock | CPU time)"
    )
    base = best(lambda: bench_scalar(config, detection, args.steps, policy))
    print(f"LandingEnv (scalar, looped): {base[0]:8.0f} | {base[1]:8.0f}")
    for n in sizes:
        wall, cpu = best(lambda n=n: bench_batch(config, detection, n, args.steps, policy))
        print(
            f"BatchLandingEnv n={n:<3d}:      {wall:8.0f} | {cpu:8.0f}"
            f"   (x{wall / base[0]:.1f} | x{cpu / base[1]:.1f})"
        )
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
