"""Errors of the reports: suite files and result files that cannot be used."""

from __future__ import annotations

from hil.errors import HilError

__all__ = ["GoldenManifestError", "ReportError", "ResultsFormatError", "SuiteError"]


class ReportError(HilError):
    """Base class of errors raised by `hil.report`."""

    kind = "report"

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
            _rebuild,
            (type(self), self.source, self.key, self.expected, self.found, self.found_text),
        )


def _rebuild(
    cls: type[ReportError],
    source: str,
    key: str,
    expected: str,
    found: object,
    found_text: str,
) -> ReportError:
    """Unpickle a `ReportError` (its keyword-only argument needs a helper)."""
    return cls(source, key, expected, found, found_text=found_text)


class SuiteError(ReportError):
    """A suite file that cannot be used: bad TOML, unknown key, wrong type or value.

    The message is one line, ``suite <source>: <key>: expected <expected>, found
    <found>``, e.g. ``suite release.toml: seeds: expected a count >= 1 or a non-empty
    list of distinct integers >= 0, found [1, -2]``.

    Attributes:
        source: The suite file.
        key: The offending key (``[tolerances] alpha``, ``scenarios[2]``; empty for
            the whole file).
        expected: What a valid value looks like.
        found: The value found.
        found_text: How the found value is shown.
    """

    kind = "suite"


class ResultsFormatError(ReportError):
    """A results file (``hil suite --json``) that cannot be read back.

    The message is one line, ``results <source>: <key>: expected <expected>, found
    <found>``, e.g. ``results base.json: format_version: expected 1, found 2``.
    """

    kind = "results"


class GoldenManifestError(ReportError):
    """A golden manifest (``hil regress --golden``) that cannot be used."""

    kind = "golden manifest"
