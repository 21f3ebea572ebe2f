"""Errors of the message layer: unknown types and bytes that do not encode or decode."""

from __future__ import annotations

from hil.errors import HilError, one_line

__all__ = ["MessageDecodeError", "MessageEncodeError", "MsgError", "UnknownTypeError"]


class MsgError(HilError):
    """Base class of errors raised by `hil.msgs`."""


class UnknownTypeError(MsgError):
    """A message type name that the typestore does not know.

    Attributes:
        typename: The name asked for, e.g. ``hil_msgs/msg/Nope``.
    """

    def __init__(self, typename: str) -> None:
        self.typename = typename
        super().__init__(
            f"unknown message type {typename!r}, expected a ROS 2 Jazzy, hil_msgs or "
            "foxglove_msgs type such as 'sensor_msgs/msg/CompressedImage'"
        )

    def __reduce__(self) -> tuple[type[UnknownTypeError], tuple[str]]:
        # Rebuild from the fields, not the message, so the error crosses processes.
        return (type(self), (self.typename,))


class MessageDecodeError(MsgError):
    """Bytes that are not a CDR message of the expected type.

    Attributes:
        typename: The type the bytes were decoded as.
        reason: What was wrong with them (truncated, bad header, ...).
    """

    def __init__(self, typename: str, reason: str) -> None:
        self.typename = typename
        self.reason = one_line(reason)
        super().__init__(f"cannot decode {typename}: {self.reason}")

    def __reduce__(self) -> tuple[type[MessageDecodeError], tuple[str, str]]:
        return (type(self), (self.typename, self.reason))


class MessageEncodeError(MsgError):
    """A message whose values cannot be written as its CDR type.

    Attributes:
        typename: The type the message was encoded as.
        reason: What was wrong (a value out of range, a missing field, ...).
    """

    def __init__(self, typename: str, reason: str) -> None:
        self.typename = typename
        self.reason = one_line(reason)
        super().__init__(f"cannot encode {typename}: {self.reason}")

    def __reduce__(self) -> tuple[type[MessageEncodeError], tuple[str, str]]:
        return (type(self), (self.typename, self.reason))
