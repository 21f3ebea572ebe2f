"""Detection model files: a `DetectionModel` as TOML.

A file holds one ``[detection]`` table with every field of `DetectionModel`::

    [detection]
    sigma_px = 0.3                       # per-edge noise std at height 0, px, >= 0
    sigma_px_per_m = 0.0                 # its growth per metre, >= 0
    bias_px = 0.4                        # inward shift of each edge at height 0, px
    bias_px_per_m = -0.01                # its change per metre
    edge_corr = 0.9                      # [0, 1]
    quantum_px = 1.0                     # edges rounded to this grid, px (0: not)
    coarse_above_px = 256.0              # boxes longer than this: coarse measurement
    coarse_factor = 2.0                  # ... this many times coarser
    min_box_px = 2.0                     # shorter sides are never detected
    miss_heights_m = [1.5, 20.5]         # strictly increasing
    miss_rates = [0.01, 0.0]             # one probability per height
    aspect_points = [2.0, 7.0]           # long / short side, strictly increasing
    aspect_miss_rates = [0.0, 0.95]      # one probability per aspect
    truncated_aspects = [1.0, 3.5]       # clipped boxes: long / short side
    truncated_miss_rates = [0.1, 0.4]    # one probability per aspect

``tools/calibrate_detection.py`` writes the shipped file
(`DEFAULT_DETECTION_MODEL_PATH`). The scalars' ranges are `DetectionModel`'s own; the
tables' entries have theirs here (`DETECTION_TABLE_BOUNDS`, shown in
docs/learning.md). Any problem (TOML syntax, a missing or unknown
key, a wrong type, an impossible value, a missing file) raises one
`DetectionConfigError` whose one-line message names the file and the key, e.g.
``detection model m.toml: [detection] edge_corr: expected a finite number in [0,
1], found 2.0``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hil.core.command import ALTITUDE_LIMIT_M
from hil.errors import SourceError
from hil.learn.detection import DetectionModel, DetectionModelError
from hil.tomlfile import parse_toml, read_toml_bytes
from hil.tomltable import Bound, shown

__all__ = [
    "DEFAULT_DETECTION_MODEL_PATH",
    "DETECTION_TABLE_BOUNDS",
    "DetectionConfigError",
    "format_detection_model",
    "load_detection_model",
    "parse_detection_model",
    "write_detection_model",
]

#: The calibrated model shipped with hil (package data).
DEFAULT_DETECTION_MODEL_PATH = Path(__file__).with_name("detection_model.toml")

_TABLE = "detection"

#: The range of each entry of the model's tables, and their length (docs/learning.md
#: shows this table; `DetectionModel` checks that they rise and pair up).
DETECTION_TABLE_BOUNDS: dict[str, Bound] = {
    "[detection] miss_heights_m: each": Bound(0.0, ALTITUDE_LIMIT_M, "m", "DJI max altitude"),
    "[detection] aspect_points, truncated_aspects: each": Bound(1.0, 1000.0, "", "long / short"),
    "[detection] tables: length": Bound(1, 1000, "entries", "", integer=True),
}
_ENTRY_BOUNDS = {
    "miss_heights_m": DETECTION_TABLE_BOUNDS["[detection] miss_heights_m: each"],
    "aspect_points": DETECTION_TABLE_BOUNDS["[detection] aspect_points, truncated_aspects: each"],
    "truncated_aspects": DETECTION_TABLE_BOUNDS[
        "[detection] aspect_points, truncated_aspects: each"
    ],
}
_LENGTH = DETECTION_TABLE_BOUNDS["[detection] tables: length"]


def _check_tables(source: str, table: dict[str, Any]) -> None:
    """Refuse table entries out of their range and over-long tables."""
    for key, value in table.items():
        if not isinstance(value, list) or not value:
            continue  # a scalar, a wrong type or an empty list: `DetectionModel` says
        if not _LENGTH.contains(len(value)):
            expected = f"a list of at most {int(_LENGTH.hi)} entries"
            raise DetectionConfigError(
                source, f"[{_TABLE}] {key}", expected, None, found_text=shown(value)
            )
        bound = _ENTRY_BOUNDS.get(key)
        if bound is not None and not all(bound.contains(v) for v in value):
            expected = f"a list of numbers in {bound.interval}" + (
                f" {bound.unit}" if bound.unit else ""
            )
            raise DetectionConfigError(
                source, f"[{_TABLE}] {key}", expected, None, found_text=shown(value)
            )


class DetectionConfigError(SourceError):
    """A detection model file that cannot be loaded.

    The message is one line, ``detection model <source>: <key>: expected
    <expected>, found <found>``.
    """

    kind = "detection model"


def parse_detection_model(text: str, source: str = "<string>") -> DetectionModel:
    """Parse the TOML text of a detection model.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.

    Returns:
        The model.

    Raises:
        DetectionConfigError: The text is not valid TOML or not a valid model.
    """
    doc = parse_toml(text, source, DetectionConfigError)
    for key, value in doc.items():
        if key != _TABLE:
            where = f"[{key}]" if isinstance(value, dict) else key
            raise DetectionConfigError(
                source, where, f"only the table [{_TABLE}]", key, found_text=f"unknown {where!r}"
            )
    table = doc.get(_TABLE)
    if not isinstance(table, dict):
        found = "no such table" if table is None else repr(table)
        raise DetectionConfigError(source, f"[{_TABLE}]", "a table", table, found_text=found)
    names = DetectionModel.field_names()
    for key in table:
        if key not in names:
            raise DetectionConfigError(
                source,
                f"[{_TABLE}] {key}",
                "one of the keys " + ", ".join(names),
                key,
                found_text=f"unknown key {key!r}",
            )
    for key in names:
        if key not in table:
            raise DetectionConfigError(
                source, f"[{_TABLE}] {key}", "a value", None, found_text="no such key"
            )
    values: dict[str, Any] = dict(table)
    _check_tables(source, values)
    try:
        return DetectionModel(**values)
    except DetectionModelError as bad:
        raise DetectionConfigError(
            source, f"[{_TABLE}] {bad.field}", bad.expected, bad.value, found_text=shown(bad.value)
        ) from None


def load_detection_model(path: str | os.PathLike[str] | None = None) -> DetectionModel:
    """Load a detection model file.

    Args:
        path: The ``.toml`` file; None for the shipped calibration
            (`DEFAULT_DETECTION_MODEL_PATH`).

    Returns:
        The model.

    Raises:
        DetectionConfigError: The file is missing, not UTF-8, bad TOML or a bad model.
    """
    file = DEFAULT_DETECTION_MODEL_PATH if path is None else Path(path)
    source = str(file)
    try:
        data = read_toml_bytes(file, DetectionConfigError)
    except FileNotFoundError:
        raise DetectionConfigError(
            source, "", "a detection model file", None, found_text="no such file"
        ) from None
    except IsADirectoryError:
        raise DetectionConfigError(
            source, "", "a detection model file", None, found_text="a directory"
        ) from None
    except OSError as exc:
        raise DetectionConfigError(
            source, "", "a readable file", None, found_text=exc.strerror or type(exc).__name__
        ) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DetectionConfigError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_detection_model(text, source)


def _toml_value(value: float | tuple[float, ...]) -> str:
    # repr() of a finite float is valid TOML and reads back to the same float.
    if isinstance(value, tuple):
        return "[" + ", ".join(repr(float(v)) for v in value) + "]"
    return repr(float(value))


def format_detection_model(model: DetectionModel, header: str = "") -> str:
    """The TOML text of a model, which `parse_detection_model` reads back exactly.

    Args:
        model: The model.
        header: Comment lines put at the top (each prefixed with ``# ``).

    Returns:
        The text.
    """
    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    if lines:
        lines.append("")
    lines.append(f"[{_TABLE}]")
    for name in DetectionModel.field_names():
        lines.append(f"{name} = {_toml_value(getattr(model, name))}")
    return "\n".join(lines) + "\n"


def write_detection_model(
    model: DetectionModel, path: str | os.PathLike[str], header: str = ""
) -> None:
    """Write a model file (see `format_detection_model`).

    Args:
        model: The model.
        path: Where to write it.
        header: Comment lines put at the top.
    """
    Path(path).write_text(format_detection_model(model, header), encoding="utf-8")
