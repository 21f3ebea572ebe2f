"""docs/json.md read as the contract of every ``--json`` output, for the tests to check.

Each ``## `FORMAT` (version N)`` section has a key table (``| `key` | type |
meaning |``; a type with "optional" marks a key that is there only sometimes, a row
naming several keys stands for each) and one JSON example.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

DOC = Path(__file__).resolve().parents[1] / "docs" / "json.md"

_SECTION = re.compile(r"^## `(hil-[a-z0-9-]+)` \(version (\d+)\)$", re.M)
_ROW = re.compile(r"^\| ((?:`[a-z_0-9]+`(?:, )?)+) \| ([^|]*) \|", re.M)
_EXAMPLE = re.compile(r"```json\n(.*?)\n```", re.S)


@dataclass(frozen=True)
class Contract:
    """One documented format."""

    name: str
    version: int
    required: frozenset[str]
    optional: frozenset[str]
    examples: tuple[dict[str, Any], ...]


def contracts() -> dict[str, Contract]:
    """Every format documented in docs/json.md, by name."""
    text = DOC.read_text(encoding="utf-8")
    heads = list(_SECTION.finditer(text))
    out: dict[str, Contract] = {}
    for head, nxt in zip(heads, [*heads[1:], None], strict=True):
        body = text[head.end() : nxt.start() if nxt else len(text)]
        required: set[str] = set()
        optional: set[str] = set()
        for row in _ROW.finditer(body):
            keys = re.findall(r"`([a-z_0-9]+)`", row.group(1))
            (optional if "optional" in row.group(2) else required).update(keys)
        examples = tuple(json.loads(m.group(1)) for m in _EXAMPLE.finditer(body))
        out[head.group(1)] = Contract(
            head.group(1), int(head.group(2)), frozenset(required), frozenset(optional), examples
        )
    return out


def check_documented(doc: dict[str, Any]) -> Contract:
    """Assert that ``doc`` is a documented format with exactly its documented keys.

    Args:
        doc: A parsed ``--json`` output.

    Returns:
        Its contract.
    """
    known = contracts()
    assert doc.get("format") in known, f"format {doc.get('format')!r} is not in {DOC.name}"
    contract = known[doc["format"]]
    assert doc.get("format_version") == contract.version
    keys = set(doc)
    missing = contract.required - keys
    undocumented = keys - contract.required - contract.optional
    assert not missing, f"{contract.name}: documented keys missing from the output: {missing}"
    assert not undocumented, f"{contract.name}: keys not in {DOC.name}: {undocumented}"
    return contract
