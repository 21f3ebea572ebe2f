"""Progress of long commands on stderr: drawn on a terminal, silent anywhere else.

One library draws every bar of the ``hil`` command: rich (``rich.progress``). It is
already what Stable-Baselines3's own bar draws with, its text columns carry what a
bar of steps cannot (a landing's simulated time and phase), and its console does
the terminal test (``Console.is_terminal``, which also honours ``TERM=dumb``). A
bar goes to stderr only, so stdout stays the summary or the ``--json`` object;
when stderr is not a terminal (a pipe, a file, CI) or the command was given
``--quiet``, nothing is drawn and rich is not even imported.
"""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any, TextIO

__all__ = ["Progress", "progress"]


class Progress:
    """One task's bar on stderr; a no-op when disabled.

    Use as a context manager: ``with progress("landing", total=90.0, unit="s") as bar:
    bar.update(12.5, phase="TRACKING")``.

    Attributes:
        enabled: Whether anything is drawn.
    """

    def __init__(
        self,
        what: str,
        *,
        total: float | None,
        unit: str,
        enabled: bool,
        stream: TextIO,
        fields: tuple[str, ...] = (),
    ) -> None:
        """Prepare the bar (nothing is drawn before ``__enter__``).

        Args:
            what: The task's name, shown first.
            total: The amount that completes it (None: unknown, no bar, just a count).
            unit: What is counted (``s`` simulated, ``frames``, ``steps``, ``runs``).
            enabled: Draw at all.
            stream: Where to draw (stderr).
            fields: Names of the text fields `update` sets, shown after the count.
        """
        self.enabled = enabled
        self._what = what
        self._total = total
        self._unit = unit
        self._stream = stream
        self._fields = fields
        self._live: Any = None
        self._task: Any = None

    def __enter__(self) -> Progress:
        if not self.enabled:
            return self
        from rich.console import Console
        from rich.progress import BarColumn, TextColumn, TimeElapsedColumn
        from rich.progress import Progress as RichProgress

        console = Console(file=self._stream, stderr=True)
        if not console.is_terminal:  # a stream that only says it is a tty
            self.enabled = False
            return self
        digits = 1 if self._unit == "s" else 0  # simulated seconds to a tenth
        count = f"{{task.completed:.{digits}f}}"
        if self._total is not None:
            count += f"/{{task.total:.{digits}f}}"
        columns: list[Any] = [TextColumn("[bold]{task.description}")]
        if self._total is not None:
            columns.append(BarColumn())
        columns.append(TextColumn(f"{count} {self._unit}"))
        columns += [TextColumn(f"{{task.fields[{name}]}}") for name in self._fields]
        columns.append(TimeElapsedColumn())
        # stdout is never redirected into the bar's console: it stays the command's
        # output; what is written to stderr meanwhile is shown above the bar.
        self._live = RichProgress(*columns, console=console, transient=True, redirect_stdout=False)
        self._live.__enter__()
        self._task = self._live.add_task(
            self._what, total=self._total, **dict.fromkeys(self._fields, "")
        )
        return self

    def update(self, completed: float, **fields: str) -> None:
        """Set how far the task is, and its text fields.

        Args:
            completed: The amount done, in the bar's unit.
            **fields: Values of the fields named at construction.
        """
        if self._live is not None:
            self._live.update(self._task, completed=completed, **fields)

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._live is not None:
            self._live.__exit__(kind, value, traceback)
            self._live = None


def progress(
    what: str,
    *,
    total: float | None,
    unit: str,
    quiet: bool = False,
    fields: tuple[str, ...] = (),
    stream: TextIO | None = None,
) -> Progress:
    """A bar on stderr when it is a terminal and the command is not ``--quiet``.

    Args:
        what: The task's name.
        total: The amount that completes it (None: unknown).
        unit: What is counted.
        quiet: The command's ``--quiet``: never draw.
        fields: Names of the text fields `Progress.update` sets.
        stream: Where to draw (default: ``sys.stderr`` at the time of the call).

    Returns:
        The `Progress` (use it as a context manager).
    """
    out = sys.stderr if stream is None else stream
    enabled = not quiet and out.isatty()
    return Progress(what, total=total, unit=unit, enabled=enabled, stream=out, fields=fields)
