"""Checked TOML tables: one reader for a table's keys, and the common value checkers.

A file a user writes (a scenario, a sidecar, a training or compression config) is a
set of tables whose keys each allow one form of value. `read_table` reads one table
of a parsed document (`hil.tomlfile.parse_toml`): each key goes through its
*checker*, a function ``value -> parsed value`` that raises `BadValueError` with the
form it expected. An unknown key or a bad value becomes the caller's
`hil.errors.SourceError` subclass, whose one-line message names the file, the
``[section] key``, the expected form and what was found::

    scenario x.toml: [platform] speed_mps: expected a number in [0, 15] m/s, found 'fast'

A key that is absent is absent from the result, so that ``Params(**values)`` takes
the dataclass's defaults: the defaults are written in one place. The checkers here
cover the common forms (numbers in a range, integers, strings, choices, booleans,
lists of them); a file's own form is a small function that raises `BadValueError`,
and may call these. A sub-table is read by its own `read_table` call (`sub_table`
gets it): after the top level, or in its place in the document when a field's
checker is a closure that makes that call.

A value with a physical meaning has a `Bound`: its documented range and unit, kept
in one table beside each loader (``SCENARIO_BOUNDS``, ...) from which its checker
and its row of the docs' table (`bounds_table`) are made, so that what a file may
hold, what the message says and what the docs say cannot drift apart. `SEED` is
every seed's range (64 bits).
"""

from __future__ import annotations

import math
import reprlib
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from hil.errors import SourceError

__all__ = [
    "SEED",
    "BadValueError",
    "Bound",
    "Checker",
    "as_given",
    "boolean",
    "bounds_table",
    "check_value",
    "choice",
    "integer",
    "is_number",
    "list_of",
    "number",
    "read_sections",
    "read_table",
    "shown",
    "sub_table",
    "text",
]

T = TypeVar("T")

#: A value checker: returns the parsed value or raises `BadValueError`.
Checker = Callable[[Any], T]


class BadValueError(Exception):
    """A checker's complaint about one value.

    Attributes:
        expected: What a valid value looks like (``a number >= 0``).
        found_text: How to show the value found, when its ``repr`` is not the right
            way; None for the ``repr``.
    """

    def __init__(self, expected: str, found_text: str | None = None) -> None:
        super().__init__(expected)
        self.expected = expected
        self.found_text = found_text


def check_value(
    source: str, key: str, value: Any, checker: Checker[T], error: type[SourceError]
) -> T:
    """Run one checker; its complaint becomes ``error`` at ``key``.

    Args:
        source: The file (for the message).
        key: Where the value is, as the message shows it (``[run] seed``).
        value: The value found.
        checker: Its checker.
        error: The `SourceError` subclass to raise.

    Returns:
        What the checker returned.

    Raises:
        SourceError: ``error``, saying what the checker expected and what was found.
    """
    try:
        return checker(value)
    except BadValueError as bad:
        found = bad.found_text if bad.found_text is not None else shown(value)
        raise error(source, key, bad.expected, value, found_text=found) from None


# A value is shown whole when short; a long string, list or number is cut, so that a
# message stays one readable line whatever a file holds.
_REPR = reprlib.Repr()
_REPR.maxlevel = 4
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = 10
_REPR.maxstring = _REPR.maxother = 80
_REPR.maxlong = 40


def shown(value: object) -> str:
    """How a message shows a value found: its ``repr``, cut when it is long.

    Args:
        value: The value.

    Returns:
        ``repr(value)`` for a short value; for a long one its start and end with
        ``...`` between (an integer of thousands of digits, a long string or list).
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 1024:
        # repr of a huge int can exceed Python's int-string limit; say its size.
        return f"an integer of {value.bit_length()} bits"
    try:
        return _REPR.repr(value)
    except ValueError:  # an int past the int-string limit, nested in a list
        return f"a {type(value).__name__} holding a huge integer"


def sub_table(
    source: str,
    doc: Mapping[str, Any],
    name: str,
    error: type[SourceError],
    *,
    expected: str = "a table",
    section: str | None = None,
) -> dict[str, Any]:
    """The table ``[name]`` of a document; ``{}`` when it is absent.

    Args:
        source: The file (for the message).
        doc: The parsed document (or an enclosing table).
        name: The table's key in ``doc``.
        error: The `SourceError` subclass to raise.
        expected: What the message says a valid value is.
        section: The table's name as messages show it (``nodes.ingest`` for the key
            ``ingest`` of ``[nodes]``); default ``name``.

    Returns:
        The table.

    Raises:
        SourceError: ``error`` at ``[section]``: the key holds something else.
    """
    table = doc.get(name, {})
    if not isinstance(table, dict):
        raise error(source, f"[{section or name}]", expected, table)
    return table


def read_table(
    source: str,
    section: str | None,
    table: Mapping[str, Any],
    fields: Mapping[str, Checker[Any]],
    error: type[SourceError],
    *,
    known: str | None = None,
    skip: Collection[str] = (),
    unknown_tables: bool = False,
    unknown_at: str | None = None,
) -> dict[str, Any]:
    """Check the keys of one table, in the table's order.

    A bad value is reported at ``[section] key`` (``key`` at the top level) with what
    its checker expected. An unknown key is reported there too, as ``expected <known>,
    found unknown key 'key'``.

    Args:
        source: The file (for the message).
        section: The table's name as messages show it (``platform``, ``nodes.ingest``);
            None for the document's top level.
        table: The table.
        fields: Each allowed key's checker.
        error: The `SourceError` subclass to raise.
        known: What an unknown key's message expects; default ``one of the keys``
            and the field names, sorted.
        skip: Keys of this table read elsewhere (its sub-tables, at the top level).
        unknown_tables: An unknown key holding a table is an unknown section:
            reported at ``[key]`` as ``found unknown section [key]``.
        unknown_at: Where an unknown key is reported (``[run]``), when not at the key.

    Returns:
        The checkers' results, by key; absent keys are absent.

    Raises:
        SourceError: ``error``: an unknown key or a bad value (the first in the table).
    """
    prefix = f"[{section}] " if section else ""
    if known is None:
        known = "one of the keys " + ", ".join(sorted(fields))
    values: dict[str, Any] = {}
    for key, raw in table.items():
        if key in skip:
            continue
        checker = fields.get(key)
        if checker is None:
            if unknown_tables and isinstance(raw, dict):
                raise error(source, f"[{key}]", known, key, found_text=f"unknown section [{key}]")
            where = prefix + key if unknown_at is None else unknown_at
            raise error(source, where, known, key, found_text=f"unknown key {key!r}")
        values[key] = check_value(source, prefix + key, raw, checker, error)
    return values


def read_sections(
    source: str,
    doc: Mapping[str, Any],
    top: Mapping[str, Checker[Any]],
    sections: Mapping[str, Mapping[str, Checker[Any]]],
    error: type[SourceError],
    *,
    known: str,
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Check a document of top-level keys and named sections (a sidecar's layout).

    Args:
        source: The file (for the message).
        doc: The parsed document.
        top: Each allowed top-level key's checker.
        sections: Per section name, each allowed key's checker (a missing section
            reads as empty).
        error: The `SourceError` subclass to raise.
        known: What an unknown top-level key's message expects.

    Returns:
        The top-level values, and per section its values.

    Raises:
        SourceError: ``error``: an unknown key or section, or a bad value.
    """
    values = read_table(
        source, None, doc, top, error, known=known, skip=sections, unknown_tables=True
    )
    tables = {
        name: read_table(
            source,
            name,
            sub_table(source, doc, name, error),
            keys,
            error,
            known="one of the keys " + ", ".join(keys),
        )
        for name, keys in sections.items()
    }
    return values, tables


# --- checkers ------------------------------------------------------------------------


def is_number(value: object) -> bool:
    """Whether a parsed value is an int or a float (TOML's and JSON's true is no number).

    Args:
        value: The value found.

    Returns:
        True for an int or a float, False for anything else, a bool included.
    """
    return isinstance(value, int | float) and not isinstance(value, bool)


def number(
    lo: float | None = None,
    hi: float | None = None,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    expected: str | None = None,
) -> Checker[float]:
    """A finite number within bounds, as a float.

    Args:
        lo: The lower bound; None for none.
        hi: The upper bound; None for none.
        lo_open: ``lo`` itself is refused.
        hi_open: ``hi`` itself is refused.
        expected: The message's words; default ``a number in [lo, hi]``, ``a number
            >= lo`` (``(``, ``)``, ``>`` for open bounds) or ``a number``.

    Returns:
        The checker.
    """
    if expected is None:
        if lo is not None and hi is not None:
            left, right = "(" if lo_open else "[", ")" if hi_open else "]"
            expected = f"a number in {left}{lo:g}, {hi:g}{right}"
        elif lo is not None:
            expected = f"a number {'>' if lo_open else '>='} {lo:g}"
        elif hi is not None:
            expected = f"a number {'<' if hi_open else '<='} {hi:g}"
        else:
            expected = "a number"
    words = expected

    def check(value: Any) -> float:
        # An int is finite (a huge one from JSON would overflow math.isfinite).
        if not is_number(value) or (isinstance(value, float) and not math.isfinite(value)):
            raise BadValueError(words)
        if lo is not None and (value < lo or (lo_open and value == lo)):
            raise BadValueError(words)
        if hi is not None and (value > hi or (hi_open and value == hi)):
            raise BadValueError(words)
        try:
            return float(value)
        except OverflowError:  # an int beyond the float range
            raise BadValueError(words) from None

    return check


def integer(
    lo: int | None = None,
    hi: int | None = None,
    *,
    notation: Literal["[lo, hi]", "lo..hi"] = "[lo, hi]",
    expected: str | None = None,
) -> Checker[int]:
    """An integer (not a bool) within bounds.

    Args:
        lo: The lower bound; None for none.
        hi: The upper bound (with ``lo``); None for none.
        notation: How the message writes a range: ``an integer in [1, 8]`` or ``an
            integer in 1..8``.
        expected: The message's words; default from the bounds (``an integer >= 0``,
            ``an integer`` without them).

    Returns:
        The checker.
    """
    if expected is None:
        if lo is None:
            expected = "an integer"
        elif hi is None:
            expected = f"an integer >= {lo}"
        elif notation == "lo..hi":
            expected = f"an integer in {lo}..{hi}"
        else:
            expected = f"an integer in [{lo}, {hi}]"
    words = expected

    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise BadValueError(words)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise BadValueError(words)
        return value

    return check


def boolean(value: Any) -> bool:
    """Check ``true`` or ``false``.

    Args:
        value: The value found.

    Returns:
        It.

    Raises:
        BadValueError: It is not a bool.
    """
    if not isinstance(value, bool):
        raise BadValueError("true or false")
    return value


def text(
    *, nonempty: bool = False, strip: bool = True, expected: str | None = None
) -> Checker[str]:
    """A string.

    Args:
        nonempty: Refuse the empty string.
        strip: With ``nonempty``, refuse blanks too (only whitespace).
        expected: The message's words; default ``a non-empty string`` or ``a string``.

    Returns:
        The checker.
    """
    words = expected or ("a non-empty string" if nonempty else "a string")

    def check(value: Any) -> str:
        if not isinstance(value, str):
            raise BadValueError(words)
        if nonempty and not (value.strip() if strip else value):
            raise BadValueError(words)
        return value

    return check


def choice(choices: Iterable[str], *, expected: str | None = None) -> Checker[str]:
    """One of a few strings.

    Args:
        choices: The allowed strings, in the order the message lists them.
        expected: The message's words; default ``one of 'a', 'b'``.

    Returns:
        The checker.
    """
    allowed = tuple(choices)
    words = expected if expected is not None else "one of " + ", ".join(map(repr, allowed))

    def check(value: Any) -> str:
        if not isinstance(value, str) or value not in allowed:
            raise BadValueError(words)
        return value

    return check


def list_of(
    item: Checker[T], *, expected: str, min_len: int = 0, max_len: int | None = None
) -> Checker[tuple[T, ...]]:
    """A list whose every item passes ``item``, as a tuple of its results.

    Args:
        item: The checker of each item.
        expected: The message's words for the whole list (an item's complaint is
            reported as the list's).
        min_len: The fewest items.
        max_len: The most items; None for no limit.

    Returns:
        The checker.
    """

    def check(value: Any) -> tuple[T, ...]:
        if not isinstance(value, list) or len(value) < min_len:
            raise BadValueError(expected)
        if max_len is not None and len(value) > max_len:
            raise BadValueError(expected)
        try:
            return tuple(item(v) for v in value)
        except BadValueError:
            raise BadValueError(expected) from None

    return check


def as_given(checker: Checker[Any]) -> Checker[Any]:
    """Check with ``checker`` but keep the value as the file wrote it.

    For configs that pass their values on unchanged (an integer written where a
    number is asked stays an int, as recorded in a policy file's metadata).

    Args:
        checker: The check.

    Returns:
        The checker.
    """

    def check(value: Any) -> Any:
        checker(value)
        return value

    return check


# --- bounds --------------------------------------------------------------------------


def _figure(value: float) -> str:
    """A bound as the docs and messages write it (``2**64``, ``3600``, ``0.125``)."""
    if isinstance(value, int) and value >= 2**32 and value & (value - 1) == 0:
        return f"2**{value.bit_length() - 1}"
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True, slots=True)
class Bound:
    """The documented range of one value: its interval, its unit and why.

    Attributes:
        lo: The lower bound.
        hi: The upper bound.
        unit: The unit as the docs write it (``m``, ``m/s``, ``deg``, ``s``); empty
            for a plain number.
        why: Where the range comes from, for the docs (``DJI max altitude``).
        lo_open: ``lo`` itself is refused.
        hi_open: ``hi`` itself is refused.
        integer: Only integers (not bools) are accepted, and kept as ints.
    """

    lo: float
    hi: float
    unit: str = ""
    why: str = ""
    lo_open: bool = False
    hi_open: bool = False
    integer: bool = False

    @property
    def interval(self) -> str:
        """The interval, ``[0, 500]`` or ``[0, 2**64)``."""
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{left}{_figure(self.lo)}, {_figure(self.hi)}{right}"

    @property
    def expected(self) -> str:
        """The message's words: ``a number in [0, 500] m``, ``an integer in [0, 2**64)``."""
        kind = "an integer" if self.integer else "a number"
        return f"{kind} in {self.interval}" + (f" {self.unit}" if self.unit else "")

    def contains(self, value: object) -> bool:
        """Whether a value is of the right kind and within the interval.

        Args:
            value: Anything (a parsed TOML or JSON value, an option).

        Returns:
            True for a finite number (an integer when `integer`) inside the bounds.
        """
        if isinstance(value, bool) or not isinstance(value, int | float):
            return False
        if self.integer and not isinstance(value, int):
            return False
        if isinstance(value, float) and not math.isfinite(value):
            return False
        # int-to-float comparisons are exact in Python: a huge int never overflows here.
        if value < self.lo or (self.lo_open and value == self.lo):
            return False
        return not (value > self.hi or (self.hi_open and value == self.hi))

    def check(self, value: Any) -> Any:
        """The checker of this bound: the value as a float (an int when `integer`).

        Args:
            value: The value found.

        Returns:
            It, as a float, or as an int for an integer bound.

        Raises:
            BadValueError: It is not a number in the bounds, with `expected`.
        """
        if not self.contains(value):
            raise BadValueError(self.expected)
        return int(value) if self.integer else float(value)


#: Every seed: a 64-bit unsigned integer (numpy's generators take any; logs and
#: results store 64 bits).
SEED = Bound(0, 2**64, why="64-bit seeds", hi_open=True, integer=True)


def bounds_table(bounds: Mapping[str, Bound]) -> str:
    """The Markdown table of a loader's bounds, as its docs page shows it.

    Args:
        bounds: Key (as messages name it) to bound, in the docs' order.

    Returns:
        The table's lines, header included, each ending in a newline.
    """
    lines = ["| key | range | unit | why |", "| --- | --- | --- | --- |"]
    for key, bound in bounds.items():
        kind = "integer " if bound.integer else ""
        lines.append(
            f"| `{key}` | {kind}{bound.interval} | {bound.unit or '-'} | {bound.why or '-'} |"
        )
    return "\n".join(lines) + "\n"
