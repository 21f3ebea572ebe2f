"""Errors of the pure core: geometry, camera profiles and controller inputs."""

from __future__ import annotations

from hil.errors import HilError

__all__ = ["BBoxError", "CameraProfileError", "CoreError"]


class CoreError(HilError):
    """Base class of errors raised by `hil.core`."""


class BBoxError(CoreError):
    """A bounding box that the geometry cannot use.

    Attributes:
        field: Which value was wrong (``xmin``, ``ymax``, ...).
        value: The value found.
        expected: What a usable value looks like.
    """

    def __init__(self, field: str, value: float, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"bad bounding box: {field}={value!r}, expected {expected}")


class CameraProfileError(CoreError):
    """A camera profile with impossible values, or an unknown profile name.

    Attributes:
        field: The profile field (or ``name``).
        value: The value found.
        expected: What was expected.
    """

    def __init__(self, field: str, value: object, expected: str) -> None:
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"bad camera profile: {field}={value!r}, expected {expected}")
