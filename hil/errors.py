"""The root of hil's exceptions.

Every error that a user can cause (a bad file, a bad value, a bad option) is a
`HilError`. Subpackages derive their own classes in their `errors.py`; each carries
structured fields and builds a one-line message saying what was expected, what was
found and where. The CLI prints that line as ``error: <message>`` and exits 2.
"""

from __future__ import annotations

__all__ = ["FieldError", "HilError", "SourceError", "UsageError", "one_line"]


def one_line(text: str) -> str:
    """Collapse whitespace so that the CLI's ``error: <message>`` stays on one line."""
    return " ".join(str(text).split())


class HilError(Exception):
    """Base class of every error hil raises for bad input."""

    def command_line(self) -> str:
        """The message in a command-line user's words, which ``hil`` prints.

        The API's message by default; a subclass whose message names a keyword
        argument says the option instead.
        """
        return str(self)


class SourceError(HilError):
    """A file (or other named source) with a key whose value is not what was expected.

    Subclasses set `kind`; the message is one line, ``<kind> <source>: <key>:
    expected <expected>, found <found>``. Pickles with its fields.

    Attributes:
        source: The file (a path, or a name asked for).
        key: The offending key (empty for the whole file).
        expected: What a valid value looks like.
        found: The value found (shown with ``repr``).
        found_text: How the found value is shown, when ``repr`` is not the right way
            (``unknown key 'x'``, ``no such file``).
    """

    kind = "file"

    def __init__(
        self,
        source: str,
        key: str,
        expected: str,
        found: object,
        *,
        found_text: str | None = None,
    ) -> None:
        self.source = source
        self.key = key
        self.expected = expected
        self.found = found
        self.found_text = found_text if found_text is not None else repr(found)
        where = f"{self.kind} {source}: {key}" if key else f"{self.kind} {source}"
        # repr() escapes newlines; found_text is ours, so the message stays one line.
        super().__init__(f"{where}: expected {expected}, found {self.found_text}")

    def __reduce__(self) -> tuple[object, ...]:
        return (
            _rebuild_source_error,
            (type(self), self.source, self.key, self.expected, self.found, self.found_text),
        )


def _rebuild_source_error(
    cls: type[SourceError], source: str, key: str, expected: str, found: object, found_text: str
) -> SourceError:
    """Unpickle a `SourceError` (its keyword-only argument needs a helper)."""
    return cls(source, key, expected, found, found_text=found_text)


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
