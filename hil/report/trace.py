"""What the plots need from one suite run: its `Trace`, and the recorder that builds it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.pipeline import STAGES, StepResult
from hil.sim.world import World

__all__ = ["Trace", "TraceRecorder"]


@dataclass(frozen=True, slots=True)
class Trace:
    """What the plots need from one run, sampled at each processed frame.

    Attributes:
        t_s: Stream time of each sample (the decision tick), s.
        uav: (N, 3) aircraft x, y, z (ENU, m).
        platform: (N, 2) platform centre x, y (m).
        latency_ms: Per stage of `hil.pipeline.STAGES` and ``total``: the (N,)
            wall-clock durations, ms.
        touchdown: Aircraft (x, y) at touchdown, or None.
    """

    t_s: NDArray[np.float64]
    uav: NDArray[np.float64]
    platform: NDArray[np.float64]
    latency_ms: dict[str, NDArray[np.float64]]
    touchdown: tuple[float, float] | None


class TraceRecorder:
    """The ``on_step`` callback of `hil.land.run_landing` that builds a `Trace`."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float, float, float, float]] = []
        self.latency: dict[str, list[float]] = {name: [] for name in (*STAGES, "total")}
        self.world: World | None = None

    def __call__(self, step: StepResult, world: World) -> None:
        """Add the sample of one processed frame."""
        state = world.state
        uav, platform = state.uav, state.platform
        self.rows.append((world.t_ns / 1e9, uav.x, uav.y, uav.z, platform.x, platform.y))
        total = 0.0
        for timing in step.timings:
            ms = timing.duration_ns / 1e6
            self.latency.setdefault(timing.name, []).append(ms)
            total += ms
        self.latency["total"].append(total)
        self.world = world

    def trace(self) -> Trace:
        """The `Trace` of the samples added so far."""
        rows = np.array(self.rows, dtype=np.float64).reshape(-1, 6)
        touchdown = self.world.touchdown if self.world is not None else None
        return Trace(
            t_s=rows[:, 0],
            uav=rows[:, 1:4],
            platform=rows[:, 4:6],
            latency_ms={k: np.array(v, dtype=np.float64) for k, v in self.latency.items()},
            touchdown=(touchdown.uav_x, touchdown.uav_y) if touchdown is not None else None,
        )
