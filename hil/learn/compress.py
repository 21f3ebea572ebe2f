"""Compression of a float policy to an int8 file: prune, fine-tune, quantize (DESIGN §5).

`compress_policy` takes the float network (the teacher) and a set of observations
and returns the int8 network (`hil.policy.quantized`) with a report:

1. The observations are split into a training and a validation part, the landing
   observations (asked by the closed loop while the teacher flew,
   `collect_observations`) and the uniform samples separately.
2. Optionally whole hidden units are removed first (``hidden``): those whose
   activation times outgoing weights matter least.
3. Iterative magnitude pruning: for each sparsity of the schedule, the weights with
   the smallest ``|w| · rms(input)`` (the magnitude of their contribution, comparable
   across layers) are set to zero, over all layers together, and the student is
   fine-tuned for ``epochs`` epochs by distillation: cross-entropy to the teacher's
   greedy choice plus the KL divergence to its branch probabilities. Fine-tuning sees
   the integer arithmetic (fake quantization with straight-through gradients: int16
   inputs, per-output-channel int8 weights, int16 pre-activations and activations).
4. After each step the student is quantized (hidden units that pruning left without
   inputs or outputs are removed exactly, `hil.policy.quantized.drop_dead_units`)
   and its file size measured; the first step whose file fits ``target_bytes`` is the
   result. The report gives the int8
   network's agreement with the teacher (the fraction of validation observations on
   which each branch's greedy choice is the same), per step.

torch runs on the CPU with one thread, deterministic algorithms and the config's
seed: the same teacher, observations and config give the same integers.

The ``[compress]`` table of a TOML file sets the config (`load_compress_config`);
every key is optional, an unknown key or an impossible value is a one-line error.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hil.errors import HilError, SourceError
from hil.policy.network import (
    BRANCH_SIZES,
    OBSERVATION_KINDS,
    MlpParams,
    greedy_branches,
    mlp_logits,
)
from hil.policy.quantized import (
    INPUT_MAX,
    QuantizedParams,
    QuantizedPolicy,
    encoded_size,
    quantize_mlp,
    swish_exponent,
)
from hil.policy.wrappers import BRANCHES
from hil.tomlfile import parse_toml, read_toml_text

if TYPE_CHECKING:
    import torch

    from hil.core.command import Action
    from hil.policy.protocol import Policy

__all__ = [
    "DEFAULT_SCENARIOS",
    "CompressConfig",
    "CompressConfigError",
    "CompressError",
    "CompressReport",
    "ObservationSet",
    "StepReport",
    "collect_observations",
    "compress_policy",
    "load_compress_config",
    "uniform_observations",
]

F32 = NDArray[np.float32]

#: The built-in scenarios flown to collect observations (hil/sim/scenarios).
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "circle",
    "high-altitude",
    "linear",
    "random-walk",
    "static",
    "waypoints",
    "windy",
)


class CompressConfigError(SourceError):
    """A compression config with an unknown key or an impossible value."""

    kind = "compression config"


class CompressError(HilError):
    """A compression that cannot give what was asked (a file over the size limit)."""


@dataclass(frozen=True, slots=True)
class CompressConfig:
    """How to compress.

    Attributes:
        target_bytes: The int8 file must be at most this big on disk.
        sparsity: Schedule of weight sparsities (fractions of zero weights, rising);
            compression stops at the first whose file fits.
        hidden: Remove whole hidden units first, down to these widths (one per hidden
            layer); empty keeps every unit. Measured on the paper's network distilled
            from the baseline: 64x64 then pruning to 7 KB agreed worse on the forward
            branch (84 %) than unstructured pruning alone (98 %), hence the default.
        epochs: Fine-tuning epochs after each pruning step.
        batch_size: Fine-tuning batch size.
        learning_rate: Adam's learning rate.
        kl_weight: Weight of the KL term beside the cross-entropy to greedy choices.
        seed: Seed of the split, the uniform samples and torch.
        scenarios: Scenarios flown by the teacher to collect observations.
        seeds: Seeds of each scenario.
        uniform_samples: Observations drawn uniformly over the observation box.
        landing_weight: Each landing observation counts this many times in
            fine-tuning (they are the states that matter, and fewer).
        box_margin: The box is the landing observations' range widened by this
            fraction of its span on each side.
        validation_fraction: Part of the observations kept out of fine-tuning to
            measure agreement.
        headroom: The int16 codes of the inputs and of the pre-activations reach this
            multiple of the largest value seen (beyond, they saturate).
    """

    target_bytes: int = 7168
    sparsity: tuple[float, ...] = (0.5, 0.7, 0.8, 0.84, 0.86, 0.88, 0.9, 0.92, 0.94, 0.96)
    hidden: tuple[int, ...] = ()
    epochs: int = 10
    batch_size: int = 256
    learning_rate: float = 2e-3
    kl_weight: float = 4.0
    seed: int = 0
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    seeds: tuple[int, ...] = (1, 2)
    uniform_samples: int = 8192
    landing_weight: int = 8
    box_margin: float = 0.25
    validation_fraction: float = 0.2
    headroom: float = 4.0


# --- the TOML table ------------------------------------------------------------------

Check = tuple[Callable[[Any], bool], str]


def _is_int(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _int(lo: int, hi: int | None = None) -> Check:
    text = f"an integer >= {lo}" if hi is None else f"an integer in {lo}..{hi}"
    return (lambda v: _is_int(v) and v >= lo and (hi is None or v <= hi), text)


def _num(lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False) -> Check:
    text = f"a number in {'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}"

    def ok(v: Any) -> bool:
        if not _is_num(v):
            return False
        return bool((v > lo if open_lo else v >= lo) and (v < hi if open_hi else v <= hi))

    return (ok, text)


def _rising_fractions(v: Any) -> bool:
    if not isinstance(v, list) or not v or not all(_is_num(x) and 0 <= x < 1 for x in v):
        return False
    return all(a < b for a, b in itertools.pairwise(v))


_SCHEMA: dict[str, Check] = {
    "target_bytes": _int(1024),
    "sparsity": (_rising_fractions, "a non-empty list of rising fractions in [0, 1)"),
    "hidden": (
        lambda v: isinstance(v, list) and all(_is_int(n) and 1 <= n <= 4096 for n in v),
        "a list of hidden widths in 1..4096 (one per hidden layer), or []",
    ),
    "epochs": _int(0, 1000),
    "batch_size": _int(1, 65536),
    "learning_rate": _num(0.0, 1.0, open_lo=True),
    "kl_weight": _num(0.0, 100.0),
    "seed": _int(0),
    "scenarios": (
        lambda v: isinstance(v, list) and all(isinstance(s, str) and s for s in v),
        "a list of scenario names or paths",
    ),
    "seeds": (
        lambda v: isinstance(v, list) and all(_is_int(s) and s >= 0 for s in v),
        "a list of integers >= 0",
    ),
    "uniform_samples": _int(0, 10_000_000),
    "landing_weight": _int(1, 100),
    "box_margin": _num(0.0, 10.0),
    "validation_fraction": _num(0.0, 0.9, open_lo=True),
    "headroom": _num(1.0, 1000.0),
}


def parse_compress_config(text: str, source: str = "<string>") -> CompressConfig:
    """Parse the ``[compress]`` table of a TOML document (other tables are ignored).

    Args:
        text: The document.
        source: Where it came from, for errors.

    Returns:
        The config (defaults where a key is absent).

    Raises:
        CompressConfigError: Bad TOML, an unknown key, a wrong type or an impossible
            value.
    """
    doc = parse_toml(text, source, CompressConfigError)
    table = doc.get("compress", {})
    if not isinstance(table, dict):
        raise CompressConfigError(source, "[compress]", "a table", table)
    values: dict[str, Any] = {}
    for key, value in table.items():
        check = _SCHEMA.get(key)
        if check is None:
            raise CompressConfigError(
                source,
                f"[compress] {key}",
                "one of the keys " + ", ".join(sorted(_SCHEMA)),
                key,
                found_text=f"unknown key {key!r}",
            )
        ok, expected = check
        if not ok(value):
            raise CompressConfigError(source, f"[compress] {key}", expected, value)
        values[key] = tuple(value) if isinstance(value, list) else value
    config = CompressConfig(**values)
    if not (config.scenarios and config.seeds) and config.uniform_samples < 10:
        raise CompressConfigError(
            source,
            "[compress] uniform_samples",
            "at least 10 when no landing is flown (scenarios or seeds empty)",
            config.uniform_samples,
        )
    return config


def load_compress_config(path: str | os.PathLike[str] | None) -> CompressConfig:
    """Read a config file's ``[compress]`` table; None gives the defaults.

    Raises:
        CompressConfigError: Missing or unreadable file, or a bad table.
    """
    if path is None:
        return CompressConfig()
    source, text = read_toml_text(path, CompressConfigError)
    return parse_compress_config(text, source)


# --- observations --------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ObservationSet:
    """Observations to fine-tune on and to measure agreement with.

    Attributes:
        landing: ``(N, k)`` observations the closed loop asked the teacher for.
        uniform: ``(M, k)`` observations drawn over the observation box.
    """

    landing: F32
    uniform: F32

    def __post_init__(self) -> None:
        for name in ("landing", "uniform"):
            a = getattr(self, name)
            if a.ndim != 2:
                raise ValueError(f"{name}: shape {a.shape}, expected (N, k)")
        if self.landing.shape[1] != self.uniform.shape[1]:
            raise ValueError("landing and uniform observations differ in length")
        if len(self.landing) + len(self.uniform) < 10:
            raise ValueError("expected at least 10 observations")

    @property
    def size(self) -> int:
        """Length of each observation."""
        return int(self.landing.shape[1])


class _MismatchError(Exception):
    """The closed loop fed observations of another length than the teacher reads."""


class _Recorder:
    """A policy wrapper that keeps every observation it is asked about."""

    def __init__(self, policy: Policy, size: int) -> None:
        self.policy = policy
        self.size = size
        self.seen: list[tuple[float, ...]] = []

    @property
    def name(self) -> str:
        return self.policy.name

    @property
    def observation_kind(self) -> str:
        return str(getattr(self.policy, "observation_kind", "paper"))

    def act(self, observation: Sequence[float]) -> Action:
        if len(observation) != self.size:
            raise _MismatchError
        self.seen.append(tuple(float(v) for v in observation))
        return self.policy.act(observation)


#: Fallback box of the continuous observation components (paper form, then the
#: extended form's two velocity components) when no landing was recorded.
_DEFAULT_BOX = ((-0.1, 0.0, 0.1, -1.0, -1.0), (0.1, 0.5, 3.0, 1.0, 1.0))


def uniform_observations(
    n: int, low: Sequence[float], high: Sequence[float], kind: str, rng: np.random.Generator
) -> F32:
    """Draw observations uniformly over a box.

    The extended form's previous-action components are a random one-hot per branch.

    Args:
        n: How many.
        low: Lower corner of the continuous components (3 paper, 5 extended).
        high: Upper corner.
        kind: ``paper`` or ``extended``.
        rng: The generator.

    Returns:
        ``(n, k)`` float32.
    """
    cont = rng.uniform(np.asarray(low), np.asarray(high), (n, len(low)))
    if kind == "paper":
        return cont.astype(np.float32)
    onehot = np.zeros((n, 3 * len(BRANCH_SIZES)))
    for b in range(len(BRANCH_SIZES)):
        onehot[np.arange(n), 3 * b + rng.integers(0, 3, n)] = 1.0
    return np.hstack([cont, onehot]).astype(np.float32)


def collect_observations(
    teacher: Policy,
    kind: str,
    config: CompressConfig,
    progress: Callable[[str], None] | None = None,
) -> ObservationSet:
    """Fly the teacher over the config's scenarios and seeds, then add uniform samples.

    Every observation the closed loop asks the teacher about is kept (rendered frames
    and the HSV detector, as in ``hil land``). When the loop feeds another observation
    form than ``kind`` (an extended policy in a paper-form loop), only the uniform
    samples are used.

    Args:
        teacher: The float policy.
        kind: Its observation form.
        config: Scenarios, seeds, uniform sample count, box margin, seed.
        progress: Called with a line per landing flown.

    Returns:
        The observations.
    """
    from hil.land import run_landing
    from hil.sim.scenario import load_scenario

    size = OBSERVATION_KINDS[kind]
    recorder = _Recorder(teacher, size)
    try:
        for name in config.scenarios:
            scenario = load_scenario(name)
            for seed in config.seeds:
                result = run_landing(scenario, seed, recorder)
                if progress is not None:
                    where = "inside" if result.inside_target else "outside"
                    progress(f"{scenario.name} seed {seed}: {where}, {len(recorder.seen)} obs")
    except _MismatchError:
        recorder.seen.clear()
    landing = np.array(recorder.seen, dtype=np.float32).reshape(-1, size)
    n_cont = 3 if kind == "paper" else 5
    if len(landing):
        lo, hi = landing[:, :n_cont].min(axis=0), landing[:, :n_cont].max(axis=0)
        pad = config.box_margin * np.maximum(hi - lo, 1e-3)
        low, high = (lo - pad).tolist(), (hi + pad).tolist()
    else:
        low, high = list(_DEFAULT_BOX[0][:n_cont]), list(_DEFAULT_BOX[1][:n_cont])
    rng = np.random.default_rng(config.seed)
    uniform = uniform_observations(config.uniform_samples, low, high, kind, rng)
    return ObservationSet(landing, uniform)


# --- report --------------------------------------------------------------------------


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


# --- torch ---------------------------------------------------------------------------


@contextlib.contextmanager
def _deterministic_torch(seed: int) -> Iterator[None]:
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
class _Student:
    """The network being pruned and fine-tuned (torch, float32)."""

    weights: list[torch.Tensor]
    biases: list[torch.Tensor]
    masks: list[torch.Tensor]
    input_scale: torch.Tensor
    exponents: list[int] = field(default_factory=list)

    @classmethod
    def from_params(cls, params: MlpParams, input_scale: NDArray[np.float64]) -> _Student:
        import torch

        weights = [torch.tensor(w, requires_grad=True) for w in params.weights]
        biases = [torch.tensor(b, requires_grad=True) for b in params.biases]
        masks = [torch.ones_like(w, dtype=torch.bool) for w in weights]
        scale = torch.tensor(input_scale, dtype=torch.float32)
        return cls(weights, biases, masks, scale)

    def params(self) -> MlpParams:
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


def _prune(student: _Student, x: torch.Tensor, sparsity: float) -> None:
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


def _remove_units(student: _Student, x: torch.Tensor, widths: Sequence[int]) -> None:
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


def _fine_tune(
    student: _Student,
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


# --- the whole -----------------------------------------------------------------------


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

    rng = np.random.default_rng(config.seed)
    land_tr, land_va = _split(len(observations.landing), config.validation_fraction, rng)
    uni_tr, uni_va = _split(len(observations.uniform), config.validation_fraction, rng)
    train_obs = np.vstack(
        [
            np.tile(observations.landing[land_tr], (config.landing_weight, 1)),
            observations.uniform[uni_tr],
        ]
    )
    val_land = observations.landing[land_va]
    val_uni = observations.uniform[uni_va]
    every = np.vstack([observations.landing, observations.uniform])

    teacher_logits = mlp_logits(float_params, train_obs)
    ref_land = greedy_branches(mlp_logits(float_params, val_land))
    ref_uni = greedy_branches(mlp_logits(float_params, val_uni))
    input_scale = input_scale_for(every, config.headroom)
    n_float = sum(int(w.size) for w in float_params.weights)

    steps: list[StepReport] = []
    with _deterministic_torch(config.seed):
        gen = torch.Generator().manual_seed(config.seed)
        x = torch.from_numpy(np.ascontiguousarray(train_obs, dtype=np.float32))
        t_logits = torch.from_numpy(teacher_logits.astype(np.float32)).reshape(-1, 3)
        labels = t_logits.argmax(dim=1).reshape(-1, len(BRANCHES))
        soft = torch.softmax(t_logits, dim=1).reshape(-1, len(BRANCHES), 3)
        student = _Student.from_params(float_params, input_scale)

        def step(target: float | None) -> tuple[QuantizedParams, StepReport]:
            student.calibrate(x, config.headroom)
            loss = _fine_tune(student, x, labels, soft, config, gen)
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
            _remove_units(student, x, config.hidden)
            best, done = step(None)
            steps.append(done)
        for target in config.sparsity:
            if best is not None and steps[-1].bytes <= config.target_bytes:
                break
            _prune(student, x, target)
            best, done = step(target)
            steps.append(done)
    if best is None:  # the config's checks make this unreachable
        raise ValueError("sparsity: expected at least one step")
    last = steps[-1]
    if len(val_land):
        all_four = float((QuantizedPolicy(best).greedy(val_land) == ref_land).all(axis=1).mean())
    else:
        all_four = math.nan
    summary = CompressReport(
        target_bytes=config.target_bytes,
        bytes=last.bytes,
        fits=last.bytes <= config.target_bytes,
        float_weights=n_float,
        nonzero_weights=best.nonzero_count,
        sparsity=last.sparsity,
        hidden=best.hidden_sizes,
        float_hidden=float_params.hidden_sizes,
        agreement_landing=last.agreement_landing,
        agreement_uniform=last.agreement_uniform,
        all_branches_landing=all_four,
        observations={"landing": len(observations.landing), "uniform": len(observations.uniform)},
        validation={"landing": len(val_land), "uniform": len(val_uni)},
        steps=tuple(steps),
        seed=config.seed,
        wall_s=time.perf_counter() - t0,
    )
    return best, summary
