"""The observations a compression fine-tunes on: the teacher's landings, uniform samples.

`collect_observations` flies the float policy (the teacher) over the config's
scenarios and keeps every observation the closed loop asked it about, then adds
observations drawn uniformly over the box those span (`uniform_observations`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hil.learn.compress_config import CompressConfig
from hil.policy.network import BRANCH_SIZES, OBSERVATION_KINDS
from hil.policy.protocol import PolicyWrapper

if TYPE_CHECKING:
    from hil.core.command import Action
    from hil.policy.protocol import Policy

__all__ = ["ObservationSet", "collect_observations", "uniform_observations"]

F32 = NDArray[np.float32]


@dataclass(frozen=True, slots=True)
class ObservationSet:
    """Observations to fine-tune on and to measure agreement with.

    Attributes:
        landing: ``(N, k)`` observations the closed loop asked the teacher for.
        uniform: ``(M, k)`` observations drawn over the observation box.
    """

    landing: F32
    uniform: F32

    def __post_init__(self) -> None:
        for name in ("landing", "uniform"):
            a = getattr(self, name)
            if a.ndim != 2:
                raise ValueError(f"{name}: shape {a.shape}, expected (N, k)")
        if self.landing.shape[1] != self.uniform.shape[1]:
            raise ValueError("landing and uniform observations differ in length")
        if len(self.landing) + len(self.uniform) < 10:
            raise ValueError("expected at least 10 observations")

    @property
    def size(self) -> int:
        """Length of each observation."""
        return int(self.landing.shape[1])


class _MismatchError(Exception):
    """The closed loop fed observations of another length than the teacher reads."""


class _Recorder(PolicyWrapper):
    """A policy wrapper that keeps every observation it is asked about."""

    __slots__ = ("policy", "seen", "size")

    def __init__(self, policy: Policy, size: int) -> None:
        self.policy = policy
        self.size = size
        self.seen: list[tuple[float, ...]] = []

    def act(self, observation: Sequence[float]) -> Action:
        if len(observation) != self.size:
            raise _MismatchError
        self.seen.append(tuple(float(v) for v in observation))
        return self.policy.act(observation)


#: Fallback box of the continuous observation components (paper form, then the
#: extended form's two velocity components) when no landing was recorded.
_DEFAULT_BOX = ((-0.1, 0.0, 0.1, -1.0, -1.0), (0.1, 0.5, 3.0, 1.0, 1.0))


def uniform_observations(
    n: int, low: Sequence[float], high: Sequence[float], kind: str, rng: np.random.Generator
) -> F32:
    """Draw observations uniformly over a box.

    The extended form's previous-action components are a random one-hot per branch.

    Args:
        n: How many.
        low: Lower corner of the continuous components (3 paper, 5 extended).
        high: Upper corner.
        kind: ``paper`` or ``extended``.
        rng: The generator.

    Returns:
        ``(n, k)`` float32.
    """
    cont = rng.uniform(np.asarray(low), np.asarray(high), (n, len(low)))
    if kind == "paper":
        return cont.astype(np.float32)
    onehot = np.zeros((n, 3 * len(BRANCH_SIZES)))
    for b in range(len(BRANCH_SIZES)):
        onehot[np.arange(n), 3 * b + rng.integers(0, 3, n)] = 1.0
    return np.hstack([cont, onehot]).astype(np.float32)


def collect_observations(
    teacher: Policy,
    kind: str,
    config: CompressConfig,
    progress: Callable[[str], None] | None = None,
) -> ObservationSet:
    """Fly the teacher over the config's scenarios and seeds, then add uniform samples.

    Every observation the closed loop asks the teacher about is kept (rendered frames
    and the default detector, as in ``hil land``). When the loop feeds another observation
    form than ``kind`` (an extended policy in a paper-form loop), only the uniform
    samples are used.

    Args:
        teacher: The float policy.
        kind: Its observation form.
        config: Scenarios, seeds, uniform sample count, box margin, seed.
        progress: Called with a line per landing flown.

    Returns:
        The observations.
    """
    from hil.land import run_landing
    from hil.sim.scenario import load_scenario

    size = OBSERVATION_KINDS[kind]
    recorder = _Recorder(teacher, size)
    try:
        for name in config.scenarios:
            scenario = load_scenario(name)
            for seed in config.seeds:
                result = run_landing(scenario, seed, recorder)
                if progress is not None:
                    where = "inside" if result.inside_target else "outside"
                    progress(f"{scenario.name} seed {seed}: {where}, {len(recorder.seen)} obs")
    except _MismatchError:
        recorder.seen.clear()
    landing = np.array(recorder.seen, dtype=np.float32).reshape(-1, size)
    n_cont = 3 if kind == "paper" else 5
    if len(landing):
        lo, hi = landing[:, :n_cont].min(axis=0), landing[:, :n_cont].max(axis=0)
        pad = config.box_margin * np.maximum(hi - lo, 1e-3)
        low, high = (lo - pad).tolist(), (hi + pad).tolist()
    else:
        low, high = list(_DEFAULT_BOX[0][:n_cont]), list(_DEFAULT_BOX[1][:n_cont])
    rng = np.random.default_rng(config.seed)
    uniform = uniform_observations(config.uniform_samples, low, high, kind, rng)
    return ObservationSet(landing, uniform)
