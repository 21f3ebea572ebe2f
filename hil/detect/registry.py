"""Detectors by name: the ``--detector`` of the commands and the ``detector`` of suites.

A spec is resolved in this order, the first that matches wins:

1. a built-in (or registered) name: ``fused``, the default everywhere
   (`hil.defaults`): the CNN proposes, the colour mask gives the edge
   (`hil.detect.fused`); ``hsv``, the colour-threshold detector (`hil.detect.hsv`);
   ``cnn``, hil's own learned detector, trained on the simulator's renders and
   shipped in fixtures/detector/ (`hil.detect.cnn`); `register_detector` adds more
   in one process;
2. an entry-point name: an installed distribution's ``hil.detectors`` entry point
   (`hil.plugins`; ``hil plugins`` lists them);
3. ``pkg.mod:factory``, an import path (dotted identifiers around one colon);
4. ``PATH.onnx``: anyone's detector with its sidecar (`hil.detect.onnx_detector`).
   A file whose name would read as an import path is written ``./a:b.onnx``.

A plugin's factory is called with the device, as a built-in's (`Factory`), and must
return an object with a ``detect`` method; it is reported and recorded under the
spec that loaded it (`detector_name`), so that a recording made with it replays with
it. Specs are strings so that worker processes and the Jetson runner rebuild the
detector themselves (an inference session does not pickle, and a plugin's import
travels in its spec), and so that a recording can name the detector it ran and
replay load it again. ``device`` (``cpu``, ``cuda``, ``auto``) picks an ONNX
detector's execution provider (``fused``: its CNN's); the HSV detector always runs in
OpenCV on the CPU.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

from hil.defaults import DEFAULT_DETECTOR
from hil.detect.cnn import CNN_NAME, load_cnn
from hil.detect.device import DEVICES
from hil.detect.errors import DetectorDeviceError, DetectorSpecError
from hil.detect.fused import FUSED_NAME, load_fused
from hil.detect.hsv import HsvDetector
from hil.detect.protocol import Detection, Detector
from hil.plugins import DETECTORS, PluginError, call_factory, entry_point_names, resolve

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

_FACTORIES: dict[str, Factory] = {
    "hsv": lambda device: HsvDetector(),
    CNN_NAME: load_cnn,
    FUSED_NAME: load_fused,
}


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


def detector_names(*, installed: bool = True) -> list[str]:
    """The detector names, sorted (not the reserved, unshipped ones).

    Args:
        installed: Include the names of installed ``hil.detectors`` entry points
            (False: only the built-in and registered ones).
    """
    names = set(_FACTORIES)
    if installed:
        names.update(entry_point_names(DETECTORS))
    return sorted(names)


def _is_path(text: str) -> bool:
    """Whether a spec names a file rather than a registered detector."""
    return text.endswith(".onnx") or os.sep in text or "/" in text


def _choices() -> str:
    shipped = ", ".join(repr(n) for n in detector_names())
    reserved = ", ".join(f"{n!r} (not shipped yet)" for n in sorted(NOT_SHIPPED))
    listed = f"one of {shipped}" + (f", {reserved}" if reserved else "")
    return listed + ", a plugin MODULE:FACTORY or a PATH.onnx"


class _PluginDetector:
    """A plugin's detector, reported under the spec that loaded it.

    Everything but ``name`` is the plugin's own (``detect``, and ``providers``,
    ``device``, ``device_note`` where it has them).
    """

    __slots__ = ("detector", "name")

    def __init__(self, detector: Any, name: str) -> None:
        self.detector = detector
        self.name = name

    def detect(self, frame: Any) -> Detection:
        """The plugin's detection."""
        detection: Detection = self.detector.detect(frame)
        return detection

    def __getattr__(self, attr: str) -> Any:
        if attr in self.__slots__:  # not set yet (a copy being made): not the plugin's
            raise AttributeError(attr)
        return getattr(self.detector, attr)


def _plugin_detector(spec: str, factory: Callable[..., object], device: str) -> Detector:
    detector = call_factory(spec, factory, device)
    if not callable(getattr(detector, "detect", None)):
        found = type(detector).__name__
        raise PluginError(spec, f"the factory returned a {found}, not a detector (no detect())")
    return _PluginDetector(detector, spec)


def load_detector(spec: str, device: str = "cpu") -> Detector:
    """Build the detector a spec names.

    Args:
        spec: A registered name, an entry-point name, ``pkg.mod:factory`` or the
            path of an ``.onnx`` file (the module docstring's order).
        device: ``cpu``, ``cuda`` or ``auto``.

    Returns:
        A fresh detector.

    Raises:
        DetectorSpecError: An unknown name, or a reserved one not shipped yet.
        PluginError: A plugin that does not load, or whose factory fails.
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
    plugin = resolve(DETECTORS, spec)
    if plugin is not None:
        return _plugin_detector(spec, plugin, device)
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
        PluginError: See `load_detector`.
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
