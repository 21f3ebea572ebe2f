"""What the wind leaves of the flight controller's velocity tracking, from telemetry.

DJI's velocity loop follows a virtual-stick velocity like a first-order lag, but it
does not reject all of the wind: in a steady wind the aircraft settles at the
commanded velocity plus a drift. The controller knows both sides of that sum, the
command it sent and the ground velocity the aircraft reports, so it can estimate
the drift directly instead of waiting for it to show up as an offset in the image
(which the final stage's integral would take seconds to collect, and which is not
measured at all once the target overfills the frame).

The observer runs the command through the nominal velocity lag (``lag_s``) to get
the velocity the aircraft would fly in still air, and low-pass filters the
difference to the reported velocity with ``filter_s``. It runs in every phase, so
by the handover to the final stage it has converged on the policy's flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DriftEstimate", "drift_update"]

_NS = 1_000_000_000


@dataclass(frozen=True, slots=True)
class DriftEstimate:
    """The drift observer's state (world axes).

    Attributes:
        t_ns: Time of the last update.
        still_air_mps: The commanded velocity passed through the nominal lag.
        drift_mps: Filtered reported-minus-still-air velocity.
    """

    t_ns: int = 0
    still_air_mps: tuple[float, float] = (0.0, 0.0)
    drift_mps: tuple[float, float] = (0.0, 0.0)


def drift_update(
    est: DriftEstimate,
    t_ns: int,
    command_mps: tuple[float, float],
    velocity_mps: tuple[float, float],
    lag_s: float,
    filter_s: float,
) -> DriftEstimate:
    """Advance the observer to ``t_ns``.

    Args:
        est: The state at the previous update.
        t_ns: Now.
        command_mps: The horizontal velocity command in force since ``est.t_ns``
            (world axes).
        velocity_mps: Reported ground velocity now (world axes).
        lag_s: Nominal time constant of the flight controller's velocity loop.
        filter_s: Time constant of the drift's low-pass filter.

    Returns:
        The new state; unchanged but for the time when no time has passed.
    """
    dt = (t_ns - est.t_ns) / _NS
    if dt <= 0:
        return est
    a = 1.0 - math.exp(-dt / lag_s)
    b = 1.0 - math.exp(-dt / filter_s)
    sx = est.still_air_mps[0] + a * (command_mps[0] - est.still_air_mps[0])
    sy = est.still_air_mps[1] + a * (command_mps[1] - est.still_air_mps[1])
    dx = est.drift_mps[0] + b * (velocity_mps[0] - sx - est.drift_mps[0])
    dy = est.drift_mps[1] + b * (velocity_mps[1] - sy - est.drift_mps[1])
    return DriftEstimate(t_ns, (sx, sy), (dx, dy))
