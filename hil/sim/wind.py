"""Horizontal wind: a steady mean plus Ornstein–Uhlenbeck gusts.

Each horizontal axis carries an independent Ornstein–Uhlenbeck gust with stationary
standard deviation ``gust_mps`` and correlation time ``gust_tau_s``. The gust is drawn
on a fixed grid of stream time (`GUST_GRID_NS`, every 100 ms) with the exact OU
transition ``g' = ρ·g + σ·sqrt(1 - ρ²)·n``, ``ρ = exp(-Δ/τ)``, starting from the
stationary distribution, and is linearly interpolated between grid points (which
lowers the variance between grid points by under 2 % with the defaults). The wind at
a time therefore depends only on the time and the generator, never on the caller's
step sizes. Draws per grid point: x then y, two standard normals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GUST_GRID_NS",
    "GustCell",
    "WindParams",
    "WindState",
    "advance_cells",
    "initial_wind_state",
    "step_wind",
    "wind_at",
    "wind_state_of",
]

#: One gust draw per axis every 100 ms of stream time.
GUST_GRID_NS = 100_000_000


@dataclass(frozen=True, slots=True)
class WindParams:
    """The wind field (uniform in space).

    Attributes:
        mean_mps: Mean wind (east, north), m/s, the direction the air moves to.
        gust_mps: Stationary standard deviation of the gusts per axis, m/s (0 = none).
        gust_tau_s: Correlation time of the gusts, s (3 s: gusts of a few seconds).
    """

    mean_mps: tuple[float, float] = (0.0, 0.0)
    gust_mps: float = 0.0
    gust_tau_s: float = 3.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in self.mean_mps) or len(self.mean_mps) != 2:
            raise ValueError(f"WindParams.mean_mps={self.mean_mps!r}, expected two numbers")
        if not (math.isfinite(self.gust_mps) and self.gust_mps >= 0):
            raise ValueError(f"WindParams.gust_mps={self.gust_mps!r}, expected >= 0")
        if not (math.isfinite(self.gust_tau_s) and self.gust_tau_s > 0):
            raise ValueError(f"WindParams.gust_tau_s={self.gust_tau_s!r}, expected > 0")


@dataclass(frozen=True, slots=True)
class WindState:
    """The wind now and the gust grid around it.

    Attributes:
        t_ns: Stream time.
        x: Wind east, m/s (mean + gust).
        y: Wind north, m/s.
        cell_ns: Time of the grid point at or before ``t_ns``.
        gust0: Gust (x, y) at ``cell_ns``.
        gust1: Gust (x, y) at ``cell_ns + GUST_GRID_NS``.
    """

    t_ns: int
    x: float
    y: float
    cell_ns: int
    gust0: tuple[float, float]
    gust1: tuple[float, float]

    @property
    def velocity(self) -> tuple[float, float]:
        """The wind (east, north), m/s."""
        return (self.x, self.y)


def _ou_next(
    gust: tuple[float, float], params: WindParams, rng: np.random.Generator
) -> tuple[float, float]:
    rho = math.exp(-GUST_GRID_NS * 1e-9 / params.gust_tau_s)
    scale = params.gust_mps * math.sqrt(1.0 - rho * rho)
    nx = float(rng.standard_normal())
    ny = float(rng.standard_normal())
    return (rho * gust[0] + scale * nx, rho * gust[1] + scale * ny)


#: The gust grid around a time: the cell's start and the gusts at both its ends.
GustCell = tuple[int, tuple[float, float], tuple[float, float]]


def wind_at(t_ns: int, cell: GustCell, params: WindParams) -> tuple[float, float]:
    """The wind (east, north) at a time inside a gust cell.

    Args:
        t_ns: The time, in ``[cell start, cell start + GUST_GRID_NS)``.
        cell: ``(cell_ns, gust0, gust1)``.
        params: The wind field.

    Returns:
        Mean plus the gust interpolated linearly across the cell.
    """
    cell_ns, g0, g1 = cell
    frac = (t_ns - cell_ns) / GUST_GRID_NS
    mx, my = params.mean_mps
    return (mx + g0[0] + (g1[0] - g0[0]) * frac, my + g0[1] + (g1[1] - g0[1]) * frac)


def advance_cells(
    t_ns: int, cell: GustCell, params: WindParams, rng: np.random.Generator
) -> GustCell:
    """Move the gust grid forward to the cell holding ``t_ns`` (the one implementation).

    Args:
        t_ns: The time to reach.
        cell: ``(cell_ns, gust0, gust1)`` now.
        params: The wind field.
        rng: The wind's random stream (two normals per grid point crossed).

    Returns:
        The cell holding ``t_ns``.
    """
    cell_ns, g0, g1 = cell
    if t_ns < cell_ns + GUST_GRID_NS:
        return cell
    while t_ns >= cell_ns + GUST_GRID_NS:
        cell_ns += GUST_GRID_NS
        g0, g1 = g1, _ou_next(g1, params, rng)
    return (cell_ns, g0, g1)


def initial_wind_state(params: WindParams, rng: np.random.Generator) -> WindState:
    """Return the wind at time 0, its gusts drawn from the stationary distribution.

    Args:
        params: The wind field.
        rng: The wind's random stream (four normals are drawn here).

    Returns:
        The state.
    """
    sigma = params.gust_mps
    g0 = (sigma * float(rng.standard_normal()), sigma * float(rng.standard_normal()))
    g1 = _ou_next(g0, params, rng)
    x, y = wind_at(0, (0, g0, g1), params)
    return WindState(t_ns=0, x=x, y=y, cell_ns=0, gust0=g0, gust1=g1)


def step_wind(
    state: WindState, params: WindParams, dt_ns: int, rng: np.random.Generator
) -> WindState:
    """Advance the wind by one step.

    Args:
        state: The wind at the start of the step.
        params: The wind field.
        dt_ns: Step length in ns.
        rng: The wind's random stream (two normals per grid point crossed).

    Returns:
        The wind at the end of the step.
    """
    if dt_ns <= 0:
        return state
    t_ns = state.t_ns + dt_ns
    cell = advance_cells(t_ns, (state.cell_ns, state.gust0, state.gust1), params, rng)
    return wind_state_of(t_ns, cell, params)


def wind_state_of(t_ns: int, cell: GustCell, params: WindParams) -> WindState:
    """The `WindState` at a time inside a gust cell."""
    x, y = wind_at(t_ns, cell, params)
    return WindState(t_ns=t_ns, x=x, y=y, cell_ns=cell[0], gust0=cell[1], gust1=cell[2])
