"""Opening an ONNX graph in onnxruntime for the detector slot, and naming what it holds.

Both stages of an ONNX detector (`hil.detect.onnx_detector`, `hil.detect.refine`)
open their graphs here: one thread, sequential (a CPU run is one core and
repeatable), nothing but fatal lines in onnxruntime's log (errors are raised, in
one line), and a file that
onnxruntime cannot load is one `DetectorFileError` line. The text helpers write a
graph's shapes and types as the error lines name them. `Normaliser` turns uint8
images into a graph's input as the sidecar's ``[input]`` table says, for both stages.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.detect.errors import DetectorFileError
from hil.detect.onnx_sidecar import InputSettings

__all__ = ["FLOAT_TYPES", "Normaliser", "first_line", "open_session", "shape_text", "type_text"]

#: The input types a detector's graph may take, and the numpy type fed to each.
FLOAT_TYPES = {"tensor(float)": np.float32, "tensor(float16)": np.float16}


def shape_text(shape: Any) -> str:
    """``['batch', 3, 640, 640]`` → ``[batch, 3, 640, 640]`` (unknown as ``?``)."""
    return "[" + ", ".join("?" if d is None else str(d) for d in (shape or [])) + "]"


def type_text(arg: Any) -> str:
    """A graph argument's element type: ``tensor(float)`` → ``float``."""
    return str(arg.type).removeprefix("tensor(").removesuffix(")")


def first_line(exc: BaseException) -> str:
    """An onnxruntime exception as one short line (its type and the reason)."""
    reason = (str(exc).strip().splitlines() or [""])[0]
    reason = reason.rsplit(" : ", 1)[-1].strip()[:160]
    return f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__


def open_session(source: str, providers: list[str]) -> Any:
    """An onnxruntime session (one thread, sequential) or a one-line error."""
    import onnxruntime as ort  # type: ignore[import-untyped]

    options = ort.SessionOptions()
    options.intra_op_num_threads = 1
    options.inter_op_num_threads = 1
    options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    options.log_severity_level = 4  # fatal only: errors are ours to raise, in one line
    try:
        return ort.InferenceSession(source, options, providers=providers)
    except Exception as exc:  # onnxruntime's errors derive from Exception only
        raise DetectorFileError(
            source,
            "",
            "an ONNX model that onnxruntime can load",
            None,
            found_text=first_line(exc),
        ) from None


class Normaliser:
    """uint8 BGR images to a graph's float input: channel order, scale, mean, std, layout.

    Args:
        settings: The sidecar's ``[input]`` table.
        dtype: The graph input's numpy type (`FLOAT_TYPES`).
    """

    def __init__(self, settings: InputSettings, dtype: Any = np.float32) -> None:
        std = np.asarray(settings.std, np.float32)
        # x * scale - mean, over std, as one multiply and one subtract per channel.
        self._gain = (np.float32(settings.scale) / std).astype(np.float32)
        self._offset = (np.asarray(settings.mean, np.float32) / std).astype(np.float32)
        self._order = (2, 1, 0) if settings.channels == "rgb" else (0, 1, 2)
        self._nchw = settings.layout == "nchw"
        self._dtype = dtype

    def __call__(self, images: NDArray[Any]) -> NDArray[Any]:
        """``[N, H, W, 3]`` uint8 BGR to ``[N, 3, H, W]`` (or ``[N, H, W, 3]``) input."""
        n, h, w = images.shape[:3]
        if self._nchw:
            # One pass per channel, straight into the tensor: no BGR->RGB copy, no
            # float intermediate of the whole image, no transpose copy.
            x = np.empty((n, 3, h, w), np.float32)
            for c, src in enumerate(self._order):
                np.multiply(images[..., src], self._gain[c], out=x[:, c], casting="unsafe")
                x[:, c] -= self._offset[c]
        else:
            x = images[..., list(self._order)].astype(np.float32)
            x *= self._gain
            x -= self._offset
        return x if x.dtype == self._dtype else x.astype(self._dtype)
