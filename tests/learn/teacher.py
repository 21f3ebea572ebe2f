"""A float teacher for the learning tests: the paper-form MLP fitted to the baseline.

`baseline_teacher` fits 3 → 128 → 128 (Swish) → 12 by supervised learning on the
`BaselinePolicy`'s choices over sampled observations (torch on CPU, one thread,
fixed seed, a few seconds) and returns float `MlpParams`. Cached per process: every
test module that imports it shares one fit.
"""

from __future__ import annotations

import functools

import numpy as np
import torch
from numpy.typing import NDArray

from hil.policy.baseline import BaselinePolicy
from hil.policy.network import MlpParams

__all__ = ["baseline_labels", "baseline_teacher", "teacher_observations"]


def teacher_observations(n: int, seed: int) -> NDArray[np.float32]:
    """Paper-form observations: half near the landing states, half over a wide box."""
    rng = np.random.default_rng(seed)
    near = np.column_stack(
        [
            rng.normal(0.0, 0.01, n // 2),  # θ/180: the target is kept near the centre
            rng.uniform(0.06, 0.32, n // 2),  # (d2 + 2.5) / 30: d2 in -0.7..7 m
            rng.uniform(0.14, 1.3, n // 2),  # h / 7: 1..9 m
        ]
    )
    wide = rng.uniform((-0.06, 0.0, 0.1), (0.06, 0.5, 3.0), (n - n // 2, 3))
    return np.vstack([near, wide]).astype(np.float32)


def baseline_labels(obs: NDArray[np.float32]) -> NDArray[np.int64]:
    """The baseline's four branch choices for each observation, ``(N, 4)``."""
    policy = BaselinePolicy()
    return np.array([policy.act(tuple(map(float, o))).as_tuple() for o in obs], dtype=np.int64)


@functools.cache
def baseline_teacher(seed: int = 0, n: int = 16_000, epochs: int = 20) -> MlpParams:
    """Fit the paper-form network to the baseline controller.

    Inputs are standardised for the fit and the standardisation folded into the
    first layer afterwards, so the result reads raw observations.
    """
    torch.manual_seed(seed)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        obs = teacher_observations(n, seed)
        labels = torch.from_numpy(baseline_labels(obs))
        mean, std = obs.mean(axis=0), obs.std(axis=0)
        x = torch.from_numpy((obs - mean) / std)
        net = torch.nn.Sequential(
            torch.nn.Linear(3, 128),
            torch.nn.SiLU(),
            torch.nn.Linear(128, 128),
            torch.nn.SiLU(),
            torch.nn.Linear(128, 12),
        )
        opt = torch.optim.Adam(net.parameters(), lr=3e-3)
        sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
        gen = torch.Generator().manual_seed(seed)
        for _ in range(epochs):
            for idx in torch.randperm(n, generator=gen).split(256):
                logits = net(x[idx]).reshape(-1, 4, 3)
                loss = torch.nn.functional.cross_entropy(
                    logits.reshape(-1, 3), labels[idx].reshape(-1)
                )
                opt.zero_grad()
                loss.backward()
                opt.step()
            sched.step()
    finally:
        torch.set_num_threads(threads)
    layers = [m for m in net if isinstance(m, torch.nn.Linear)]
    weights = [m.weight.detach().numpy().T.astype(np.float64) for m in layers]
    biases = [m.bias.detach().numpy().astype(np.float64) for m in layers]
    # x' = (x - mean) / std  →  x' @ W + b = x @ (W / std) + (b - (mean / std) @ W)
    biases[0] = biases[0] - (mean / std) @ weights[0]
    weights[0] = weights[0] / std[:, None]
    return MlpParams(
        tuple(w.astype(np.float32) for w in weights),
        tuple(b.astype(np.float32) for b in biases),
        "paper",
    )
