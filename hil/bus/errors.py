"""Errors of the transport layer: bad key expressions, attachments, endpoints, sessions.

Each class keeps its parts as attributes and builds a one-line message saying what
was expected and what was found, so the CLI can print it as ``error: <message>``
(docs/architecture.md §10). Every class pickles with its fields, so it survives a worker process.
"""

from __future__ import annotations

from hil.errors import FieldError, HilError, one_line

__all__ = [
    "AttachmentError",
    "BusConfigError",
    "BusError",
    "EndpointError",
    "KeyExprError",
    "SecureDirError",
    "SessionError",
    "TopicNameError",
    "TransportClosedError",
    "ZenohConfigFileError",
]


class BusError(HilError):
    """Base class of errors raised by `hil.bus`."""


class TopicNameError(BusError):
    """A ROS 2 topic name that cannot become an rmw_zenoh key expression.

    Attributes:
        topic: The name given.
        problem: What is wrong with it.
    """

    def __init__(self, topic: str, problem: str) -> None:
        self.topic = topic
        self.problem = one_line(problem)
        super().__init__(
            f"bad topic name {topic!r}: {self.problem}; expected '/'-separated tokens of "
            "letters, digits and '_' not starting with a digit, such as '/camera/image'"
        )

    def __reduce__(self) -> tuple[type[TopicNameError], tuple[str, str]]:
        return (type(self), (self.topic, self.problem))


class KeyExprError(BusError):
    """A Zenoh key expression that is not an rmw_zenoh topic key.

    Attributes:
        key: The key expression given.
        problem: What is wrong with it.
    """

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        self.problem = one_line(problem)
        super().__init__(
            f"bad rmw_zenoh key expression {key!r}: {self.problem}; expected "
            "<domain_id>/<topic>/<package>::msg::dds_::<Name>_/RIHS01_<64 hex digits>"
        )

    def __reduce__(self) -> tuple[type[KeyExprError], tuple[str, str]]:
        return (type(self), (self.key, self.problem))


class AttachmentError(BusError):
    """Bytes, or values, that are not an rmw_zenoh sample attachment.

    Attributes:
        problem: What was wrong (the length found, the GID length byte found, ...).
    """

    def __init__(self, problem: str) -> None:
        self.problem = one_line(problem)
        super().__init__(
            f"bad rmw_zenoh attachment: {self.problem}; expected 33 bytes: int64 LE sequence "
            "number, int64 LE source timestamp, the byte 0x10, a 16-byte publisher GID"
        )

    def __reduce__(self) -> tuple[type[AttachmentError], tuple[str]]:
        return (type(self), (self.problem,))


class EndpointError(BusError):
    """A Zenoh endpoint string (``--connect`` / ``--listen``) that is malformed.

    Attributes:
        endpoint: The string given.
        problem: What is wrong with it.
    """

    def __init__(self, endpoint: str, problem: str) -> None:
        self.endpoint = endpoint
        self.problem = one_line(problem)
        super().__init__(
            f"bad Zenoh endpoint {endpoint!r}: {self.problem}; expected "
            "<protocol>/<host>:<port> such as 'tcp/127.0.0.1:7447'"
        )

    def __reduce__(self) -> tuple[type[EndpointError], tuple[str, str]]:
        return (type(self), (self.endpoint, self.problem))


class BusConfigError(BusError, FieldError):
    """One Zenoh configuration value was not what was expected.

    The message is ``bad Zenoh config: <field>=<value>, expected <expected>``.
    """

    prefix = "bad Zenoh config"


class ZenohConfigFileError(BusError):
    """A Zenoh configuration file that is missing or that Zenoh does not accept.

    It came from ``--zenoh-config`` or ``ZENOH_SESSION_CONFIG_URI``.

    Attributes:
        path: The file.
        reason: What is wrong, on one line.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = one_line(reason)
        super().__init__(f"Zenoh config {path}: {self.reason}")

    def __reduce__(self) -> tuple[type[ZenohConfigFileError], tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class SecureDirError(BusError):
    """A secure-mode directory (``--secure DIR``) that cannot be used.

    Attributes:
        path: The directory or file at fault.
        reason: What is wrong, on one line.
    """

    def __init__(self, path: str, reason: str) -> None:
        self.path = path
        self.reason = one_line(reason)
        super().__init__(f"secure mode {path}: {self.reason}")

    def __reduce__(self) -> tuple[type[SecureDirError], tuple[str, str]]:
        return (type(self), (self.path, self.reason))


class SessionError(BusError):
    """Zenoh refused to open a session (a port in use, an unreachable endpoint).

    Attributes:
        where: The endpoints the session was to listen on or connect to.
        reason: What Zenoh reported.
    """

    def __init__(self, where: str, reason: str) -> None:
        self.where = one_line(where)
        self.reason = one_line(reason)
        super().__init__(f"cannot open a Zenoh session ({self.where}): {self.reason}")

    def __reduce__(self) -> tuple[type[SessionError], tuple[str, str]]:
        return (type(self), (self.where, self.reason))


class TransportClosedError(BusError):
    """A publisher or transport used after `close()`.

    Attributes:
        what: What was used (``publisher /camera/image``, ``transport``).
    """

    def __init__(self, what: str) -> None:
        self.what = what
        super().__init__(f"{what} is closed; expected an open transport")

    def __reduce__(self) -> tuple[type[TransportClosedError], tuple[str]]:
        return (type(self), (self.what,))
