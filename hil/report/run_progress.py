"""The progress of a suite's runs on stderr, as ``hil suite`` and ``hil envelope`` show it."""

from __future__ import annotations

from typing import TYPE_CHECKING, TextIO

if TYPE_CHECKING:
    from hil.progress import Progress
    from hil.results import Record

__all__ = ["RunProgress"]


class RunProgress:
    """A bar of runs on a terminal (`hil.progress`); one line per run elsewhere.

    Off a terminal each finished run is a line of its own (a CI log keeps them), the
    one place where hil writes progress to a pipe; ``--quiet`` turns it off. It is
    `hil.report.runner.run_suite`'s ``progress``.
    """

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.tty = stream.isatty()
        self._bar: Progress | None = None

    def close(self) -> None:
        """Take the bar off the terminal (after the last run, or on an error)."""
        if self._bar is not None:
            self._bar.__exit__(None, None, None)
            self._bar = None

    def __call__(self, done: int, total: int, record: Record) -> None:
        """Show one finished run."""
        from hil.results import RunError, run_id

        rid = run_id(record.scenario, record.seed)
        if isinstance(record, RunError):
            what = "error"
        elif record.inside_target:
            what = f"inside {100 * record.deviation_m:.1f} cm"
        else:
            what = "outside" if record.landed else "timeout"
        if self.tty:
            if self._bar is None:
                from hil.progress import progress

                self._bar = progress(
                    "suite", total=total, unit="runs", fields=("last",), stream=self.stream
                ).__enter__()
            self._bar.update(done, last=f"{rid}: {what}")
            if done == total:
                self.close()
            return
        self.stream.write(f"[{done:>{len(str(total))}}/{total}] {rid}: {what}\n")
        self.stream.flush()
