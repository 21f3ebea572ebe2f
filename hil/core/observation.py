"""The policy's observation, as the paper's published code builds it, and our extension.

``paper`` (3)
    ``[θ/180, (d2 + 2.5)/30, h/7]``.
``extended`` (17)
    The paper's three; the platform's estimated velocity in the body frame (forward,
    right) divided by `VELOCITY_SCALE_MPS` (0 until the track has one); the previous
    action one-hot, 4 branches × 3 (all zero before the first). A memoryless policy
    on the paper's three cannot tell a fast platform from a far one.
"""

from __future__ import annotations

from hil.core.command import Action
from hil.core.geometry import TargetEstimate

__all__ = [
    "OBSERVATION_KINDS",
    "OBSERVATION_SIZE",
    "VELOCITY_SCALE_MPS",
    "denormalize",
    "extended_observation",
    "observation",
]

#: Length of the paper-form observation vector.
OBSERVATION_SIZE = 3
#: Observation name → vector length.
OBSERVATION_KINDS: dict[str, int] = {"paper": OBSERVATION_SIZE, "extended": 17}
#: Divisor of the platform velocity in the extended observation, m/s.
VELOCITY_SCALE_MPS = 3.0


def observation(estimate: TargetEstimate) -> tuple[float, float, float]:
    """Return ``[θ/180, (d2 + 2.5)/30, h/7]`` (θ in degrees, d2 and h in metres)."""
    return (
        estimate.theta_deg / 180.0,
        (estimate.d2_m + 2.5) / 30.0,
        estimate.h_m / 7.0,
    )


def extended_observation(
    estimate: TargetEstimate,
    platform_velocity_body: tuple[float, float] | None,
    previous: Action | None,
) -> tuple[float, ...]:
    """Return the 17-long extended observation (see the module docstring).

    Args:
        estimate: This frame's target estimate.
        platform_velocity_body: The platform's estimated (forward, right) velocity,
            m/s, or None when not known yet.
        previous: The action of the previous decision, or None.

    Returns:
        The vector.
    """
    vf, vr = platform_velocity_body if platform_velocity_body is not None else (0.0, 0.0)
    onehot = [0.0] * 12
    if previous is not None:
        for branch, value in enumerate(previous.as_tuple()):
            onehot[3 * branch + value] = 1.0
    return (
        *observation(estimate),
        vf / VELOCITY_SCALE_MPS,
        vr / VELOCITY_SCALE_MPS,
        *onehot,
    )


def denormalize(obs: tuple[float, float, float]) -> tuple[float, float, float]:
    """Invert `observation`: return ``(θ_deg, d2_m, h_m)``."""
    return (obs[0] * 180.0, obs[1] * 30.0 - 2.5, obs[2] * 7.0)
