"""Errors of the reports: suite, envelope files and golden manifests that cannot be used."""

from __future__ import annotations

from hil.errors import HilError, SourceError

__all__ = ["ClusterError", "EnvelopeError", "GoldenManifestError", "ReportError", "SuiteError"]


class ReportError(SourceError):
    """Base class of errors raised by `hil.report` (one line naming file and key)."""

    kind = "report"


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


class GoldenManifestError(ReportError):
    """A golden manifest (``hil regress --golden``) that cannot be used."""

    kind = "golden manifest"


class EnvelopeError(ReportError):
    """An envelope file (``hil envelope``), or envelope results, that cannot be used.

    The message is one line, ``envelope <source>: <key>: expected <expected>, found
    <found>``, e.g. ``envelope e.toml: [x] key: expected a scenario number (...),
    found '[platform] speed'``.
    """

    kind = "envelope"


class ClusterError(HilError):
    """A Ray cluster that cannot run a suite (one line, exit 2).

    Ray is not installed, the cluster cannot be reached, or a node runs another hil
    than the driver's.
    """
