"""The public reader API: `open_log`, `LogReader`, and the `LogMessage` s it yields.

`open_log` looks at what the path holds (not at its name: `hil.log.formats`) and
returns that format's `LogReader`, which yields `LogMessage` objects in log-time
order, with ``data`` as ROS 2 CDR (encapsulation header included) whatever the
format. The backends: MCAP files are read by `hil.log.mcap_reader` over hil's own
scanner (`hil.log.mcap_scan`), which reads a truncated or damaged file up to and
around the damage; ROS 1 and ROS 2 bags by `hil.log.bag_reader` through `rosbags`.
Types a log carries that hil lacks are learnt from its own definitions
(`hil.log.type_learning`). The types the backends share live in
`hil.log.reader_base`; this module dispatches to the backends, which never import it.

Nothing is dropped silently: every message that is skipped is counted in
`LogReader.problems`; with ``strict=True`` the first problem raises
`LogProblemError` instead.
"""

from __future__ import annotations

from pathlib import Path

from hil.log.formats import FORMATS, by_name, detect_format
from hil.log.reader_base import PROBLEM_KINDS, LogMessage, LogProblem, LogReader
from hil.log.sniff import log_root

__all__ = [
    "FORMATS",
    "PROBLEM_KINDS",
    "LogMessage",
    "LogProblem",
    "LogReader",
    "open_log",
]


def open_log(path: str | Path, *, strict: bool = False, validate: bool = True) -> LogReader:
    """Open a log for reading, whatever its format.

    Args:
        path: An MCAP file, a ROS 1 ``.bag`` file, or a ROS 2 bag folder
            (sqlite3 or mcap storage).
        strict: Raise `LogProblemError` at the first problem instead of counting it.
        validate: Decode every message as it is read, counting (and skipping)
            those that do not decode. Off, messages are passed on unchecked.

    Returns:
        The open reader (a context manager).

    Raises:
        NotALogError: The path is not a log.
        LogReadError: A bag whose container cannot be read.
        LogProblemError: Under ``strict``, a problem found when opening.
    """
    fmt = by_name(detect_format(path))
    return fmt.open(log_root(path), strict=strict, validate=validate)
