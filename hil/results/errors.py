"""Errors of the results files: a ``hil suite --json`` file that cannot be read back."""

from __future__ import annotations

from hil.errors import SourceError

__all__ = ["BridgeReportError", "ResultsFormatError"]


class ResultsFormatError(SourceError):
    """A results file (``hil suite --json``) that cannot be read back.

    The message is one line, ``results <source>: <key>: expected <expected>, found
    <found>``, e.g. ``results base.json: format_version: expected 1, found 2``.
    """

    kind = "results"


class BridgeReportError(ResultsFormatError):
    """A DJI bridge ``--report`` file that is not a ``hil-bridge-report`` (docs/json.md).

    The message is one line, ``bridge report <source>: <key>: expected <expected>,
    found <found>``.
    """

    kind = "bridge report"
