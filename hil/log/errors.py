"""Errors of the log layer: files that are not logs, refused overwrites, bad topic maps.

Each `LogError` keeps its parts as attributes and builds a one-line message that
names the file and says what was expected and what was found, so the CLI can print
it as ``error: <message>``. Every class pickles with its fields.

`McapRecordError` (and its `McapCrcError`) is the MCAP scanner's: its callers catch
it and count the damage as a problem of the log, so it never reaches the user.
"""

from __future__ import annotations

from hil.errors import HilError, one_line

__all__ = [
    "LogError",
    "LogExistsError",
    "LogProblemError",
    "LogReadError",
    "LogWriteError",
    "McapCrcError",
    "McapRecordError",
    "NotALogError",
    "TopicMapError",
]


class LogError(HilError):
    """Base class of errors raised by `hil.log`."""


class NotALogError(LogError):
    """A path that is not a log hil can read.

    Attributes:
        path: The path given.
        reason: What was found there (an empty file, a text file, ...).
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(
            f"{self.path}: not a log ({self.reason}); expected an MCAP file, "
            "a ROS 1 .bag file or a ROS 2 bag folder"
        )

    def __reduce__(self) -> tuple[type[NotALogError], tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class LogReadError(LogError):
    """A log whose container cannot be read (a corrupt bag index, a broken database).

    Attributes:
        path: The log.
        reason: What the reader reported.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(f"{self.path}: cannot read the log: {self.reason}")

    def __reduce__(self) -> tuple[type[LogReadError], tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class LogExistsError(LogError):
    """A writer asked to create a log where a file or folder already exists.

    Attributes:
        path: The existing path.
    """

    def __init__(self, path: str) -> None:
        self.path = str(path)
        super().__init__(
            f"{self.path} already exists, expected a new path "
            "(pass overwrite=True, or --force on the command line, to replace it)"
        )

    def command_line(self) -> str:
        """The message for ``hil``: every command that writes a log takes ``--force``."""
        return f"{self.path} already exists, expected a new path (--force replaces it)"

    def __reduce__(self) -> tuple[type[LogExistsError], tuple[str]]:
        return (type(self), (self.path,))


class LogWriteError(LogError):
    """A writer used wrongly: not open, an unknown channel, a time out of range.

    Attributes:
        path: The log being written.
        reason: What was wrong.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = str(path)
        self.reason = one_line(reason)
        super().__init__(f"{self.path}: cannot write: {self.reason}")

    def __reduce__(self) -> tuple[type[LogWriteError], tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class LogProblemError(LogError):
    """A problem in a log (a bad chunk, an undecodable message) under ``strict=True``.

    Attributes:
        path: The log.
        problem: The problem's one-line description (`LogProblem.describe`).
    """

    def __init__(self, path: str, problem: str) -> None:
        self.path = str(path)
        self.problem = one_line(problem)
        super().__init__(f"{self.path}: {self.problem} (strict mode)")

    def __reduce__(self) -> tuple[type[LogProblemError], tuple[str, str]]:
        return (type(self), (self.path, self.problem))


class TopicMapError(LogError):
    """A topic map that is malformed or does not fit the log.

    Attributes:
        source: The topic map file (or ``<default>``) and, where it matters, the log.
        key: The key, e.g. ``topics.camera``.
        expected: What a usable value looks like.
        found: What was found.
    """

    def __init__(self, source: str, key: str, expected: str, found: str) -> None:
        self.source = str(source)
        self.key = key
        self.expected = one_line(expected)
        self.found = one_line(found)
        super().__init__(f"{self.source}: {key}: expected {self.expected}, found {self.found}")

    def __reduce__(self) -> tuple[type[TopicMapError], tuple[str, str, str, str]]:
        return (type(self), (self.source, self.key, self.expected, self.found))


class McapRecordError(Exception):
    """An MCAP record whose bytes do not parse (cut, out of bounds, not UTF-8, ...).

    Raised by `hil.log.mcap_scan` and caught by its callers (the MCAP reader,
    `hil.log.recovery`), which count the record as a problem of the log: it is not a
    `LogError` because it never reaches the user, and its message (the problem's
    detail) says what is wrong in the record, not which file holds it.
    """


class McapCrcError(McapRecordError):
    """A chunk whose data does not match its CRC (a ``bad-crc`` problem)."""
