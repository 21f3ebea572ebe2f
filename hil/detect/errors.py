"""Errors of the detectors and of the frame codec."""

from __future__ import annotations

from hil.errors import FieldError, HilError, SourceError

__all__ = [
    "DetectError",
    "DetectorDeviceError",
    "DetectorFileError",
    "DetectorSpecError",
    "FrameDecodeError",
    "FrameEncodeError",
    "FrameError",
    "HsvParamsError",
]


class DetectError(HilError):
    """Base class of errors raised by `hil.detect` and the frame codec."""


class FrameError(DetectError):
    """A frame that is not an (H, W, 3) uint8 BGR image.

    Attributes:
        where: Who received the frame (``HsvDetector.detect``, ``encode_frame``).
        shape: The shape found (None when the value is not an array).
        dtype: The dtype found, as text (or the type name when not an array).
    """

    def __init__(self, where: str, shape: tuple[int, ...] | None, dtype: str) -> None:
        self.where = where
        self.shape = shape
        self.dtype = dtype
        found = f"shape {shape} dtype {dtype}" if shape is not None else f"a {dtype}"
        super().__init__(
            f"bad frame for {where}: expected an (H, W, 3) uint8 BGR array, found {found}"
        )


class FrameDecodeError(DetectError):
    """Compressed frame bytes that do not decode, or a format we do not know.

    Attributes:
        format: The ``format`` string of the CompressedImage.
        reason: What was wrong.
    """

    def __init__(self, format: str, reason: str) -> None:
        self.format = format
        self.reason = reason
        super().__init__(f"cannot decode frame of format {format!r}: {reason}")


class FrameEncodeError(DetectError, FieldError):
    """A frame or quality that cannot be encoded (``field`` names the argument)."""

    prefix = "cannot encode frame"


class HsvParamsError(DetectError, FieldError):
    """An HSV detector threshold out of its meaningful range (a `HsvParams` field)."""

    prefix = "bad HSV detector parameter"


class DetectorSpecError(DetectError, FieldError):
    """A ``--detector`` spec that names no detector (`hil.detect.registry`)."""

    prefix = "bad detector"


class DetectorFileError(DetectError, SourceError):
    """An ONNX detector, or its sidecar, that does not fit what hil reads from it.

    ``source`` is the ``.onnx`` file or its sidecar; ``key`` the sidecar key or the
    graph's input or output that does not fit.
    """

    kind = "detector file"


class DetectorDeviceError(DetectError, FieldError):
    """A ``--device`` the detector cannot run on here (``cuda`` without CUDA)."""

    prefix = "bad device"
