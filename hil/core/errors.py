"""Errors of the pure core: geometry, camera profiles and controller inputs."""

from __future__ import annotations

from hil.errors import FieldError, HilError

__all__ = ["BBoxError", "CameraProfileError", "CoreError"]


class CoreError(HilError):
    """Base class of errors raised by `hil.core`."""


class BBoxError(CoreError, FieldError):
    """A bounding box that the geometry cannot use (``field`` names the value)."""

    prefix = "bad bounding box"


class CameraProfileError(CoreError, FieldError):
    """A camera profile with impossible values, or an unknown profile name."""

    prefix = "bad camera profile"
