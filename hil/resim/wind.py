"""The wind of a log's day, from the logged velocity and the commands the aircraft got.

Pure: numbers in, numbers out. The model is the simulator's velocity loop
(`hil.sim.uav`): in roll/pitch VELOCITY mode, unsaturated,
``dv/dt = (v_cmd - v)/τ + k_w · w``. Between two logged states (``t0``, ``v0``) and
(``t1``, ``v1``) the commands in force are piecewise constant (each from the time it
took effect, `CommandSample.t_ns`, until the next, or until the command timeout, after
which the aircraft hovers: ``v_cmd`` = 0), so the loop integrates in closed form piece
by piece::

    v1 = A · v0 + Σ_pieces (1 - A_j) · A_after_j · v_cmd_j + β (1 - A) · w

with ``A = exp(-(t1 - t0)/τ)`` and ``β = k_w · dt / (1 - exp(-dt/τ))`` at the
simulator's 10 ms sub-step (k_w · τ in the continuous limit: the steady drift per m/s
of wind; the simulator's own step keeps the estimate the wind that reproduces the
drift there). Each interval gives one estimate of w per axis; the mean wind is their
least-squares fit (the intervals weighted by their coefficient ``β (1 - A)``).

**Which intervals** (each skipped one is counted by reason):

* ``saturated``: at the start of some piece ``|v_cmd - v|`` exceeds 90 % of
  ``a_max · τ``, where the acceleration limit may clip the loop and the linear model
  is wrong;
* ``turning``: the yaw changes by more than `MAX_TURN_DEG` over the interval (a
  BODY command turns with the aircraft; the yaw is interpolated linearly between
  the two states, good only for small turns);
* ``angle``: an ANGLE-mode command (another model);
* ``landed``: either state on the ground.

**Gusts.** The interval estimates scatter around the mean by the gusts (an interval
of 125 ms barely averages a gust of seconds), by the model's misfit and by the log's
stamp jitter. The jitter's share is the **noise floor** (``noise_mps``): each
interval's estimate moves by ``a · δ`` when a state's stamp is ``δ`` off (``a`` the
model's acceleration there) and by ``Δv_cmd / τ · e^(-(t1 - t_j)/τ) · δ`` when the
command that changed at ``t_j`` is; with the stamps' jitter (`stamp_jitter_s`, from
the log's own stamps: ``state_jitter_s`` for the states' times, ``command_jitter_s``
for the commands') the variances add and are divided by the interval's coefficient.
The gusts are what is left over the floor, ``sqrt(scatter² - noise²)``; they are
written as ``[wind] gust_mps`` only when above `GUST_FLOOR_MPS`, the misfit measured
on still-air simulated logs (docs/field-logs.md, "Re-simulation"), else 0; on a real
aircraft the misfit is larger and the figure an upper bound. A log on exact stamps
(hil's own: stream time) has no floor. The gust correlation time comes from the
lag-1 autocorrelation of consecutive intervals' estimates (``τ_g = -Δ / ln ρ``),
default 3 s when it is not in (0, 1).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from hil.core.command import HORIZONTAL_LIMIT_MPS
from hil.sim.uav import UavParams
from hil.sim.world import MAX_STEP_NS

__all__ = [
    "GUST_FLOOR_MPS",
    "MAX_TURN_DEG",
    "CommandSample",
    "StateSample",
    "WindEstimate",
    "estimate_wind",
    "stamp_jitter_s",
]

#: Largest yaw change over an interval used, degrees.
MAX_TURN_DEG = 5.0
#: The gust scatter below which it is taken for the model's misfit, m/s.
GUST_FLOOR_MPS = 0.1
#: The gust correlation time written when the data cannot give one, s.
DEFAULT_GUST_TAU_S = 3.0


@dataclass(frozen=True, slots=True)
class StateSample:
    """The aircraft's logged horizontal velocity and yaw at a stamp.

    Attributes:
        t_ns: Stamp.
        vx: East velocity, m/s.
        vy: North velocity, m/s.
        yaw_deg: Yaw, CCW from east.
        landed: On the ground.
    """

    t_ns: int
    vx: float
    vy: float
    yaw_deg: float
    landed: bool = False


@dataclass(frozen=True, slots=True)
class CommandSample:
    """A flight command as the aircraft took it.

    Attributes:
        t_ns: When it took effect (on the states' clock).
        roll: DJI roll (VELOCITY: forward in BODY, north in GROUND), m/s.
        pitch: DJI pitch (VELOCITY: right in BODY, east in GROUND), m/s.
        velocity: roll/pitch VELOCITY mode (False: ANGLE).
        body: BODY coordinates (False: GROUND).
    """

    t_ns: int
    roll: float
    pitch: float
    velocity: bool = True
    body: bool = True


@dataclass(frozen=True, slots=True)
class WindEstimate:
    """The wind estimated from a log (module docstring).

    Attributes:
        mean_mps: (east, north), m/s.
        gust_mps: The gust std written into the scenario (0 under the floor).
        gust_tau_s: Gust correlation time, s.
        scatter_mps: Std of the interval estimates around the mean (per axis, pooled).
        intervals: Intervals used.
        skipped: Intervals not used, by reason.
        noise_mps: The share of the scatter the stamps' jitter explains (per axis).
    """

    mean_mps: tuple[float, float]
    gust_mps: float
    gust_tau_s: float
    scatter_mps: float
    intervals: int
    skipped: dict[str, int] = field(default_factory=dict)
    noise_mps: float = 0.0


def stamp_jitter_s(stamps: Sequence[int]) -> float:
    """The jitter of a periodic stream's stamps, s: how far each is off its regular grid.

    From second differences, which a steady rate cancels: on a grid with white jitter
    of std σ, ``s[k+1] - 2 s[k] + s[k-1]`` has variance ``6 σ²``. A step longer than
    1.5 median periods (a dropped sample) leaves its differences out: the median, since
    the drops lengthen the mean, and 1.5, which parts a step from a double one for any
    jitter up to a fifth of the period (a step is at most 1.2 periods, a double one at
    least 1.8).

    Args:
        stamps: The stream's stamps, ns (any order; repeats are dropped).

    Returns:
        σ, s; 0 for fewer than 5 distinct stamps.
    """
    s = np.unique(np.asarray(stamps, dtype=np.int64))
    if len(s) < 5:
        return 0.0
    steps = np.diff(s).astype(np.float64)
    limit = 1.5 * float(np.median(steps))
    second = steps[1:] - steps[:-1]
    ok = (steps[1:] <= limit) & (steps[:-1] <= limit)
    if not ok.any():
        return 0.0
    return float(np.sqrt(np.mean(second[ok] ** 2) / 6.0)) * 1e-9


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def _clamp(v: float) -> float:
    """As the simulator reads a command (`hil.sim.uav`): NaN counts as 0."""
    if v != v:
        return 0.0
    return max(-HORIZONTAL_LIMIT_MPS, min(HORIZONTAL_LIMIT_MPS, v))


def _edges(
    t0: int, t1: int, commands: Sequence[CommandSample], cmd_t: list[int], timeout: int
) -> list[int]:
    """Piece boundaries: the interval's ends, commands taking effect, their expiries."""
    cuts = {t0, t1}
    lo = int(np.searchsorted(cmd_t, t0, side="right")) - 1
    for c in commands[max(lo, 0) :]:
        if c.t_ns >= t1:
            break
        for t in (c.t_ns, c.t_ns + timeout + 1):
            if t0 < t < t1:
                cuts.add(t)
    return sorted(cuts)


def _gust_tau(dev: np.ndarray, starts: list[int]) -> float:
    """The gusts' correlation time from consecutive intervals' lag-1 autocorrelation, s."""
    # The next interval starts where this one ends.
    spacing = float(np.median(np.diff(starts))) if len(starts) > 1 else 0.0
    pairs = [i for i in range(len(starts) - 1) if starts[i + 1] - starts[i] <= 1.5 * spacing]
    if len(pairs) < 10:
        return DEFAULT_GUST_TAU_S
    now, then = dev[pairs], dev[[i + 1 for i in pairs]]
    den = float(np.sum(now**2))
    rho = float(np.sum(now * then)) / den if den > 0 else 0.0
    if 0.0 < rho < 1.0:
        return min(max(-spacing * 1e-9 / math.log(rho), 0.1), 600.0)
    return DEFAULT_GUST_TAU_S


def estimate_wind(
    states: Sequence[StateSample],
    commands: Sequence[CommandSample],
    params: UavParams | None = None,
    *,
    state_jitter_s: float = 0.0,
    command_jitter_s: float = 0.0,
) -> WindEstimate | None:
    """Estimate the mean wind (and the gusts) from logged states and commands.

    Args:
        states: The aircraft's states, by stamp.
        commands: The commands, by the time they took effect.
        params: The aircraft model (default: the simulator's).
        state_jitter_s: How far a state's stamp may be off its instant (std, s).
        command_jitter_s: How far a command's may be off when it took effect (std, s).

    Returns:
        The estimate, or None when no interval is usable.
    """
    params = params or UavParams()
    tau = params.horizontal_tau_s
    timeout = params.command_timeout_ns
    dt = MAX_STEP_NS * 1e-9
    beta = params.wind_coupling_per_s * dt / (1.0 - math.exp(-dt / tau))
    sat = 0.9 * params.horizontal_accel_mps2 * tau
    states = sorted(states, key=lambda s: s.t_ns)
    commands = sorted(commands, key=lambda c: c.t_ns)
    cmd_t = [c.t_ns for c in commands]
    cmd_set = set(cmd_t)
    skipped = dict.fromkeys(("saturated", "turning", "angle", "landed"), 0)
    coeffs: list[float] = []
    ys: list[tuple[float, float]] = []
    starts: list[int] = []
    noise: list[float] = []  # each interval's variance from the jitter, both axes
    for s0, s1 in itertools.pairwise(states):
        if s1.t_ns <= s0.t_ns:
            continue
        if s0.landed or s1.landed:
            skipped["landed"] += 1
            continue
        turn = _wrap(s1.yaw_deg - s0.yaw_deg)
        if abs(turn) > MAX_TURN_DEG:
            skipped["turning"] += 1
            continue
        edges = _edges(s0.t_ns, s1.t_ns, commands, cmd_t, timeout)
        vx, vy = s0.vx, s0.vy
        reason = ""
        # The jitter's share: the states' accelerations, the commands' steps.
        span = (s1.t_ns - s0.t_ns) * 1e-9
        a0: tuple[float, float] | None = None
        last = (0.0, 0.0)
        var_cmd = 0.0
        for a, b in itertools.pairwise(edges):
            i = int(np.searchsorted(cmd_t, a, side="right")) - 1
            cmd = commands[i] if i >= 0 and a - commands[i].t_ns <= timeout else None
            if cmd is None:
                vcx = vcy = 0.0
            elif not cmd.velocity:
                reason = "angle"
                break
            elif cmd.body:
                f = ((a + b) / 2 - s0.t_ns) / (s1.t_ns - s0.t_ns)
                psi = math.radians(s0.yaw_deg + turn * f)
                fwd, right = _clamp(cmd.roll), _clamp(cmd.pitch)
                vcx = fwd * math.cos(psi) + right * math.sin(psi)
                vcy = fwd * math.sin(psi) - right * math.cos(psi)
            else:
                vcx, vcy = _clamp(cmd.pitch), _clamp(cmd.roll)
            if math.hypot(vcx - vx, vcy - vy) > sat:
                reason = "saturated"
                break
            if a0 is None:
                a0 = ((vcx - vx) / tau, (vcy - vy) / tau)
            elif a in cmd_set or a - timeout - 1 in cmd_set:  # a command's step, or expiry
                after = math.exp(-2.0 * (s1.t_ns - a) * 1e-9 / tau)
                var_cmd += ((vcx - last[0]) ** 2 + (vcy - last[1]) ** 2) * after / tau**2
            last = (vcx, vcy)
            decay = math.exp(-(b - a) * 1e-9 / tau)
            vx = decay * vx + (1.0 - decay) * vcx
            vy = decay * vy + (1.0 - decay) * vcy
        if reason:
            skipped[reason] += 1
            continue
        coeff = beta * (1.0 - math.exp(-(s1.t_ns - s0.t_ns) * 1e-9 / tau))
        a0 = a0 or (0.0, 0.0)
        a1 = ((last[0] - s1.vx) / tau, (last[1] - s1.vy) / tau)
        decay_all = math.exp(-span / tau)
        var_state = a1[0] ** 2 + a1[1] ** 2 + decay_all**2 * (a0[0] ** 2 + a0[1] ** 2)
        var = state_jitter_s**2 * var_state + command_jitter_s**2 * var_cmd
        noise.append(var / coeff**2)
        coeffs.append(coeff)
        ys.append((s1.vx - vx, s1.vy - vy))
        starts.append(s0.t_ns)
    if not coeffs:
        return None
    weights = np.asarray(coeffs)
    y = np.asarray(ys)
    mean = (weights @ y) / float(weights @ weights)
    dev = y / weights[:, None] - mean  # each interval's own estimate, less the mean
    scatter = float(np.sqrt(np.mean(dev**2))) if len(weights) > 1 else 0.0
    # Per axis, as the scatter: half of each interval's two-axis variance.
    floor = math.sqrt(float(np.mean(noise)) / 2.0) if len(weights) > 1 else 0.0
    left = math.sqrt(max(scatter**2 - floor**2, 0.0))
    tau_g = _gust_tau(dev, starts) if left > GUST_FLOOR_MPS else DEFAULT_GUST_TAU_S
    gust = left if left > GUST_FLOOR_MPS else 0.0
    return WindEstimate(
        mean_mps=(float(mean[0]), float(mean[1])),
        gust_mps=gust,
        gust_tau_s=tau_g,
        scatter_mps=scatter,
        intervals=len(weights),
        skipped={k: v for k, v in skipped.items() if v},
        noise_mps=floor,
    )
