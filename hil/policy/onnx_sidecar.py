"""The sidecar TOML of an ONNX policy: how hil feeds the network and reads its branches.

An ONNX file in the ML-Agents layout (`hil.policy.onnx_export`) says nothing about
what its 12 outputs command or how its inputs were normalised. The sidecar
``<file>.onnx.toml`` (the ONNX file's name with ``.toml`` appended) says it. Every
section and key is optional; a missing sidecar means the paper's defaults, with the
observation kind inferred from the graph's ``vector_observation`` width. A complete
file::

    name = "ppo"                                   # default: the ONNX file's stem

    [observation]
    kind = "paper"                                 # paper (3) | extended (17)
    offset = [0.0, 0.0, 0.0]                       # k numbers; default all 0
    scale = [1.0, 1.0, 1.0]                        # k numbers, none 0; default all 1

    [branches]
    order = ["yaw", "altitude", "forward", "side"] # what output branch 0, 1, 2, 3 drives
    yaw = ["none", "right", "left"]                # meaning of that branch's index 0, 1, 2
    altitude = ["none", "up", "down"]
    forward = ["none", "forward", "back"]
    side = ["none", "right", "left"]

The network sees ``(raw - offset) / scale`` where ``raw`` is hil's observation vector
(`hil.policy.network`); hil's observation is already the paper's normalised one, so
the default is the identity. ``order`` is a permutation of the four branches and each
meaning list a permutation of that branch's three words: the defaults are the paper's
published network's (docs/architecture.md §5, `hil.policy.branch_words`), so that
network (ML-Agents' ``AutoLanding.onnx``) loads with no sidecar.

Any problem (TOML syntax, unknown section or key, wrong type, impossible value) raises
one `PolicyFileError` naming the sidecar and the key, e.g. ``policy file p.onnx.toml:
[branches] order: expected a permutation of 'yaw', 'altitude', 'forward', 'side',
found ['yaw', 'yaw', 'forward', 'side']``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.core.command import Action
from hil.policy.branch_words import BRANCH_WORDS, DEFAULT_ORDER
from hil.policy.errors import PolicyFileError
from hil.policy.network import OBSERVATION_KINDS
from hil.tomlfile import parse_toml
from hil.tomltable import (
    BadValueError,
    Checker,
    choice,
    list_of,
    number,
    read_sections,
    text,
)

__all__ = [
    "BRANCH_WORDS",
    "DEFAULT_ORDER",
    "Sidecar",
    "format_sidecar",
    "parse_sidecar",
    "read_sidecar",
    "sidecar_path",
    "write_sidecar",
]


@dataclass(frozen=True, slots=True)
class Sidecar:
    """What a sidecar says (the defaults are the paper's).

    Attributes:
        name: The policy's name; None for the ONNX file's stem.
        observation_kind: ``paper`` or ``extended``; None to infer it from the graph.
        offset: Subtracted from hil's observation (k numbers); None for zeros.
        scale: Divides it after the offset (k non-zero numbers); None for ones.
        order: The hil branch each output branch drives, in output order.
        meanings: Per hil branch (`DEFAULT_ORDER`), the word of output index 0, 1, 2.
    """

    name: str | None = None
    observation_kind: str | None = None
    offset: tuple[float, ...] | None = None
    scale: tuple[float, ...] | None = None
    order: tuple[str, ...] = DEFAULT_ORDER
    meanings: tuple[tuple[str, ...], ...] = tuple(BRANCH_WORDS[b] for b in DEFAULT_ORDER)

    def __post_init__(self) -> None:
        if sorted(self.order) != sorted(DEFAULT_ORDER):
            raise ValueError(f"order={self.order!r}, expected a permutation of {DEFAULT_ORDER}")
        for branch, words in zip(DEFAULT_ORDER, self.meanings, strict=True):
            if sorted(words) != sorted(BRANCH_WORDS[branch]):
                raise ValueError(f"{branch}={words!r}, expected a permutation of the words")
        if self.observation_kind is not None and self.observation_kind not in OBSERVATION_KINDS:
            raise ValueError(f"observation_kind={self.observation_kind!r}")
        if self.scale is not None and any(s == 0 for s in self.scale):
            raise ValueError("scale holds a 0")

    @property
    def decode_table(self) -> tuple[tuple[int, tuple[int, int, int]], ...]:
        """Per output branch: the `Action` field index it drives and its value per index."""
        table = []
        for branch in self.order:
            field = DEFAULT_ORDER.index(branch)
            words = self.meanings[field]
            values = tuple(BRANCH_WORDS[branch].index(w) for w in words)
            table.append((field, (values[0], values[1], values[2])))
        return tuple(table)

    def decode(self, choices: Sequence[int]) -> Action:
        """Map the network's arg-max per output branch (four values in {0, 1, 2}) to an action."""
        fields = [0, 0, 0, 0]
        for (field, values), picked in zip(self.decode_table, choices, strict=True):
            fields[field] = values[picked]
        return Action(*fields)

    @property
    def is_identity(self) -> bool:
        """Whether the observation reaches the network unchanged."""
        return (self.offset is None or not any(self.offset)) and (
            self.scale is None or all(s == 1.0 for s in self.scale)
        )


def sidecar_path(onnx_path: str | os.PathLike[str]) -> Path:
    """Return the sidecar of an ONNX file: its name with ``.toml`` appended."""
    path = Path(onnx_path)
    return path.with_name(path.name + ".toml")


# --- parsing -------------------------------------------------------------------------


def _nonzero(value: Any) -> float:
    if (parsed := number()(value)) == 0:
        raise BadValueError("a number other than 0")
    return parsed


def _permutation(words: tuple[str, ...]) -> Checker[tuple[str, ...]]:
    expected = "a permutation of " + ", ".join(repr(w) for w in words)

    def check(value: Any) -> tuple[str, ...]:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise BadValueError(expected)
        if sorted(value) != sorted(words):
            raise BadValueError(expected)
        return tuple(value)

    return check


_OBSERVATION_KEYS: dict[str, Checker[Any]] = {
    "kind": choice(OBSERVATION_KINDS),
    "offset": list_of(number(), min_len=1, expected="a list of finite numbers"),
    "scale": list_of(_nonzero, min_len=1, expected="a list of finite numbers, none of them 0"),
}
_BRANCH_KEYS: dict[str, Checker[Any]] = {"order": _permutation(DEFAULT_ORDER)} | {
    branch: _permutation(words) for branch, words in BRANCH_WORDS.items()
}
_SECTIONS: dict[str, dict[str, Checker[Any]]] = {
    "observation": _OBSERVATION_KEYS,
    "branches": _BRANCH_KEYS,
}
_TOP_KEYS: dict[str, Checker[Any]] = {"name": text(nonempty=True)}
_TOP_KNOWN = "one of the sections " + ", ".join(f"[{s}]" for s in _SECTIONS) + " or the key name"


def parse_sidecar(text: str, source: str = "<string>") -> Sidecar:
    """Parse the TOML text of a sidecar.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.

    Returns:
        The sidecar.

    Raises:
        PolicyFileError: Not valid TOML, an unknown key, a wrong type or an impossible
            value (offset and scale of different lengths, or not k long for the kind).
    """
    doc = parse_toml(text, source, PolicyFileError)
    top, sections = read_sections(
        source, doc, _TOP_KEYS, _SECTIONS, PolicyFileError, known=_TOP_KNOWN
    )

    obs = sections["observation"]
    kind: str | None = obs.get("kind")
    offset: tuple[float, ...] | None = obs.get("offset")
    scale: tuple[float, ...] | None = obs.get("scale")
    width = OBSERVATION_KINDS[kind] if kind is not None else None
    if width is None and offset is not None and scale is not None:
        width = len(offset)
    for key, vector in (("offset", offset), ("scale", scale)):
        if vector is not None and width is not None and len(vector) != width:
            because = f" (kind {kind!r})" if kind is not None else " (as long as offset)"
            raise PolicyFileError(
                source,
                f"[observation] {key}",
                f"a list of {width} numbers{because}",
                list(vector),
            )

    branches = sections["branches"]
    meanings = tuple(branches.get(b, BRANCH_WORDS[b]) for b in DEFAULT_ORDER)
    return Sidecar(
        name=top.get("name"),
        observation_kind=kind,
        offset=offset,
        scale=scale,
        order=branches.get("order", DEFAULT_ORDER),
        meanings=meanings,
    )


def read_sidecar(onnx_path: str | os.PathLike[str]) -> tuple[Sidecar, str | None]:
    """Read the sidecar of an ONNX file, or the defaults when there is none.

    Args:
        onnx_path: The ONNX file (its sidecar is `sidecar_path` of it).

    Returns:
        ``(sidecar, source)``: the source is the sidecar's path, None when absent.

    Raises:
        PolicyFileError: The sidecar exists but is not valid (see `parse_sidecar`).
    """
    path = sidecar_path(onnx_path)
    source = os.fspath(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return Sidecar(), None
    except (OSError, UnicodeDecodeError) as exc:
        raise PolicyFileError(
            source, "", "a readable UTF-8 TOML file", None, found_text=type(exc).__name__
        ) from None
    return parse_sidecar(text, source), source


# --- writing -------------------------------------------------------------------------


def _toml_string(text: str) -> str:
    """Quote a TOML basic string: escape quotes, backslashes and control characters."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_list(values: Sequence[str | float]) -> str:
    items = [_toml_string(v) if isinstance(v, str) else repr(float(v)) for v in values]
    return "[" + ", ".join(items) + "]"


def format_sidecar(sidecar: Sidecar, width: int, comment: str = "") -> str:
    """Write a sidecar as TOML, every key explicit.

    Args:
        sidecar: What to write.
        width: The observation length k (for the default offset and scale).
        comment: A first comment line (without ``#``), e.g. provenance.

    Returns:
        The TOML text; `parse_sidecar` of it gives ``sidecar`` back with its
        defaults made explicit.
    """
    kind = sidecar.observation_kind
    if kind is None:
        kind = next(k for k, n in OBSERVATION_KINDS.items() if n == width)
    offset = sidecar.offset if sidecar.offset is not None else (0.0,) * width
    scale = sidecar.scale if sidecar.scale is not None else (1.0,) * width
    lines = [f"# {comment}"] if comment else []
    if sidecar.name is not None:
        lines.append(f"name = {_toml_string(sidecar.name)}")
    lines += [
        "",
        "[observation]",
        f"kind = {_toml_string(kind)}",
        "# The network sees (raw - offset) / scale, raw being hil's observation vector.",
        f"offset = {_toml_list(offset)}",
        f"scale = {_toml_list(scale)}",
        "",
        "[branches]",
        "# The hil branch each output branch drives, then what index 0, 1, 2 of it means.",
        f"order = {_toml_list(sidecar.order)}",
    ]
    lines += [
        f"{branch} = {_toml_list(words)}"
        for branch, words in zip(DEFAULT_ORDER, sidecar.meanings, strict=True)
    ]
    return "\n".join(lines).lstrip("\n") + "\n"


def write_sidecar(
    onnx_path: str | os.PathLike[str], sidecar: Sidecar, width: int, comment: str = ""
) -> Path:
    """Write the sidecar of an ONNX file, atomically.

    Args:
        onnx_path: The ONNX file; the sidecar goes to `sidecar_path` of it.
        sidecar: What to write.
        width: The observation length k.
        comment: A first comment line.

    Returns:
        The sidecar's path.
    """
    dest = sidecar_path(onnx_path)
    tmp = dest.with_name(dest.name + ".tmp")
    tmp.write_text(format_sidecar(sidecar, width, comment), encoding="utf-8")
    tmp.replace(dest)
    return dest
