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
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from hil.core.latency import NO_LATENCY, Decision, FrameTiming, next_decision
from hil.core.schedule import CAMERA_FPS, decision_period_ns
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.world import STREAM_PIPELINE

__all__ = [
    "STREAM_PIPELINE",
    "LoopSchedule",
    "PipelineTimings",
]


#: Frames drawn at once: the streams' seeding is computed for a block in numpy.
_BLOCK = 128
_M32 = 0xFFFFFFFF
_M128 = (1 << 128) - 1
# numpy's SeedSequence and PCG64 constants (numpy/random/bit_generator.pyx, pcg64.h).
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
_PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_POOL = 4
_U32 = np.uint32
_SHIFT = _U32(16)


def _words(x: int) -> list[int]:
    """An int >= 0 as numpy's SeedSequence takes it: 32-bit words, low first."""
    out = []
    while True:
        out.append(x & _M32)
        x >>= 32
        if not x:
            return out


def _pcg64_seeds(seed: int, stream: int, first: int, count: int) -> list[tuple[int, int]]:
    """``PCG64(SeedSequence(seed, spawn_key=(stream, n)))``'s (state, inc), n from ``first``.

    numpy's own algorithm, vectorised over ``count`` frames: one generator per frame
    costs ~50 us to seed, most of a run's knob overhead (tools/bench_latency_knobs.py);
    tests/test_land_latency.py checks it against numpy draw for draw.
    """
    run = _words(seed)
    run += [0] * (_POOL - len(run))  # a spawn key pads the run entropy to the pool
    entropy = [np.full(count, w, _U32) for w in (*run, *_words(stream))]
    entropy.append(np.arange(first, first + count, dtype=_U32))
    hash_const = _INIT_A

    def hashmix(value: NDArray[np.uint32]) -> NDArray[np.uint32]:
        nonlocal hash_const
        value = value ^ _U32(hash_const)
        hash_const = (hash_const * _MULT_A) & _M32
        value = value * _U32(hash_const)
        return value ^ (value >> _SHIFT)

    def mix(x: NDArray[np.uint32], y: NDArray[np.uint32]) -> NDArray[np.uint32]:
        r: NDArray[np.uint32] = _U32(_MIX_L) * x - _U32(_MIX_R) * y
        mixed: NDArray[np.uint32] = r ^ (r >> _SHIFT)
        return mixed

    pool = [hashmix(entropy[i]) for i in range(_POOL)]
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                pool[dst] = mix(pool[dst], hashmix(pool[src]))
    for src in range(_POOL, len(entropy)):
        for dst in range(_POOL):
            pool[dst] = mix(pool[dst], hashmix(entropy[src]))
    hash_b, words = _INIT_B, []
    for i in range(8):  # generate_state(4, uint64): 8 words, little-endian pairs
        d = pool[i % _POOL] ^ _U32(hash_b)
        hash_b = (hash_b * _MULT_B) & _M32
        d = d * _U32(hash_b)
        words.append((d ^ (d >> _SHIFT)).astype(np.uint64))
    halves = [(words[2 * k] | (words[2 * k + 1] << np.uint64(32))).tolist() for k in range(4)]
    out = []
    for s0, s1, q0, q1 in zip(*halves, strict=True):
        # pcg_setseq_128_srandom_r: inc = seq << 1 | 1; step; += initstate; step.
        inc = ((((q0 << 64) | q1) << 1) | 1) & _M128
        out.append((((inc + ((s0 << 64) | s1)) * _PCG_MULT + inc) & _M128, inc))
    return out


def _drawer(dist: LatencyDist) -> Callable[[np.random.Generator], float] | None:
    """A latency's draw in ms, clamped at 0 (None: a constant, nothing drawn)."""
    if dist.kind == "normal":
        mean, sd = dist.mean_ms, dist.sd_ms
        return lambda rng: max(float(rng.normal(mean, sd)), 0.0)
    if dist.kind == "lognormal":
        if dist.sd_ms == 0.0:
            value = dist.mean_ms
            return lambda rng: value
        # The mean and sd are the latency's own: solve for the log's mu, sigma.
        sigma2 = math.log1p((dist.sd_ms / dist.mean_ms) ** 2)
        mu, sigma = math.log(dist.mean_ms) - sigma2 / 2, math.sqrt(sigma2)
        return lambda rng: max(float(rng.lognormal(mu, sigma)), 0.0)
    if dist.kind == "empirical":
        samples = dist.samples_ms
        return lambda rng: max(samples[int(rng.integers(len(samples)))], 0.0)
    return None


def _ns(ms: float) -> int:
    return round(ms * 1e6)


class PipelineTimings:
    """Frame ``n`` → its `FrameTiming`, for one run (a callable, memoized)."""

    def __init__(self, params: PipelineParams, seed: int) -> None:
        """Draw for ``params`` from ``seed``.

        Args:
            params: The scenario's ``[pipeline]`` knobs.
            seed: The run's seed (>= 0).
        """
        if seed < 0:
            raise ValueError(f"seed={seed!r}, expected >= 0")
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
        self._drawers = [(_drawer(d), _ns(d.mean_ms)) for d in params.latencies]
        self._cache: dict[int, FrameTiming] = {}
        self._bits = np.random.PCG64(0)  # reseeded per frame (`_pcg64_seeds`)
        self._rng = np.random.Generator(self._bits)

    def __call__(self, n: int) -> FrameTiming:
        """The latencies camera frame ``n`` meets."""
        if not self._random:
            return self._constant
        timing = self._cache.get(n)
        if timing is None:
            self._draw_block(n - n % _BLOCK)
            timing = self._cache[n]
        return timing

    def _draw_block(self, first: int) -> None:
        """Draw frames ``first`` .. ``first + _BLOCK - 1``, each from its own stream."""
        bits, rng, rate = self._bits, self._rng, self.params.frame_drop_rate
        (camera, camera_ns), (process, process_ns), (command, command_ns) = self._drawers
        seeds = _pcg64_seeds(self.seed, STREAM_PIPELINE, first, _BLOCK)
        for n, (state, inc) in enumerate(seeds, first):
            bits.state = {
                "bit_generator": "PCG64",
                "state": {"state": state, "inc": inc},
                "has_uint32": 0,
                "uinteger": 0,
            }
            # The order is fixed: the drop, then each random latency (module docstring).
            dropped = rate > 0.0 and float(rng.random()) < rate
            self._cache[n] = FrameTiming(
                dropped,
                camera_ns if camera is None else _ns(camera(rng)),
                process_ns if process is None else _ns(process(rng)),
                command_ns if command is None else _ns(command(rng)),
            )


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
