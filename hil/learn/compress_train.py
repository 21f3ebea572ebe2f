"""The student network of a compression: pruning and distillation fine-tuning (torch).

The student is the float network being pruned (`prune`: by ``|w| · rms(input)``
over all layers together, or whole hidden units first, `remove_units`) and
fine-tuned (`fine_tune`: cross-entropy to the teacher's greedy choices plus the KL
divergence to its branch probabilities) while seeing the integer arithmetic of the
int8 network (fake quantization with straight-through gradients: int16 inputs,
per-output-channel int8 weights, int16 pre-activations and activations).

torch is imported when a function runs (it is heavy); `deterministic_torch` makes
its runs repeatable.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from hil.learn.compress_config import CompressConfig
from hil.policy.int_kernels import INPUT_MAX, swish_exponent
from hil.policy.network import OBSERVATION_KINDS, MlpParams

if TYPE_CHECKING:
    import torch

__all__ = ["Student", "deterministic_torch", "fine_tune", "prune", "remove_units"]


@contextlib.contextmanager
def deterministic_torch(seed: int) -> Iterator[None]:
    """One CPU thread, deterministic algorithms and a seed; restores the old settings."""
    import torch

    threads = torch.get_num_threads()
    det = torch.are_deterministic_algorithms_enabled()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    torch.manual_seed(seed)
    try:
        yield
    finally:
        torch.use_deterministic_algorithms(det)
        torch.set_num_threads(threads)


def _ste(x: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """``q`` forward, identity backward (straight-through estimator)."""
    return x + (q - x).detach()


def _fake_codes(x: torch.Tensor, m: int) -> torch.Tensor:
    """Round to int16 codes of unit ``2^-m``, as the integer network does."""
    import torch

    unit = 2.0**-m
    return torch.clamp(torch.round(x / unit), -32768, 32767) * unit


@dataclass(slots=True)
class Student:
    """The network being pruned and fine-tuned (torch, float32)."""

    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    masks: list[torch.Tensor]
    input_scale: torch.Tensor
    exponents: list[int] = field(default_factory=list)

    @classmethod
    def from_params(cls, params: MlpParams, input_scale: NDArray[np.float64]) -> Student:
        """The float network as a trainable student, no weight masked yet."""
        import torch

        weights = [torch.tensor(w, requires_grad=True) for w in params.weights]
        biases = [torch.tensor(b, requires_grad=True) for b in params.biases]
        masks = [torch.ones_like(w, dtype=torch.bool) for w in weights]
        scale = torch.tensor(input_scale, dtype=torch.float32)
        return cls(weights, biases, masks, scale)

    def params(self) -> MlpParams:
        """The student's weights (pruned ones zero) as float32 `MlpParams`."""
        ws = tuple(
            (w * m).detach().numpy().astype(np.float32)
            for w, m in zip(self.weights, self.masks, strict=True)
        )
        bs = tuple(b.detach().numpy().astype(np.float32) for b in self.biases)
        return MlpParams(ws, bs, _KIND[len(self.weights[0])])

    def forward(
        self, x: torch.Tensor, *, quant: bool, upto: int | None = None
    ) -> tuple[torch.Tensor, list[torch.Tensor]]:
        """Logits (or layer ``upto``'s pre-activation) and each layer's input."""
        import torch

        if quant:
            s = self.input_scale
            x = _ste(x, torch.clamp(torch.round(x / s), -INPUT_MAX, INPUT_MAX) * s)
        s_in = self.input_scale
        inputs = []
        last = len(self.weights) - 1
        pre = x
        for i, (w, b, m) in enumerate(zip(self.weights, self.biases, self.masks, strict=True)):
            inputs.append(x)
            w = w * m
            if quant:
                w_eff = w * s_in[:, None]
                step = w_eff.detach().abs().amax(dim=0).clamp_min(1e-30) / 127.0
                w = _ste(w, torch.round(w_eff / step) * step / s_in[:, None])
            pre = x @ w + b
            if i in (upto, last):
                break
            if quant:
                exp = self.exponents[i]
                pre = _ste(pre, _fake_codes(pre, exp))
            x = torch.nn.functional.silu(pre)
            if quant:
                x = _ste(x, _fake_codes(x, exp))
                s_in = torch.full((x.shape[1],), 2.0**-exp)
        return pre, inputs

    def calibrate(self, x: torch.Tensor, headroom: float) -> None:
        """Choose each hidden layer's Swish exponent.

        Its int16 codes reach ``headroom`` x the largest pre-activation seen, the
        earlier layers computed as in the int8 network.
        """
        import torch

        self.exponents = []
        with torch.no_grad():
            for i in range(len(self.weights) - 1):
                pre, _ = self.forward(x, quant=True, upto=i)
                self.exponents.append(swish_exponent(headroom * float(pre.abs().max())))

    def input_rms(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Root mean square of each layer's inputs (float network)."""
        import torch

        with torch.no_grad():
            _, inputs = self.forward(x, quant=False)
        return [torch.sqrt((a * a).mean(dim=0)) for a in inputs]


_KIND = {n: kind for kind, n in OBSERVATION_KINDS.items()}


def prune(student: Student, x: torch.Tensor, sparsity: float) -> None:
    """Zero the weights of smallest ``|w| · rms(input)`` until ``sparsity`` of all are."""
    import torch

    rms = student.input_rms(x)
    scores = [
        ((w.detach() * m).abs() * r[:, None]).masked_fill(~m, -1.0)
        for w, m, r in zip(student.weights, student.masks, rms, strict=True)
    ]
    flat = torch.cat([s.reshape(-1) for s in scores])
    n_zero = round(sparsity * flat.numel())
    if n_zero <= int((flat < 0).sum()):
        return
    # The n_zero-th smallest score; ties broken by position (stable sort: deterministic).
    order = torch.sort(flat, stable=True).indices
    keep = torch.ones_like(flat, dtype=torch.bool)
    keep[order[:n_zero]] = False
    at = 0
    for i, m in enumerate(student.masks):
        n = m.numel()
        student.masks[i] = keep[at : at + n].reshape(m.shape) & m
        at += n


def remove_units(student: Student, x: torch.Tensor, widths: Sequence[int]) -> None:
    """Keep the ``widths[i]`` hidden units of layer ``i`` with the largest importance."""
    import torch

    for i, width in enumerate(widths):
        rms = student.input_rms(x)[i + 1]  # the units' activations
        out_w = student.weights[i + 1].detach() * student.masks[i + 1]
        importance = rms * out_w.norm(dim=1)
        if width >= len(importance):
            continue
        keep = torch.sort(torch.sort(importance, descending=True, stable=True).indices[:width])
        idx = keep.values

        def cols(t: torch.Tensor, idx: torch.Tensor = idx) -> torch.Tensor:
            return t[:, idx].detach().clone()

        def rows(t: torch.Tensor, idx: torch.Tensor = idx) -> torch.Tensor:
            return t[idx].detach().clone()

        student.weights[i] = cols(student.weights[i]).requires_grad_(True)
        student.masks[i] = cols(student.masks[i])
        student.biases[i] = rows(student.biases[i]).requires_grad_(True)
        student.weights[i + 1] = rows(student.weights[i + 1]).requires_grad_(True)
        student.masks[i + 1] = rows(student.masks[i + 1])


def _distill_loss(
    logits: torch.Tensor, labels: torch.Tensor, soft: torch.Tensor, kl_weight: float
) -> torch.Tensor:
    """Cross-entropy to the teacher's greedy choices plus KL to its branch probabilities."""
    import torch

    z = logits.reshape(-1, 3)
    log_p = torch.log_softmax(z, dim=1)
    ce = torch.nn.functional.nll_loss(log_p, labels.reshape(-1))
    if kl_weight == 0:
        return ce
    kl = torch.nn.functional.kl_div(log_p, soft.reshape(-1, 3), reduction="batchmean")
    return ce + kl_weight * kl


def fine_tune(
    student: Student,
    x: torch.Tensor,
    labels: torch.Tensor,
    soft: torch.Tensor,
    config: CompressConfig,
    gen: torch.Generator,
) -> float:
    """Fine-tune with fake quantization; masked weights stay zero. Returns the last loss."""
    import torch

    params = [*student.weights, *student.biases]
    opt = torch.optim.Adam(params, lr=config.learning_rate)
    mean_loss = math.nan
    for _ in range(config.epochs):
        total, count = 0.0, 0
        for idx in torch.split(torch.randperm(len(x), generator=gen), config.batch_size):
            logits, _ = student.forward(x[idx], quant=True)
            loss = _distill_loss(logits, labels[idx], soft[idx], config.kl_weight)
            opt.zero_grad()
            loss.backward()  # type: ignore[no-untyped-call]
            opt.step()
            with torch.no_grad():
                for w, m in zip(student.weights, student.masks, strict=True):
                    w.mul_(m)
            total += float(loss.detach()) * len(idx)
            count += len(idx)
        mean_loss = total / max(count, 1)
    return mean_loss
