"""The ``[pipeline]`` knobs drawn per camera frame from the run's seed.

Frame ``n``'s draws come from its own generator, ``spawn_key = (STREAM_PIPELINE, n)``
(docs/architecture.md §4), in a fixed order: the drop, then the camera, process and
command latencies that are random. So they depend on the seed and ``n`` alone: which
frames the pipeline takes changes none of them, and no other stream of the world
moves when the knobs are added. Constant knobs draw nothing.

`LoopSchedule` is the run's sequence of decisions (`hil.core.latency.next_decision`
over these timings): `hil.land.run_landing`, the lockstep nodes of ``hil up
--lockstep`` and the training env all take their decisions from it, so one scenario
and seed fly one loop in each.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from hil.core.latency import NO_LATENCY, Decision, FrameTiming, next_decision
from hil.core.schedule import CAMERA_FPS, decision_period_ns
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.world import STREAM_PIPELINE

__all__ = [
    "STREAM_PIPELINE",
    "LoopSchedule",
    "PipelineTimings",
]


def _draw_ms(dist: LatencyDist, rng: np.random.Generator) -> float:
    """One latency in ms, clamped at 0."""
    if dist.kind == "normal":
        value = float(rng.normal(dist.mean_ms, dist.sd_ms))
    elif dist.kind == "lognormal":
        if dist.sd_ms == 0.0:
            value = dist.mean_ms
        else:
            # The mean and sd are the latency's own: solve for the log's mu, sigma.
            sigma2 = math.log1p((dist.sd_ms / dist.mean_ms) ** 2)
            mu = math.log(dist.mean_ms) - sigma2 / 2
            value = float(rng.lognormal(mu, math.sqrt(sigma2)))
    elif dist.kind == "empirical":
        value = dist.samples_ms[int(rng.integers(len(dist.samples_ms)))]
    else:
        value = dist.mean_ms
    return max(value, 0.0)


def _ns(ms: float) -> int:
    return round(ms * 1e6)


class PipelineTimings:
    """Frame ``n`` → its `FrameTiming`, for one run (a callable, memoized)."""

    def __init__(self, params: PipelineParams, seed: int) -> None:
        """Draw for ``params`` from ``seed``.

        Args:
            params: The scenario's ``[pipeline]`` knobs.
            seed: The run's seed.
        """
        self.params = params
        self.seed = seed
        self._random = params.frame_drop_rate > 0.0 or any(d.is_random for d in params.latencies)
        camera, process, command = params.latencies
        self._constant = (
            NO_LATENCY
            if params.is_default
            else FrameTiming(
                camera_ns=_ns(camera.mean_ms),
                process_ns=_ns(process.mean_ms),
                command_ns=_ns(command.mean_ms),
            )
        )
        self._cache: dict[int, FrameTiming] = {}

    def __call__(self, n: int) -> FrameTiming:
        """The latencies camera frame ``n`` meets."""
        if not self._random:
            return self._constant
        timing = self._cache.get(n)
        if timing is None:
            timing = self._cache[n] = self._draw(n)
        return timing

    def _draw(self, n: int) -> FrameTiming:
        key = (STREAM_PIPELINE, n)
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=key))
        rate = self.params.frame_drop_rate
        dropped = rate > 0.0 and float(rng.random()) < rate
        camera, process, command = (
            _ns(_draw_ms(d, rng)) if d.is_random else _ns(d.mean_ms) for d in self.params.latencies
        )
        return FrameTiming(dropped, camera, process, command)


class LoopSchedule:
    """The decisions of one run, in order, computed as they are asked for.

    Decision ``k`` depends on the knobs, the seed and the timeout alone (never on the
    world), so every process of a lockstep run computes the same sequence.

    Args:
        params: The scenario's ``[pipeline]`` knobs.
        seed: The run's seed.
        timeout_ns: No decision starts after this instant (the scenario's timeout).
    """

    def __init__(self, params: PipelineParams, seed: int, timeout_ns: int) -> None:
        self.timings = PipelineTimings(params, seed)
        self.period_ns = decision_period_ns(params.processed_fps)
        self.timeout_ns = timeout_ns
        self._decisions: list[Decision] = []
        self._seqs: set[int] = set()
        self._ended = False
        self._lock = threading.Lock()  # a lockstep node asks from two threads

    def _extend(self) -> bool:
        """Compute one more decision; False once past the horizon."""
        if self._ended:
            return False
        prev = self._decisions[-1] if self._decisions else None
        nxt = next_decision(prev, self.timings, CAMERA_FPS, self.period_ns, self.timeout_ns)
        if nxt is None:
            self._ended = True
            return False
        self._decisions.append(nxt)
        self._seqs.add(nxt.seq)
        return True

    def decision(self, k: int) -> Decision | None:
        """Decision ``k`` (from 0), or None when it would start past the timeout."""
        with self._lock:
            while len(self._decisions) <= k:
                if not self._extend():
                    return None
            return self._decisions[k]

    def is_decision_frame(self, n: int) -> bool:
        """Whether the pipeline takes camera frame ``n`` (the frames to render)."""
        with self._lock:
            while not self._decisions or self._decisions[-1].seq < n:
                if not self._extend():
                    break
            return n in self._seqs
