"""Command-line value types shared by the subcommands (argparse ``type=``).

Each raises ``argparse.ArgumentTypeError`` with ``expected ..., found '...'``, which
the CLI turns into its one-line ``error:`` and exit 2.
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from typing import Any

from hil.tomltable import Bound

#: ``--domain-id``: ROS 2's range under its default port scheme (0-232; 0-101 keeps
#: clear of Linux's ephemeral ports where DDS is in use). hil's keys hold any, but a
#: domain rmw_zenoh and ROS 2 tools cannot join would be a silent dead end.
DOMAIN_ID = Bound(0, 232, integer=True, why="ROS 2's default port scheme")

__all__ = [
    "DOMAIN_ID",
    "in_bound",
    "integer_at_least",
    "non_negative_integer",
    "number_above",
    "number_at_least",
    "output_file",
]


def in_bound(bound: Bound) -> Callable[[str], Any]:
    """A type accepting a number (an integer for an integer bound) within ``bound``."""

    def parse(text: str) -> Any:
        try:
            value: float | None = int(text) if bound.integer else float(text)
        except ValueError:  # not a number, or past the int-string limit
            value = None
        if value is None or not bound.contains(value):
            raise argparse.ArgumentTypeError(f"expected {bound.expected}, found {text[:40]!r}")
        return value

    return parse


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


def non_negative_integer(text: str) -> int:
    """A type accepting a string of digits only (no sign, no blanks), e.g. a seed."""
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, found {text!r}")
    return int(text)


def _number(low: float, strict: bool, finite: bool) -> Callable[[str], float]:
    """A type accepting numbers ``> low`` (strict) or ``>= low``, never NaN."""
    bound = f"> {low:g}" if strict else f">= {low:g}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = float("nan")
        ok = value > low if strict else value >= low  # False for NaN
        if not ok or (finite and not math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected a number {bound}, found {text!r}")
        return value

    return parse


def number_at_least(low: float, *, finite: bool = False) -> Callable[[str], float]:
    """A type accepting numbers ``>= low`` (not NaN; not infinite when ``finite``)."""
    return _number(low, strict=False, finite=finite)


def number_above(low: float, *, finite: bool = False) -> Callable[[str], float]:
    """A type accepting numbers ``> low`` (not NaN; not infinite when ``finite``)."""
    return _number(low, strict=True, finite=finite)


def output_file(text: str) -> str:
    """A file to write later (``--json``, ``--png``, ``--junit``): checked now.

    A run of hours must not end on ``No such file or directory``: the folder must
    exist and take a new file, and the path must not be a folder or a file that
    cannot be written. The file itself is not created here: a scratch file in its
    folder is (and removed), the one test that holds for root, read-only mounts and
    immutable folders alike.
    """
    folder = os.path.dirname(text) or "."
    if not text:
        problem = "empty"
    elif os.path.isdir(text):
        problem = "a directory"
    elif not os.path.isdir(folder):
        state = "is not a directory" if os.path.exists(folder) else "does not exist"
        problem = f"in {folder}, which {state}"
    else:
        problem = _unwritable(text, folder)
    if problem:
        raise argparse.ArgumentTypeError(
            f"expected a file that can be written, {text!r} is {problem}"
        )
    return text


def _unwritable(path: str, folder: str) -> str:
    """Why ``path`` in ``folder`` cannot be written, or ``""``."""
    exists = os.path.exists(path)
    try:
        if exists:
            with open(path, "r+b"):
                pass
        else:
            fd, scratch = tempfile.mkstemp(dir=folder, prefix=".hil-write-check-")
            os.close(fd)
            os.unlink(scratch)
    except OSError as exc:
        where = "a file that" if exists else f"in {folder}, which"
        return f"{where} cannot be written ({exc.strerror or type(exc).__name__})"
    return ""
