"""The paper's policy network as pure numpy: 3 → 128 → 128 (Swish) → four branches of 3.

The network maps an observation to 12 logits, three per branch (yaw, altitude,
forward, side; docs/architecture.md §5). Deployment is greedy: the arg-max of each branch. This
module is the float reference that training (torch), compression (int8) and the
ONNX export are all checked against, so it holds no I/O and no torch.

Observations:

``paper`` (3)
    ``[θ/180, (d2 + 2.5)/30, h/7]``, the published code's.
``extended`` (17)
    The paper's three, the platform's velocity estimate and the previous action
    (`hil.core.observation.extended_observation`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from hil.core.command import Action
from hil.core.observation import OBSERVATION_KINDS, VELOCITY_SCALE_MPS

__all__ = [
    "BRANCH_SIZES",
    "N_LOGITS",
    "OBSERVATION_KINDS",
    "VELOCITY_SCALE_MPS",
    "MlpParams",
    "MlpPolicy",
    "branch_log_probs",
    "greedy_branches",
    "mlp_logits",
    "swish",
]

F32 = NDArray[np.float32]

#: Choices per branch (0 none, 1, 2), in `Action` field order.
BRANCH_SIZES: tuple[int, ...] = (3, 3, 3, 3)
#: Length of the network's output.
N_LOGITS = sum(BRANCH_SIZES)


def swish(x: F32) -> F32:
    """Swish (SiLU): ``x · sigmoid(x)``, torch's ``nn.SiLU``."""
    out = x / (np.float32(1.0) + np.exp(-x))
    return out.astype(np.float32, copy=False)


@dataclass(frozen=True, slots=True)
class MlpParams:
    """Weights of the policy MLP (float32), ``y = x @ W + b`` per layer.

    Attributes:
        weights: ``W`` per layer, shapes ``(k, h1), (h1, h2), ..., (hn, 12)``.
        biases: ``b`` per layer, matching ``W``'s columns.
        observation: ``paper`` or ``extended`` (see the module docstring).
    """

    weights: tuple[F32, ...]
    biases: tuple[F32, ...]
    observation: str = "paper"

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATION_KINDS:
            raise ValueError(
                f"observation={self.observation!r}, expected one of {sorted(OBSERVATION_KINDS)}"
            )
        if len(self.weights) < 1 or len(self.weights) != len(self.biases):
            raise ValueError("weights and biases must be non-empty and of the same length")
        rows = OBSERVATION_KINDS[self.observation]
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 2 or w.shape[0] != rows or b.shape != (w.shape[1],):
                raise ValueError(
                    f"layer {i}: W{w.shape} b{b.shape}, expected W({rows}, n) and b(n,)"
                )
            rows = w.shape[1]
        if rows != N_LOGITS:
            raise ValueError(f"last layer has {rows} outputs, expected {N_LOGITS}")

    @property
    def input_size(self) -> int:
        """Length of the observation vector."""
        return OBSERVATION_KINDS[self.observation]

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        """Widths of the hidden layers."""
        return tuple(w.shape[1] for w in self.weights[:-1])


def mlp_logits(params: MlpParams, obs: F32) -> F32:
    """Run the network on a batch.

    Args:
        params: The weights.
        obs: ``(N, k)`` observations (float32).

    Returns:
        ``(N, 12)`` logits.
    """
    x = obs
    last = len(params.weights) - 1
    for i, (w, b) in enumerate(zip(params.weights, params.biases, strict=True)):
        x = x @ w + b
        if i < last:
            x = swish(x)
    return x


def greedy_branches(logits: NDArray[np.floating]) -> NDArray[np.int64]:
    """Arg-max of each branch: ``(N, 12)`` logits → ``(N, 4)`` choices in {0, 1, 2}."""
    n = logits.shape[0]
    choices: NDArray[np.int64] = np.argmax(logits.reshape(n, len(BRANCH_SIZES), 3), axis=2)
    return choices


def branch_log_probs(logits: F32, masks: F32 | None = None) -> F32:
    """Per-branch log-probabilities (log-softmax over each group of 3).

    Args:
        logits: ``(N, 12)``.
        masks: Optional ``(N, 12)`` of 0/1: a 0 forbids that choice (ML-Agents'
            ``action_masks``); its log-probability becomes very negative.

    Returns:
        ``(N, 12)`` log-probabilities; each branch's exponentials sum to 1.
    """
    n = logits.shape[0]
    z = logits.reshape(n, len(BRANCH_SIZES), 3).astype(np.float32)
    if masks is not None:
        z = np.where(masks.reshape(z.shape) > 0, z, np.float32(-1e8))
    z = z - z.max(axis=2, keepdims=True)
    out: F32 = (z - np.log(np.exp(z).sum(axis=2, keepdims=True))).astype(np.float32)
    return out.reshape(n, N_LOGITS)


@dataclass(frozen=True, slots=True)
class MlpPolicy:
    """A float MLP in the policy slot (greedy branches).

    Attributes:
        params: The weights.
        label: Name reported in summaries and logs.
    """

    params: MlpParams
    label: str = "mlp"

    @property
    def name(self) -> str:
        """Name reported in summaries."""
        return self.label

    @property
    def observation_kind(self) -> str:
        """``paper`` or ``extended``: what the controller must feed `act`."""
        return self.params.observation

    def logits(self, observations: F32) -> F32:
        """``(N, k)`` observations → ``(N, 12)`` logits."""
        return mlp_logits(self.params, observations)

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation."""
        obs = np.asarray(observation, dtype=np.float32).reshape(1, -1)
        yaw, altitude, forward, side = (int(v) for v in greedy_branches(self.logits(obs))[0])
        return Action(yaw, altitude, forward, side)
