"""Reading the TOML files users write (scenarios, suites, manifests) with one-line errors."""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Any

from hil.errors import SourceError

__all__ = ["parse_toml", "read_toml_text"]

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


def read_toml_text(path: str | os.PathLike[str], error: type[SourceError]) -> tuple[str, str]:
    """Read a TOML file's text; a missing or unreadable file becomes ``error``.

    Args:
        path: The file.
        error: The `SourceError` subclass to raise.

    Returns:
        ``(source, text)``: the path as given and the document.
    """
    source = os.fspath(path)
    try:
        return source, Path(source).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(source, "", "an existing TOML file", None, found_text="no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(
            source, "", "a readable UTF-8 TOML file", None, found_text=type(exc).__name__
        ) from None
