"""Errors of ``hil resim``: one line naming the log and what it lacks."""

from __future__ import annotations

from hil.errors import HilError

__all__ = ["ResimError"]


class ResimError(HilError):
    """A log that cannot be re-simulated (nothing to reconstruct the platform from...)."""
