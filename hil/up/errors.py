"""Errors of ``hil up``: a bad launch file, and a run whose nodes fail."""

from __future__ import annotations

from hil.errors import HilError, SourceError

__all__ = ["LaunchError", "UpError"]


class LaunchError(SourceError):
    """A launch file that is not what ``hil up`` expects."""

    kind = "launch file"


class UpError(HilError):
    """A node failed to start, died, or never became ready."""
