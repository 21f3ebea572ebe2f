"""What a compression did: per pruning step and as a whole (`hil compress` prints it)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from hil.policy.wrappers import BRANCHES

__all__ = ["CompressReport", "StepReport"]


@dataclass(frozen=True, slots=True)
class StepReport:
    """One pruning step.

    Attributes:
        target_sparsity: The schedule's value (None for the unit-removal step).
        sparsity: ``1 - nonzero / float weights``: removed units count as pruned.
        hidden: Hidden widths.
        bytes: Size of the int8 file.
        agreement_landing: Per branch, on the validation landing observations.
        agreement_uniform: Per branch, on the validation uniform observations.
        loss: Last fine-tuning epoch's mean loss.
    """

    target_sparsity: float | None
    sparsity: float
    hidden: tuple[int, ...]
    bytes: int
    agreement_landing: tuple[float, ...]
    agreement_uniform: tuple[float, ...]
    loss: float

    def to_json(self) -> dict[str, object]:
        """A JSON-ready dict (NaN agreement, with no observations, becomes None)."""
        out: dict[str, object] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                v = [None if isinstance(x, float) and math.isnan(x) else x for x in v]
            elif isinstance(v, float) and math.isnan(v):
                v = None
            out[f.name] = v
        return out


@dataclass(frozen=True, slots=True)
class CompressReport:
    """What `compress_policy` did.

    Attributes:
        target_bytes: The size limit.
        bytes: Size of the chosen int8 file.
        fits: Whether it is within the limit.
        float_weights: Weights of the float network.
        nonzero_weights: Weights left in the int8 network.
        sparsity: ``1 - nonzero_weights / float_weights`` (removed units count as
            pruned).
        hidden: Hidden widths of the int8 network (float: `float_hidden`).
        float_hidden: Hidden widths of the float network.
        agreement_landing: Per branch, int8 vs float greedy choice, validation landings.
        agreement_uniform: The same on the validation uniform samples.
        all_branches_landing: Fraction of validation landing observations on which
            all four branches agree.
        observations: ``{"landing": N, "uniform": M}`` (train and validation together).
        validation: ``{"landing": n, "uniform": m}``.
        steps: Every step, in order; the chosen one is the last.
        seed: The seed used.
        wall_s: Time the compression took.
    """

    target_bytes: int
    bytes: int
    fits: bool
    float_weights: int
    nonzero_weights: int
    sparsity: float
    hidden: tuple[int, ...]
    float_hidden: tuple[int, ...]
    agreement_landing: tuple[float, ...]
    agreement_uniform: tuple[float, ...]
    all_branches_landing: float
    observations: dict[str, int]
    validation: dict[str, int]
    steps: tuple[StepReport, ...]
    seed: int
    wall_s: float

    def to_json(self) -> dict[str, object]:
        """A JSON-ready dict (NaN becomes None)."""

        def clean(v: object) -> object:
            if isinstance(v, float) and math.isnan(v):
                return None
            if isinstance(v, tuple):
                return [clean(x) for x in v]
            return v

        out: dict[str, object] = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "steps":
                out[f.name] = [s.to_json() for s in v]
            else:
                out[f.name] = clean(v)
        out["branches"] = list(BRANCHES)
        return out
