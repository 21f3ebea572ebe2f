"""The root of hil's exceptions.

Every error that a user can cause (a bad file, a bad value, a bad option) is a
`HilError`. Subpackages derive their own classes in their `errors.py`; each carries
structured fields and builds a one-line message saying what was expected, what was
found and where. The CLI prints that line as ``error: <message>`` and exits 2.
"""

from __future__ import annotations

__all__ = ["FieldError", "HilError", "UsageError"]


class HilError(Exception):
    """Base class of every error hil raises for bad input."""


class UsageError(HilError):
    """Bad command-line usage (an option's value, a missing argument)."""


class FieldError(HilError):
    """One named value was not what was expected.

    Subclasses set `prefix`; the message is ``<prefix>: <field>=<value>, expected
    <expected>``. Pickles with its fields, so it survives a worker process.

    Attributes:
        field: Which value was wrong.
        value: The value found.
        expected: What a usable value looks like.
    """

    prefix = "bad value"

    def __init__(self, field: str, value: object, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{self.prefix}: {field}={value!r}, expected {expected}")

    def __reduce__(self) -> tuple[type[FieldError], tuple[str, object, str]]:
        return (type(self), (self.field, self.value, self.expected))
