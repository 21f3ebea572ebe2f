"""Reading the TOML files users write (scenarios, suites, manifests) with one-line errors."""

from __future__ import annotations

import re
import tomllib
from typing import Any

from hil.errors import SourceError

__all__ = ["parse_toml"]

_WHERE = re.compile(r"\s*\(at (line \d+, column \d+|end of document)\)\s*$")


def parse_toml(text: str, source: str, error: type[SourceError]) -> dict[str, Any]:
    """Parse TOML text; a syntax error becomes ``error`` naming the line and column.

    Args:
        text: The document.
        source: Where it came from (for the message).
        error: The `SourceError` subclass to raise.

    Returns:
        The parsed document.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = _WHERE.search(message)
        key = where.group(1) if where else ""
        if key == "end of document":
            key = f"line {text.count(chr(10)) + 1}, end of file"
        reason = message[: where.start()] if where else message
        reason = reason[:1].lower() + reason[1:]
        raise error(source, key, "valid TOML", reason, found_text=reason) from None
