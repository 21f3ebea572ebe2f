"""Anyone's ONNX detector in the detector slot (``--detector PATH.onnx``).

`load_onnx_detector` reads the sidecar (`hil.detect.onnx_sidecar`), opens the graph
in onnxruntime on the execution provider of ``--device`` (`hil.detect.device`; one
thread, sequential, so a CPU run is one core and repeatable) and checks that the two
fit, before any frame:

* the graph has one input, float (or float16), of rank 4, batch 1 (or dynamic),
  3 channels where the sidecar's ``[input] layout`` puts them, and a height and width
  that equal the sidecar's (or, left out there, are fixed in the graph), at most
  `MAX_INPUT_SIDE` a side and `MAX_INPUT_PIXELS` in all (memory per frame);
* the output read (``[output] name``, else the first) is float and has the shape of
  ``[output] layout`` (`hil.detect.layouts.check_output_shape`), first as declared,
  then as a blank frame actually runs it; that run also gives the class count C,
  and ``[output] class_index`` must be below it.

Any mismatch is one `DetectorFileError` naming the file and what does not fit. A
sidecar with a ``[refine]`` table has its second stage loaded and checked too
(`hil.detect.refine`).

Per frame (`OnnxDetector.detect`): fit the BGR frame to the input (letterbox or
stretch, resampled as ``[input] interpolation`` says: `hil.detect.resample`),
reorder the channels, ``x * scale``, minus ``mean``, over ``std``, run, and decode
(`hil.detect.layouts.decode_detections`): the best helipad box after NMS, or not
found; with a second stage, its best refined box.
"""

from __future__ import annotations

import os
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.detect.device import check_session_device, onnx_providers
from hil.detect.errors import DetectorFileError
from hil.detect.layouts import DEFAULT_COORDINATES, LAYOUTS, check_output_shape, decode_detections
from hil.detect.letterbox import Fit, fit_frame
from hil.detect.onnx_session import (
    FLOAT_TYPES,
    Normaliser,
    first_line,
    open_session,
    shape_text,
    type_text,
)
from hil.detect.onnx_sidecar import DetectorSidecar, read_detector_sidecar
from hil.detect.protocol import Detection, check_frame
from hil.detect.refine import Refiner, load_refiner
from hil.detect.resample import resample

__all__ = ["MAX_INPUT_PIXELS", "MAX_INPUT_SIDE", "OnnxDetector", "load_onnx_detector"]

#: The widest or tallest network input, pixels (the sidecar's own cap on its sizes).
MAX_INPUT_SIDE = 16384
#: The most pixels of a network input: 4096 x 4096, 192 MiB a float32 frame, 16
#: times a 1280 x 720 camera frame (the memory a frame may take, and its time).
MAX_INPUT_PIXELS = 4096 * 4096


class OnnxDetector:
    """An ONNX graph as a `hil.detect.Detector`; build it with `load_onnx_detector`.

    Attributes:
        name: The spec it was loaded from (the path as given): what results and
            recordings name, and what replay loads again.
        sidecar: The sidecar's settings.
        input_size: ``(width, height)`` of the network input.
        classes: The class count C of its output (None for the ``plain`` layout).
        device: ``cpu`` or ``cuda``: where onnxruntime runs it.
        device_note: Why that device (provider, or what was missing).
        providers: The session's execution providers, in order.
        refiner: The second stage (the sidecar's ``[refine]``), or None.
    """

    def __init__(
        self,
        session: Any,
        name: str,
        sidecar: DetectorSidecar,
        input_size: tuple[int, int],
        classes: int | None,
        device: str,
        device_note: str,
    ) -> None:
        self._session = session
        self.name = name
        self.sidecar = sidecar
        self.input_size = input_size
        self.classes = classes
        self.device = device
        self.device_note = device_note
        self.providers: list[str] = list(session.get_providers())
        self.refiner: Refiner | None = None
        inp = session.get_inputs()[0]
        self._input_name: str = inp.name
        out = sidecar.output
        self._output_name: str = out.name or session.get_outputs()[0].name
        self._coordinates = out.coordinates or DEFAULT_COORDINATES[out.layout]
        self._normalise = Normaliser(sidecar.input, FLOAT_TYPES[inp.type])
        self._fits: dict[tuple[int, int], Fit] = {}

    def fit(self, width: int, height: int) -> Fit:
        """How a frame of this size is fitted to the input (cached per size)."""
        key = (width, height)
        found = self._fits.get(key)
        if found is None:
            iw, ih = self.input_size
            found = self._fits[key] = fit_frame(self.sidecar.input.resize, width, height, iw, ih)
        return found

    def prepare(self, frame: NDArray[np.uint8]) -> tuple[NDArray[Any], Fit]:
        """The network's input tensor for a BGR frame, and the fit used.

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            ``(tensor, fit)``: the tensor is ``[1, 3, H_in, W_in]`` (or NHWC).
        """
        img: NDArray[Any] = check_frame(frame, "OnnxDetector.detect")
        h, w = img.shape[:2]
        fit = self.fit(w, h)
        settings = self.sidecar.input
        img = resample(img, fit.scaled_w, fit.scaled_h, settings.interpolation)
        if fit.left or fit.top or fit.right or fit.bottom:
            pad = (settings.pad,) * 3
            img = cv2.copyMakeBorder(
                img, fit.top, fit.bottom, fit.left, fit.right, cv2.BORDER_CONSTANT, value=pad
            )
        return self._normalise(img[None]), fit

    def run(self, tensor: NDArray[Any]) -> NDArray[Any]:
        """The raw output the sidecar names, for a prepared input tensor."""
        out: NDArray[Any] = self._session.run([self._output_name], {self._input_name: tensor})[0]
        return out

    def first_stage(self, frame: NDArray[np.uint8]) -> list[Detection]:
        """The network's own helipad boxes after NMS, best first (no second stage).

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            The boxes in frame pixels (possibly none).

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        tensor, fit = self.prepare(frame)
        out = self.sidecar.output
        return decode_detections(
            out.layout,
            self.run(tensor),
            fit,
            class_index=out.class_index,
            score_threshold=out.score_threshold,
            iou_threshold=out.iou_threshold,
            coordinates=self._coordinates,
        )

    def detect_all(self, frame: NDArray[np.uint8]) -> list[Detection]:
        """Every helipad box in a frame, best first: the first stage's, or refined.

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            The boxes in frame pixels (possibly none).

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        found = self.first_stage(frame)
        if self.refiner is None:
            return found
        # first_stage() has checked the frame.
        return self.refiner.refine(frame, found, self.sidecar.output.iou_threshold)

    def detect(self, frame: NDArray[np.uint8]) -> Detection:
        """The best helipad box (the highest score, which NMS always keeps).

        Args:
            frame: (H, W, 3) BGR uint8 image.

        Returns:
            The detection, or `Detection.not_found`.

        Raises:
            FrameError: The frame is not an (H, W, 3) uint8 array.
        """
        found = self.detect_all(frame)
        return found[0] if found else Detection.not_found()


def _input_size(source: str, sidecar: DetectorSidecar, session: Any) -> tuple[int, int]:
    """Check the graph's input against the sidecar; return ``(width, height)``."""
    inputs = session.get_inputs()
    if len(inputs) != 1:
        found = ", ".join(f"{i.name} {shape_text(i.shape)}" for i in inputs) or "none"
        raise DetectorFileError(
            source, "inputs", "one image input", None, found_text=f"{len(inputs)}: {found}"
        )
    inp = inputs[0]
    settings = sidecar.input
    nchw = settings.layout == "nchw"
    want = "[1, 3, H, W]" if nchw else "[1, H, W, 3]"
    where = f"input {inp.name}"
    found = f"{type_text(inp)} {shape_text(inp.shape)}"
    expected = f"a float image {want} ([input] layout {settings.layout!r})"
    shape = list(inp.shape or [])
    if inp.type not in FLOAT_TYPES or len(shape) != 4:
        raise DetectorFileError(source, where, expected, None, found_text=found)
    batch, *rest = shape
    channels, height, width = (rest[0], rest[1], rest[2]) if nchw else (rest[2], rest[0], rest[1])
    if (isinstance(batch, int) and batch != 1) or (isinstance(channels, int) and channels != 3):
        raise DetectorFileError(source, where, expected, None, found_text=found)
    size: list[int] = []
    for key, graph, given in (
        ("width", width, settings.width),
        ("height", height, settings.height),
    ):
        static = graph if isinstance(graph, int) and graph > 0 else None
        if given is not None and static is not None and given != static:
            raise DetectorFileError(
                sidecar.source,
                f"[input] {key}",
                f"{static}, the graph's {where} {shape_text(inp.shape)}",
                given,
            )
        if given is None and static is None:
            raise DetectorFileError(
                sidecar.source,
                f"[input] {key}",
                f"the network's input {key} (the graph's {where} {shape_text(inp.shape)} "
                "leaves it open)",
                None,
                found_text="none",
            )
        size.append(given if given is not None else int(static or 0))
    _check_input_size(source, where, found, size[0], size[1])
    return size[0], size[1]


def _check_input_size(source: str, where: str, found: str, width: int, height: int) -> None:
    """Refuse an input past `MAX_INPUT_SIDE` or `MAX_INPUT_PIXELS` before any frame.

    A graph may declare any size; a 100 000 x 100 000 input was a 27.9 GiB array
    (a traceback), a 16 384 x 16 384 one 3 GiB a frame and no frame in minutes.
    """
    if max(width, height) <= MAX_INPUT_SIDE and width * height <= MAX_INPUT_PIXELS:
        return
    mib = 3 * width * height * 4 / 2**20
    raise DetectorFileError(
        source,
        where,
        f"an input of at most {MAX_INPUT_SIDE} pixels a side and {MAX_INPUT_PIXELS} pixels "
        f"({3 * MAX_INPUT_PIXELS * 4 // 2**20} MiB a float frame)",
        None,
        found_text=f"{found}: {width} x {height}, {mib:.0f} MiB a frame",
    )


def _check_output(source: str, sidecar: DetectorSidecar, session: Any) -> Any:
    """The graph output the sidecar reads, checked as declared."""
    outputs = {o.name: o for o in session.get_outputs()}
    out = sidecar.output
    name = out.name if out.name is not None else next(iter(outputs))
    if name not in outputs:
        raise DetectorFileError(
            sidecar.source,
            "[output] name",
            "one of the graph's outputs " + ", ".join(repr(n) for n in outputs),
            name,
        )
    arg = outputs[name]
    layout = f"the {out.layout} layout {LAYOUTS[out.layout]}"
    found = f"{type_text(arg)} {shape_text(arg.shape)}"
    if arg.type not in FLOAT_TYPES:
        raise DetectorFileError(
            source, f"output {name}", f"a float {layout}", None, found_text=found
        )
    problem, _ = check_output_shape(out.layout, list(arg.shape or []))
    if arg.shape is not None and problem is not None:
        raise DetectorFileError(
            source, f"output {name}", layout, None, found_text=f"{found} ({problem})"
        )
    return arg


def load_onnx_detector(path: str, device: str = "cpu") -> OnnxDetector:
    """Open an ONNX detector and its sidecar, checking that they fit.

    Args:
        path: The ``.onnx`` file; its sidecar is ``<path>.toml``.
        device: ``cpu``, ``cuda`` or ``auto`` (`hil.detect.device.onnx_providers`).

    Returns:
        The detector, named ``path`` as given.

    Raises:
        DetectorFileError: The file is missing or not ONNX, the sidecar is missing
            or invalid, or the graph does not fit it.
        DetectorDeviceError: ``cuda`` asked for where it is not present.
    """
    source = os.fspath(path)
    if not os.path.isfile(source):
        found = "no such file" if not os.path.exists(source) else "not a file"
        raise DetectorFileError(source, "", "an ONNX file", None, found_text=found)
    sidecar = read_detector_sidecar(source)
    providers, picked, note = onnx_providers(device)
    session = open_session(source, providers)
    picked, note = check_session_device(device, picked, note, session.get_providers())
    width, height = _input_size(source, sidecar, session)
    arg = _check_output(source, sidecar, session)
    detector = OnnxDetector(session, source, sidecar, (width, height), None, picked, note)
    # One run on a blank frame: the output's real shape, and the class count.
    tensor, _ = detector.prepare(np.full((height, width, 3), sidecar.input.pad, np.uint8))
    try:
        value = np.asarray(detector.run(tensor))
    except Exception as exc:  # a graph that loads but does not run
        raise DetectorFileError(
            source, "", "a graph that runs on its input", None, found_text=first_line(exc)
        ) from None
    out = sidecar.output
    problem, classes = check_output_shape(out.layout, value.shape)
    if problem is not None:
        raise DetectorFileError(
            source,
            f"output {arg.name}",
            f"the {out.layout} layout {LAYOUTS[out.layout]}",
            None,
            found_text=f"{value.dtype} {list(value.shape)} when run ({problem})",
        )
    if classes is not None and out.class_index >= classes:
        raise DetectorFileError(
            sidecar.source,
            "[output] class_index",
            f"a class of the output: 0..{classes - 1} ({classes} in output {arg.name} "
            f"{list(value.shape)})",
            out.class_index,
        )
    detector.classes = classes
    if sidecar.refine is not None:
        detector.refiner = load_refiner(sidecar, providers)
    return detector
