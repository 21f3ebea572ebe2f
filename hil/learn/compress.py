"""Compression of a float policy to an int8 file: prune, fine-tune, quantize.

The paper shrinks its network to about 7 KB (docs/architecture.md §5).

`compress_policy` takes the float network (the teacher) and a set of observations
and returns the int8 network (`hil.policy.quantized`) with a report
(`hil.learn.compress_report`):

1. The observations are split into a training and a validation part, the landing
   observations (asked by the closed loop while the teacher flew,
   `hil.learn.compress_data.collect_observations`) and the uniform samples
   separately.
2. Optionally whole hidden units are removed first (``hidden``): those whose
   activation times outgoing weights matter least.
3. Iterative magnitude pruning: for each sparsity of the schedule, the weights with
   the smallest ``|w| · rms(input)`` (the magnitude of their contribution, comparable
   across layers) are set to zero, over all layers together, and the student is
   fine-tuned for ``epochs`` epochs by distillation: cross-entropy to the teacher's
   greedy choice plus the KL divergence to its branch probabilities. Fine-tuning sees
   the integer arithmetic (fake quantization with straight-through gradients: int16
   inputs, per-output-channel int8 weights, int16 pre-activations and activations).
   The student and its training are `hil.learn.compress_train`.
4. After each step the student is quantized (hidden units that pruning left without
   inputs or outputs are removed exactly, `hil.policy.quantized.drop_dead_units`)
   and its file size measured; the first step whose file fits ``target_bytes`` is the
   result. The report gives the int8
   network's agreement with the teacher (the fraction of validation observations on
   which each branch's greedy choice is the same), per step.

torch runs on the CPU with one thread, deterministic algorithms and the config's
seed: the same teacher, observations and config give the same integers.

The ``[compress]`` table of a TOML file sets the config
(`hil.learn.compress_config.load_compress_config`); every key is optional, an
unknown key or an impossible value is a one-line error.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hil.errors import HilError
from hil.learn.compress_config import CompressConfig
from hil.learn.compress_data import ObservationSet
from hil.learn.compress_report import CompressReport, StepReport
from hil.learn.compress_train import Student, deterministic_torch, fine_tune, prune, remove_units
from hil.policy.int_kernels import INPUT_MAX
from hil.policy.network import MlpParams, greedy_branches, mlp_logits
from hil.policy.quantized import QuantizedParams, QuantizedPolicy, quantize_mlp
from hil.policy.quantized_file import encoded_size
from hil.policy.wrappers import BRANCHES

if TYPE_CHECKING:
    from hil.policy.branch_words import Meanings

__all__ = ["CompressError", "compress_policy", "input_scale_for", "read_teacher"]


class CompressError(HilError):
    """A compression that cannot give what was asked (a file over the size limit)."""


def read_teacher(path: str | os.PathLike[str]) -> tuple[MlpParams, Meanings]:
    """Read the policy to compress: a ``kind = float`` policy file.

    Args:
        path: The file.

    Returns:
        Its weights, and what their branch indices mean (`hil.policy.branch_words`;
        the int8 file keeps the same numbering).

    Raises:
        PolicyFileError: Not a hil policy file, or one of another kind (int8, ONNX).
    """
    from hil.policy.archive import archive_meanings, read_archive
    from hil.policy.errors import PolicyFileError
    from hil.policy.policyfile import read_float_params

    source = os.fspath(path)
    expected = "a float policy file (.npz, kind 'float': only float policies compress)"
    if source.endswith(".onnx") and Path(source).is_file():
        raise PolicyFileError(source, "", expected, None, found_text="an ONNX model")
    kind, archive = read_archive(source)
    if kind != "float":
        raise PolicyFileError(source, "kind", expected, kind)
    return read_float_params(source, archive), archive_meanings(source, archive[1])


def _agreement(choices: NDArray[np.int64], reference: NDArray[np.int64]) -> tuple[float, ...]:
    if len(reference) == 0:
        return tuple(math.nan for _ in BRANCHES)
    return tuple(float(v) for v in (choices == reference).mean(axis=0))


def _split(
    n: int, fraction: float, rng: np.random.Generator
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    order = rng.permutation(n)
    n_val = round(fraction * n) if n > 1 else 0
    return np.sort(order[n_val:]), np.sort(order[:n_val])


def input_scale_for(observations: NDArray[np.floating], headroom: float) -> NDArray[np.float64]:
    """The step of each input code: int16 codes cover ``headroom`` x the largest value."""
    peak = np.abs(np.asarray(observations, dtype=np.float64)).max(axis=0)
    peak = np.where(peak > 0, peak, 1.0)
    scale: NDArray[np.float64] = peak * headroom / INPUT_MAX
    return scale


def compress_policy(
    float_params: MlpParams,
    config: CompressConfig,
    observations: ObservationSet,
    *,
    meta: dict[str, Any] | None = None,
    progress: Callable[[StepReport], None] | None = None,
) -> tuple[QuantizedParams, CompressReport]:
    """Prune, fine-tune and quantize a float network to fit ``config.target_bytes``.

    Args:
        float_params: The teacher.
        config: Schedule, fine-tuning and size limit.
        observations: Landing and uniform observations (`collect_observations`).
        meta: The metadata the file will carry (its size counts).
        progress: Called after each step.

    Returns:
        The int8 network of the first step that fits (or of the last step when none
        does: then ``report.fits`` is False) and the report.

    Raises:
        ValueError: Observations of another length than the network reads, or a
            ``hidden`` list that does not match the network's hidden layers.
        CompressError: The network's scales do not fit the fixed-point form.
    """
    import torch

    t0 = time.perf_counter()
    k = float_params.input_size
    if observations.size != k:
        raise ValueError(f"observations of length {observations.size}, the network reads {k}")
    n_hidden = len(float_params.hidden_sizes)
    if config.hidden and len(config.hidden) != n_hidden:
        raise ValueError(f"hidden={list(config.hidden)}, expected {n_hidden} widths")

    train_obs, val_land, val_uni = _split_observations(observations, config)
    every = np.vstack([observations.landing, observations.uniform])

    teacher_logits = mlp_logits(float_params, train_obs)
    ref_land = greedy_branches(mlp_logits(float_params, val_land))
    ref_uni = greedy_branches(mlp_logits(float_params, val_uni))
    input_scale = input_scale_for(every, config.headroom)
    n_float = sum(int(w.size) for w in float_params.weights)

    steps: list[StepReport] = []
    with deterministic_torch(config.seed):
        gen = torch.Generator().manual_seed(config.seed)
        x = torch.from_numpy(np.ascontiguousarray(train_obs, dtype=np.float32))
        t_logits = torch.from_numpy(teacher_logits.astype(np.float32)).reshape(-1, 3)
        labels = t_logits.argmax(dim=1).reshape(-1, len(BRANCHES))
        soft = torch.softmax(t_logits, dim=1).reshape(-1, len(BRANCHES), 3)
        student = Student.from_params(float_params, input_scale)

        def step(target: float | None) -> tuple[QuantizedParams, StepReport]:
            student.calibrate(x, config.headroom)
            loss = fine_tune(student, x, labels, soft, config, gen)
            student.calibrate(x, config.headroom)
            try:
                q = quantize_mlp(student.params(), input_scale, student.exponents)
            except ValueError as exc:  # scales too far apart for the fixed-point form
                raise CompressError(f"hil compress: cannot quantize the network: {exc}") from None
            policy = QuantizedPolicy(q)
            done = StepReport(
                target_sparsity=target,
                sparsity=1.0 - q.nonzero_count / n_float,
                hidden=q.hidden_sizes,
                bytes=encoded_size(q, meta),
                agreement_landing=_agreement(policy.greedy(val_land), ref_land),
                agreement_uniform=_agreement(policy.greedy(val_uni), ref_uni),
                loss=loss,
            )
            if progress is not None:
                progress(done)
            return q, done

        best: QuantizedParams | None = None
        if config.hidden and tuple(config.hidden) != float_params.hidden_sizes:
            remove_units(student, x, config.hidden)
            best, done = step(None)
            steps.append(done)
        for target in config.sparsity:
            if best is not None and steps[-1].bytes <= config.target_bytes:
                break
            prune(student, x, target)
            best, done = step(target)
            steps.append(done)
    if best is None:  # the config's checks make this unreachable
        raise ValueError("sparsity: expected at least one step")
    summary = _summary(
        best, tuple(steps), float_params, config, observations, (val_land, ref_land), val_uni, t0
    )
    return best, summary


def _split_observations(
    observations: ObservationSet, config: CompressConfig
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """Training observations (landing ones ``landing_weight`` times) and validation ones.

    Returns:
        ``(train, validation landing, validation uniform)``.
    """
    rng = np.random.default_rng(config.seed)
    land_tr, land_va = _split(len(observations.landing), config.validation_fraction, rng)
    uni_tr, uni_va = _split(len(observations.uniform), config.validation_fraction, rng)
    train_obs = np.vstack(
        [
            np.tile(observations.landing[land_tr], (config.landing_weight, 1)),
            observations.uniform[uni_tr],
        ]
    )
    return train_obs, observations.landing[land_va], observations.uniform[uni_va]


def _summary(
    best: QuantizedParams,
    steps: tuple[StepReport, ...],
    float_params: MlpParams,
    config: CompressConfig,
    observations: ObservationSet,
    landing: tuple[NDArray[np.float32], NDArray[np.int64]],
    val_uni: NDArray[np.float32],
    t0: float,
) -> CompressReport:
    """The report of a compression whose result is ``best``.

    Args:
        best: The int8 network returned.
        steps: Every step's report, in order.
        float_params: The teacher.
        config: The compression's config.
        observations: All observations.
        landing: The validation landing observations and the teacher's choices on them.
        val_uni: The validation uniform observations.
        t0: When the compression began (`time.perf_counter`).
    """
    val_land, ref_land = landing
    last = steps[-1]
    if len(val_land):
        all_four = float((QuantizedPolicy(best).greedy(val_land) == ref_land).all(axis=1).mean())
    else:
        all_four = math.nan
    return CompressReport(
        target_bytes=config.target_bytes,
        bytes=last.bytes,
        fits=last.bytes <= config.target_bytes,
        float_weights=sum(int(w.size) for w in float_params.weights),
        nonzero_weights=best.nonzero_count,
        sparsity=last.sparsity,
        hidden=best.hidden_sizes,
        float_hidden=float_params.hidden_sizes,
        agreement_landing=last.agreement_landing,
        agreement_uniform=last.agreement_uniform,
        all_branches_landing=all_four,
        observations={"landing": len(observations.landing), "uniform": len(observations.uniform)},
        validation={"landing": len(val_land), "uniform": len(val_uni)},
        steps=steps,
        seed=config.seed,
        wall_s=time.perf_counter() - t0,
    )
