"""Command-line value types shared by the subcommands (argparse ``type=``).

Each raises ``argparse.ArgumentTypeError`` with ``expected ..., found '...'``, which
the CLI turns into its one-line ``error:`` and exit 2.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["integer_at_least", "number_at_least"]


def integer_at_least(low: int) -> Callable[[str], int]:
    """A type accepting integers ``>= low``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = low - 1
        if value < low:
            raise argparse.ArgumentTypeError(f"expected an integer >= {low}, found {text!r}")
        return value

    return parse


def number_at_least(low: float) -> Callable[[str], float]:
    """A type accepting finite or infinite numbers ``>= low`` (not NaN)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        if not value >= low:
            raise argparse.ArgumentTypeError(f"expected a number >= {low:g}, found {text!r}")
        return value

    return parse
