"""The policy's observation, as the paper's published code builds it."""

from __future__ import annotations

from hil.core.geometry import TargetEstimate

__all__ = ["OBSERVATION_SIZE", "denormalize", "observation"]

#: Length of the paper-form observation vector.
OBSERVATION_SIZE = 3


def observation(estimate: TargetEstimate) -> tuple[float, float, float]:
    """Return ``[θ/180, (d2 + 2.5)/30, h/7]`` (θ in degrees, d2 and h in metres)."""
    return (
        estimate.theta_deg / 180.0,
        (estimate.d2_m + 2.5) / 30.0,
        estimate.h_m / 7.0,
    )


def denormalize(obs: tuple[float, float, float]) -> tuple[float, float, float]:
    """Invert `observation`: return ``(θ_deg, d2_m, h_m)``."""
    return (obs[0] * 180.0, obs[1] * 30.0 - 2.5, obs[2] * 7.0)
