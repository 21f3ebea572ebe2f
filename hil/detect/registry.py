"""Detectors by name: the ``--detector`` of the commands and the ``detector`` of suites.

A spec is a registered name or the path of an ONNX detector:

* ``hsv``: the colour-threshold detector (`hil.detect.hsv`), the default everywhere;
* ``cnn``: hil's own learned detector, trained on the simulator's renders and shipped
  in fixtures/detector/ (`hil.detect.cnn`);
* ``PATH.onnx``: anyone's detector with its sidecar (`hil.detect.onnx_detector`).

`register_detector` adds more. Specs are strings so that worker processes and the
Jetson runner rebuild the detector themselves (an inference session does not
pickle), and so that a recording can name the detector it ran and replay load it
again. ``device`` (``cpu``, ``cuda``, ``auto``) picks an ONNX detector's execution
provider; the HSV detector always runs in OpenCV on the CPU.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from hil.defaults import DEFAULT_DETECTOR
from hil.detect.cnn import CNN_NAME, load_cnn
from hil.detect.device import DEVICES
from hil.detect.errors import DetectorDeviceError, DetectorSpecError
from hil.detect.hsv import HsvDetector
from hil.detect.protocol import Detector

__all__ = [
    "DEFAULT_DETECTOR",
    "NOT_SHIPPED",
    "check_detector",
    "detector_device",
    "detector_name",
    "detector_names",
    "load_detector",
    "register_detector",
]

#: Names kept for detectors hil will ship, and what is missing.
NOT_SHIPPED: dict[str, str] = {}

#: Builds a detector for a device.
Factory = Callable[[str], Detector]

_FACTORIES: dict[str, Factory] = {"hsv": lambda device: HsvDetector(), CNN_NAME: load_cnn}


def register_detector(name: str, factory: Factory) -> None:
    """Make ``name`` loadable by `load_detector`.

    Args:
        name: The detector's name (not a path, not ``.onnx``).
        factory: Builds a fresh detector for a device (``cpu``, ``cuda``, ``auto``).

    Raises:
        DetectorSpecError: The name is empty, looks like a path, or is taken.
    """
    if not name or _is_path(name):
        raise DetectorSpecError("name", name, "a non-empty name that is not a path")
    if name in _FACTORIES:
        raise DetectorSpecError("name", name, "a name not registered yet")
    _FACTORIES[name] = factory
    NOT_SHIPPED.pop(name, None)


def detector_names() -> list[str]:
    """The registered detector names, sorted (not the reserved, unshipped ones)."""
    return sorted(_FACTORIES)


def _is_path(text: str) -> bool:
    """Whether a spec names a file rather than a registered detector."""
    return text.endswith(".onnx") or os.sep in text or "/" in text


def _choices() -> str:
    shipped = ", ".join(repr(n) for n in detector_names())
    reserved = ", ".join(f"{n!r} (not shipped yet)" for n in sorted(NOT_SHIPPED))
    return f"one of {shipped}" + (f", {reserved}" if reserved else "") + " or a PATH.onnx"


def load_detector(spec: str, device: str = "cpu") -> Detector:
    """Build the detector a spec names.

    Args:
        spec: A registered name or the path of an ``.onnx`` file.
        device: ``cpu``, ``cuda`` or ``auto``.

    Returns:
        A fresh detector.

    Raises:
        DetectorSpecError: An unknown name, or a reserved one not shipped yet.
        DetectorDeviceError: A device that is none of ``cpu``, ``cuda``, ``auto``,
            or ``cuda`` where it is not present.
        DetectorFileError: The spec names an ONNX file that is not a usable detector.
    """
    if device not in DEVICES:
        raise DetectorDeviceError("device", device, "one of " + ", ".join(DEVICES))
    factory = _FACTORIES.get(spec)
    if factory is not None:
        return factory(device)
    if spec in NOT_SHIPPED:
        raise DetectorSpecError("detector", spec, f"{_choices()}: {NOT_SHIPPED[spec]}")
    if spec.endswith(".onnx"):
        from hil.detect.onnx_detector import load_onnx_detector

        return load_onnx_detector(spec, device)
    raise DetectorSpecError("detector", spec, _choices())


def check_detector(spec: str, device: str = "auto") -> None:
    """Check that a spec loads and its device can be had, as a launcher does first.

    The detector is built on the CPU (so a launcher holds no GPU session), and for an
    ONNX detector the device is checked against the providers present.

    Args:
        spec: The detector spec.
        device: ``cpu``, ``cuda`` or ``auto``.

    Raises:
        DetectorSpecError: See `load_detector`.
        DetectorDeviceError: See `load_detector`.
        DetectorFileError: See `load_detector`.
    """
    if device not in DEVICES:
        raise DetectorDeviceError("device", device, "one of " + ", ".join(DEVICES))
    detector = load_detector(spec, "cpu")
    # Whatever runs in onnxruntime (a file, or a registered name such as cnn) has an
    # execution-provider list: the device asked for is checked against it.
    if getattr(detector, "providers", None) is not None:
        from hil.detect.device import onnx_providers

        onnx_providers(device)


def detector_name(detector: Detector) -> str:
    """The name a detector is reported under: its ``name``, ``hsv`` for `HsvDetector`."""
    name = getattr(detector, "name", None)
    if isinstance(name, str) and name:
        return name
    return "hsv" if isinstance(detector, HsvDetector) else type(detector).__name__


def detector_device(detector: Detector) -> tuple[str, str]:
    """Where a detector runs, and why: ``(device, note)``."""
    device = getattr(detector, "device", None)
    if isinstance(device, str) and device:
        return device, str(getattr(detector, "device_note", ""))
    return "cpu", "OpenCV on the CPU"
