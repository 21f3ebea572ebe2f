"""Latency randomisation in training: a per-episode ``[pipeline]`` table (issue 32).

A training config's optional table::

    [latency_randomization]         # off without the table: training unchanged
    total_ms = [0, 400]             # each episode's mean capture -> acting, uniform
    split = [0.5, 0.3, 0.2]         # its camera, process and command shares
    jitter = 0.2                    # per-frame sd, a fraction of each mean (0: constant)
    processed_fps = [4, 8, 15]      # one drawn per episode
    frame_drop_max = 0.05           # each episode's drop rate, uniform in [0, max]

`episode_pipeline` draws a `PipelineParams` from a seed on a stream of its own
(``spawn_key = (STREAM_LATENCY_RANDOM, k)``), so the table moves no other draw of
training. The training environments draw each episode's from the episode's own
scenario seed (itself drawn from the run's seed: `hil.learn.env.episode_pipeline`,
the one place both envs ask), so an episode has one table whichever environment
flies it, and they fly it by the loop's latency rule (`hil.core.latency`) as
`hil land` does (docs/learning.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hil.core.schedule import CAMERA_FPS
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.tomltable import BadValueError, Bound, Checker, list_of

__all__ = [
    "LATENCY_RANDOM_BOUNDS",
    "LATENCY_RANDOM_KEYS",
    "STREAM_LATENCY_RANDOM",
    "LatencyRandomization",
    "episode_pipeline",
    "latency_randomization",
]

#: The random stream of the per-episode tables (the world's are 0-4, docs/decisions.md).
STREAM_LATENCY_RANDOM = 101

#: The range of each number of ``[latency_randomization]`` (docs/learning.md).
LATENCY_RANDOM_BOUNDS: dict[str, Bound] = {
    "[latency_randomization] total_ms": Bound(0.0, 2000.0, "ms", "2 s: far past any tolerance"),
    "[latency_randomization] split": Bound(0.0, 1.0, "", "shares summing to 1"),
    "[latency_randomization] jitter": Bound(0.0, 1.0, "", "sd / mean"),
    "[latency_randomization] processed_fps": Bound(
        1, CAMERA_FPS, "FPS", "at most the camera's 30 FPS", integer=True
    ),
    "[latency_randomization] frame_drop_max": Bound(0.0, 0.5, "", "half the frames"),
}


@dataclass(frozen=True, slots=True)
class LatencyRandomization:
    """What each training episode's ``[pipeline]`` table is drawn from.

    Attributes:
        total_ms: The range of the episode's mean capture → command acting, in ms.
        split: The camera, process and command shares of it (summing to 1).
        jitter: Each latency's per-frame sd as a fraction of its mean (0: constant).
        processed_fps: The rates, one drawn uniformly per episode.
        frame_drop_max: The episode's drop rate is uniform in [0, this].
    """

    total_ms: tuple[float, float] = (0.0, 400.0)
    split: tuple[float, float, float] = (0.5, 0.3, 0.2)
    jitter: float = 0.2
    processed_fps: tuple[int, ...] = (8,)
    frame_drop_max: float = 0.0

    def __post_init__(self) -> None:
        """Check what the TOML checkers cannot see one key at a time."""
        lo, hi = self.total_ms
        if lo > hi:
            raise ValueError(f"total_ms = [{lo}, {hi}]: the low end above the high end")
        if abs(sum(self.split) - 1.0) > 1e-6:
            raise ValueError(f"split = {list(self.split)}: the shares must sum to 1")


def _bound(key: str) -> Checker[Any]:
    return LATENCY_RANDOM_BOUNDS[f"[latency_randomization] {key}"].check


def _pair(value: Any) -> tuple[float, float]:
    check = _bound("total_ms")
    if not isinstance(value, list) or len(value) != 2:
        raise BadValueError("a list [low, high] of ms in [0, 2000]")
    lo, hi = (float(check(v)) for v in value)
    if lo > hi:
        raise BadValueError("a list [low, high] of ms in [0, 2000], low <= high")
    return lo, hi


def _split(value: Any) -> tuple[float, float, float]:
    check = _bound("split")
    if not isinstance(value, list) or len(value) != 3:
        raise BadValueError("a list of 3 shares [camera, process, command] summing to 1")
    shares = tuple(float(check(v)) for v in value)
    if abs(sum(shares) - 1.0) > 1e-6:
        raise BadValueError("a list of 3 shares [camera, process, command] summing to 1")
    return shares[0], shares[1], shares[2]


#: The ``[latency_randomization]`` keys and their checkers (`hil.learn.config`).
LATENCY_RANDOM_KEYS: dict[str, Checker[Any]] = {
    "total_ms": _pair,
    "split": _split,
    "jitter": lambda v: float(_bound("jitter")(v)),
    "processed_fps": list_of(
        _bound("processed_fps"),
        min_len=1,
        max_len=CAMERA_FPS,
        expected="a non-empty list of processed FPS, integers in [1, 30]",
    ),
    "frame_drop_max": lambda v: float(_bound("frame_drop_max")(v)),
}


def latency_randomization(values: dict[str, Any]) -> LatencyRandomization:
    """The randomisation of a checked ``[latency_randomization]`` table (defaults filled)."""
    return LatencyRandomization(**values)


def _dist(mean_ms: float, jitter: float) -> LatencyDist:
    if jitter == 0.0 or mean_ms == 0.0:
        return LatencyDist(mean_ms=mean_ms)
    return LatencyDist("normal", mean_ms, jitter * mean_ms)


def episode_pipeline(rand: LatencyRandomization, seed: int, episode: int) -> PipelineParams:
    """Episode ``episode``'s ``[pipeline]`` table, drawn from ``seed`` alone.

    Args:
        rand: What to draw from.
        seed: The training run's seed.
        episode: The episode's index (any int >= 0: a world's count of resets, say).

    Returns:
        The table: the three latencies (the drawn total split by ``rand.split``,
        each a normal of sd ``jitter`` × its mean, or a constant), the rate and the
        drop rate.
    """
    rng = np.random.default_rng(
        np.random.SeedSequence(seed, spawn_key=(STREAM_LATENCY_RANDOM, episode))
    )
    lo, hi = rand.total_ms
    total = float(rng.uniform(lo, hi)) if hi > lo else lo
    fps = int(rand.processed_fps[int(rng.integers(len(rand.processed_fps)))])
    drop = float(rng.uniform(0.0, rand.frame_drop_max)) if rand.frame_drop_max > 0 else 0.0
    camera, process, command = (_dist(share * total, rand.jitter) for share in rand.split)
    return PipelineParams(
        camera_latency_ms=camera,
        process_latency_ms=process,
        command_latency_ms=command,
        processed_fps=fps,
        frame_drop_rate=drop,
    )
