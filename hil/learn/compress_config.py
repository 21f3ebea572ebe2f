"""The compression config: the ``[compress]`` table of a TOML file, with one-line errors.

`load_compress_config` reads it (other tables of the file are ignored); every key is
optional (`CompressConfig` gives the defaults), every number has a range
(`COMPRESS_BOUNDS`, shown in docs/learning.md), an unknown key or a value out of its
range is one `CompressConfigError`, e.g. ``compression config c.toml: [compress]
epochs: expected an integer in [0, 1000], found -1``.
"""

from __future__ import annotations

import itertools
import os
from dataclasses import dataclass
from typing import Any

from hil.errors import SourceError
from hil.tomlfile import parse_toml, read_toml_text
from hil.tomltable import (
    SEED,
    BadValueError,
    Bound,
    Checker,
    as_given,
    list_of,
    read_table,
    sub_table,
    text,
)

__all__ = [
    "COMPRESS_BOUNDS",
    "DEFAULT_SCENARIOS",
    "CompressConfig",
    "CompressConfigError",
    "load_compress_config",
    "parse_compress_config",
]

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

#: The range of every number of the ``[compress]`` table, by the key its messages name
#: (docs/learning.md shows this table).
COMPRESS_BOUNDS: dict[str, Bound] = {
    "[compress] target_bytes": Bound(1024, 2**30, "bytes", "", integer=True),
    "[compress] sparsity: each": Bound(0.0, 1.0, "", "rising fractions", hi_open=True),
    "[compress] hidden: each": Bound(1, 4096, "units", "", integer=True),
    "[compress] epochs": Bound(0, 1000, "", "", integer=True),
    "[compress] batch_size": Bound(1, 65536, "", "", integer=True),
    "[compress] learning_rate": Bound(0.0, 1.0, "", "", lo_open=True),
    "[compress] kl_weight": Bound(0.0, 100.0, "", ""),
    "[compress] seed": SEED,
    "[compress] seeds: each": SEED,
    "[compress] uniform_samples": Bound(0, 10_000_000, "", "", integer=True),
    "[compress] landing_weight": Bound(1, 100, "", "", integer=True),
    "[compress] box_margin": Bound(0.0, 10.0, "", "fraction of the span"),
    "[compress] validation_fraction": Bound(0.0, 0.9, "", "", lo_open=True),
    "[compress] headroom": Bound(1.0, 1000.0, "", "multiple of the largest value"),
    "[compress] lists: length": Bound(
        0, 1000, "items", "sparsity, hidden, scenarios, seeds", integer=True
    ),
}
_LIST_MAX = int(COMPRESS_BOUNDS["[compress] lists: length"].hi)


def _bounded(key: str) -> Checker[Any]:
    # The values pass on as written (an integer where a number is asked stays an int).
    return as_given(COMPRESS_BOUNDS[f"[compress] {key}"].check)


def _each(key: str, words: str, *, min_len: int = 0) -> Checker[tuple[Any, ...]]:
    return list_of(_bounded(f"{key}: each"), min_len=min_len, max_len=_LIST_MAX, expected=words)


_SPARSITY = COMPRESS_BOUNDS["[compress] sparsity: each"]
_SPARSITY_WORDS = f"a non-empty list of rising fractions in {_SPARSITY.interval}"


def _rising_fractions(value: Any) -> tuple[float, ...]:
    fractions = _each("sparsity", _SPARSITY_WORDS, min_len=1)(value)
    if not all(a < b for a, b in itertools.pairwise(fractions)):
        raise BadValueError(_SPARSITY_WORDS)
    return fractions


_FIELDS: dict[str, Checker[Any]] = {
    "target_bytes": _bounded("target_bytes"),
    "sparsity": _rising_fractions,
    "hidden": _each(
        "hidden",
        f"a list of hidden widths, integers in "
        f"{COMPRESS_BOUNDS['[compress] hidden: each'].interval} (one per hidden layer), or []",
    ),
    "epochs": _bounded("epochs"),
    "batch_size": _bounded("batch_size"),
    "learning_rate": _bounded("learning_rate"),
    "kl_weight": _bounded("kl_weight"),
    "seed": _bounded("seed"),
    "scenarios": list_of(
        text(nonempty=True, strip=False),
        max_len=_LIST_MAX,
        expected=f"a list of at most {_LIST_MAX} scenario names or paths",
    ),
    "seeds": _each("seeds", f"a list of integers in {SEED.interval}"),
    "uniform_samples": _bounded("uniform_samples"),
    "landing_weight": _bounded("landing_weight"),
    "box_margin": _bounded("box_margin"),
    "validation_fraction": _bounded("validation_fraction"),
    "headroom": _bounded("headroom"),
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
    table = sub_table(source, doc, "compress", CompressConfigError)
    config = CompressConfig(**read_table(source, "compress", table, _FIELDS, CompressConfigError))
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
