"""The root of hil's exceptions.

Every error that a user can cause (a bad file, a bad value, a bad option) is a
`HilError`. Subpackages derive their own classes in their `errors.py`; each carries
structured fields and builds a one-line message saying what was expected, what was
found and where. The CLI prints that line as ``error: <message>`` and exits 2.
"""

from __future__ import annotations

__all__ = ["HilError"]


class HilError(Exception):
    """Base class of every error hil raises for bad input."""
