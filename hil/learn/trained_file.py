"""The file a training command writes: its ``-o`` checked first, its provenance JSON-safe.

``hil train``, ``hil compress`` and ``hil train-detector`` each write one trained
file: `new_output` refuses a bad ``-o`` before any work starts, `command_line` is
the command that remakes the file (recorded in its metadata) and `finite` makes
the metadata and the ``--json`` summary valid JSON (no NaN, no inf).
"""

from __future__ import annotations

import argparse
import math
import shlex
from pathlib import Path
from typing import Any

from hil.errors import UsageError

__all__ = ["command_line", "finite", "new_output"]


def new_output(command: str, out: str, suffix: str, what: str, force: bool) -> Path:
    """The ``-o`` file of a training command, checked before any work starts.

    Args:
        command: The command's name (``train``, ...), for the message.
        out: ``-o`` as given.
        suffix: The file name's required suffix (``.npz``, ``.onnx``).
        what: What the file is (``policy file``), for the message.
        force: ``--force``: an existing file may be overwritten.

    Returns:
        The path.

    Raises:
        UsageError: Another suffix, an existing file without ``--force``, or a
            folder that does not exist.
    """
    path = Path(out)
    if path.suffix != suffix:
        raise UsageError(f"hil {command}: -o {out}: expected a {suffix} {what} name")
    if path.exists() and not force:
        raise UsageError(f"hil {command}: -o {out}: exists (use --force to overwrite)")
    if not path.parent.is_dir():
        raise UsageError(f"hil {command}: -o {out}: no such directory {str(path.parent)!r}")
    return path


def command_line(command: str, args: argparse.Namespace, flags: tuple[str, ...]) -> str:
    """The command that remakes a trained file (recorded in its metadata).

    Args:
        command: The subcommand, e.g. ``train``.
        args: Its parsed arguments.
        flags: The options to repeat where given, e.g. ``("--config", "--seed")``.

    Returns:
        ``hil COMMAND [FLAG VALUE ...] -o OUT``, shell-quoted.
    """
    parts = ["hil", command]
    for flag in flags:
        value = getattr(args, flag.removeprefix("--").replace("-", "_"))
        if value is not None:
            parts += [flag, str(value)]
    parts += ["-o", args.out]
    return " ".join(shlex.quote(p) for p in parts)


def finite(value: Any) -> Any:
    """NaN and inf become None, recursively (JSON has neither)."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
