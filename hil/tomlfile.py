"""Reading the TOML files users write (scenarios, suites, manifests) with one-line errors.

Every TOML file hil reads goes through `parse_toml` (and, from disk, `read_toml_bytes`
or `read_toml_text`), which hold the limits that no file of hil's needs to reach and
that would otherwise end in a traceback or an unbounded read:

- a document of at most `MAX_TOML_BYTES` (1 MiB);
- tables and arrays nested at most `MAX_TOML_DEPTH` (64) deep (tomllib recurses
  into arrays and inline tables: a deep one is a ``RecursionError``);
- integers of at most `MAX_INT_DIGITS` (308) digits, the float range (Python refuses
  to convert a decimal integer of more than 4300 digits: a ``ValueError``).

Each ends in the caller's `SourceError` subclass naming the file, as a syntax error
does.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from typing import Any

from hil.errors import SourceError

__all__ = [
    "MAX_INT_DIGITS",
    "MAX_TOML_BYTES",
    "MAX_TOML_DEPTH",
    "parse_toml",
    "read_toml_bytes",
    "read_toml_text",
]

#: The largest TOML document read, in bytes (UTF-8).
MAX_TOML_BYTES = 1 << 20
#: The deepest nesting of tables and arrays below the document.
MAX_TOML_DEPTH = 64
#: The most digits of an integer (10**308 is past the float range, and past any range).
MAX_INT_DIGITS = 308

_WHERE = re.compile(r"\s*\(at (line \d+, column \d+|end of document)\)\s*$")
_SIZE_EXPECTED = "a TOML file of at most 1 MiB (1048576 bytes)"
_DEPTH_EXPECTED = f"tables and arrays nested at most {MAX_TOML_DEPTH} deep"
_INT_EXPECTED = f"integers of at most {MAX_INT_DIGITS} digits"
_INT_LIMIT = 10**MAX_INT_DIGITS
# A run of digits (TOML allows _ between them) longer than any accepted integer.
_LONG_DIGITS = re.compile(rf"[0-9][0-9_]{{{MAX_INT_DIGITS},}}")
# A dotted key of more parts than the depth allows, where a key may start (a line, a
# table header, an inline table): tomllib builds a key's tuple part by part, which is
# quadratic (40000 parts took 5 s, a 1 MiB header would take minutes), so such a
# key is refused before tomllib sees it. Every part but the last is followed by a dot.
_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')"""
_LONG_KEY = re.compile(
    rf"(?:^|[{{,\[])[ \t]*(?:{_KEY_PART}[ \t]*\.[ \t]*){{{MAX_TOML_DEPTH + 1}}}", re.M
)


def _line_of(text: str, pos: int) -> str:
    return f"line {text.count(chr(10), 0, pos) + 1}"


def _key_path(path: tuple[str | int, ...]) -> str:
    """A value's place as messages name keys: ``[uav] start_m[0]``, ``seed``."""
    names = [i for i, part in enumerate(path) if isinstance(part, str)]
    if not names:
        return ""
    last = names[-1]
    key = str(path[last]) + "".join(f"[{part}]" for part in path[last + 1 :])
    tables = ".".join(str(part) for part in path[:last])
    return f"[{tables}] {key}" if tables else key


def _check_limits(doc: dict[str, Any], source: str, error: type[SourceError]) -> None:
    """Refuse nesting deeper than `MAX_TOML_DEPTH` and integers past `MAX_INT_DIGITS`.

    Iterative, so a document of any depth is walked without recursion (dotted keys
    and table headers nest without tomllib recursing).
    """
    stack: list[tuple[Any, tuple[str | int, ...]]] = [(doc, ())]
    while stack:
        value, path = stack.pop()
        if isinstance(value, dict | list):
            if len(path) > MAX_TOML_DEPTH:
                shown = _key_path(path[:3]) + "..."
                raise error(
                    source, "", _DEPTH_EXPECTED, None, found_text=f"deeper nesting at {shown}"
                )
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((v, (*path, k)) for k, v in items)
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) >= _INT_LIMIT:
            found = f"an integer of {value.bit_length()} bits"
            raise error(source, _key_path(path), _INT_EXPECTED, None, found_text=found)


def parse_toml(text: str, source: str, error: type[SourceError]) -> dict[str, Any]:
    """Parse TOML text within the limits; a syntax error names the line and column.

    Args:
        text: The document.
        source: Where it came from (for the message).
        error: The `SourceError` subclass to raise.

    Returns:
        The parsed document.

    Raises:
        SourceError: ``error``: bad TOML, or a document past one of the limits.
    """
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_TOML_BYTES:
        raise error(source, "", _SIZE_EXPECTED, None, found_text=f"{size} bytes")
    long_key = _LONG_KEY.search(text)
    if long_key:
        found = f"deeper nesting in the dotted key at {_line_of(text, long_key.start())}"
        raise error(source, "", _DEPTH_EXPECTED, None, found_text=found)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        where = _WHERE.search(message)
        key = where.group(1) if where else ""
        if key == "end of document":
            key = f"line {text.count(chr(10)) + 1}, end of file"
        reason = message[: where.start()] if where else message
        reason = reason[:1].lower() + reason[1:]
        reason = reason.removeprefix("found ")  # the message adds its own "found"
        raise error(source, key, "valid TOML", reason, found_text=reason) from None
    except RecursionError:
        raise error(source, "", _DEPTH_EXPECTED, None, found_text="deeper nesting") from None
    except ValueError as exc:
        # Python's int-string limit: tomllib converts a decimal integer with int().
        long = _LONG_DIGITS.search(text)
        key = _line_of(text, long.start()) if long else ""
        digits = re.search(r"has (\d+) digits", str(exc))
        found = f"an integer of {digits.group(1)} digits" if digits else str(exc).split(";")[0]
        raise error(source, key, _INT_EXPECTED, None, found_text=found) from None
    _check_limits(doc, source, error)
    return doc


def read_toml_bytes(path: str | os.PathLike[str], error: type[SourceError]) -> bytes:
    """Read at most `MAX_TOML_BYTES` of a file; a longer one is ``error``.

    Reads no more than the limit, whatever the file's size. Opening errors
    (``FileNotFoundError``, ...) pass on, for the caller's own words.

    Args:
        path: The file.
        error: The `SourceError` subclass to raise.

    Returns:
        Its bytes.

    Raises:
        SourceError: ``error``: the file is longer than the limit.
    """
    with Path(path).open("rb") as fh:
        data = fh.read(MAX_TOML_BYTES + 1)
    if len(data) > MAX_TOML_BYTES:
        found = f"more than {MAX_TOML_BYTES} bytes"
        raise error(os.fspath(path), "", _SIZE_EXPECTED, None, found_text=found)
    return data


def read_toml_text(path: str | os.PathLike[str], error: type[SourceError]) -> tuple[str, str]:
    """Read a TOML file's text; a missing, unreadable or too long file becomes ``error``.

    Args:
        path: The file.
        error: The `SourceError` subclass to raise.

    Returns:
        ``(source, text)``: the path as given and the document.
    """
    source = os.fspath(path)
    try:
        return source, read_toml_bytes(source, error).decode("utf-8")
    except FileNotFoundError:
        raise error(source, "", "an existing TOML file", None, found_text="no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(
            source, "", "a readable UTF-8 TOML file", None, found_text=type(exc).__name__
        ) from None
