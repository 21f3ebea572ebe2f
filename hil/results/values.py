"""Value checks that the suite-file and results-file readers share.

A checker takes a parsed TOML or JSON value and returns it converted, or raises
`BadValueError` saying what was expected; the reader turns that into its own
one-line error naming the file and the key.
"""

from __future__ import annotations

__all__ = ["BadValueError", "is_number"]


class BadValueError(Exception):
    """A value parser's complaint: what was expected, and how to show the value."""

    def __init__(self, expected: str, found_text: str | None = None) -> None:
        super().__init__(expected)
        self.expected = expected
        self.found_text = found_text


def is_number(value: object) -> bool:
    """Whether a parsed value is an int or a float (a bool is not a number)."""
    return isinstance(value, int | float) and not isinstance(value, bool)
