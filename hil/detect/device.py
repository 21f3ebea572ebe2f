"""Which onnxruntime execution providers a detector runs on, for a ``--device``.

``cpu`` is onnxruntime's CPU provider. ``cuda`` is its CUDA provider, which must be
present (the ``onnxruntime-gpu`` build, with its CUDA libraries): asked for and
absent, it is one `DetectorDeviceError`, never a silent fall-back. ``auto`` takes
CUDA where it is present and the CPU otherwise, and says why in its note. A session
built with the CUDA provider that onnxruntime then could not start (a missing
library) has only the CPU provider left; `check_session_device` catches that.
"""

from __future__ import annotations

from collections.abc import Sequence

from hil.defaults import DEVICES
from hil.detect.errors import DetectorDeviceError

__all__ = [
    "CPU_PROVIDER",
    "CUDA_PROVIDER",
    "DEVICES",
    "available_providers",
    "check_session_device",
    "onnx_providers",
]

CPU_PROVIDER = "CPUExecutionProvider"
CUDA_PROVIDER = "CUDAExecutionProvider"


def available_providers() -> list[str]:
    """The execution providers this onnxruntime build offers."""
    import onnxruntime as ort  # type: ignore[import-untyped]

    return list(ort.get_available_providers())


def onnx_providers(
    requested: str, available: Sequence[str] | None = None
) -> tuple[list[str], str, str]:
    """The providers to open a session with, the device they mean, and why.

    Args:
        requested: ``auto``, ``cpu`` or ``cuda``.
        available: The providers present (default: `available_providers`).

    Returns:
        ``(providers, device, note)``; device is ``cpu`` or ``cuda``.

    Raises:
        DetectorDeviceError: ``cuda`` asked for without the CUDA provider, or a
            device that is none of `DEVICES`.
    """
    if requested not in DEVICES:
        raise DetectorDeviceError("device", requested, "one of " + ", ".join(DEVICES))
    have = list(available_providers() if available is None else available)
    if requested == "cpu":
        return [CPU_PROVIDER], "cpu", "onnxruntime CPUExecutionProvider, cpu requested"
    if CUDA_PROVIDER in have:
        return [CUDA_PROVIDER, CPU_PROVIDER], "cuda", "onnxruntime CUDAExecutionProvider"
    if requested == "cuda":
        raise DetectorDeviceError(
            "device",
            "cuda",
            f"a device onnxruntime can run here: cpu or auto ({CUDA_PROVIDER} is not "
            f"available; this onnxruntime offers {', '.join(have) or 'none'})",
        )
    return [CPU_PROVIDER], "cpu", f"onnxruntime CPUExecutionProvider, no {CUDA_PROVIDER}"


def check_session_device(
    requested: str, device: str, note: str, session_providers: Sequence[str]
) -> tuple[str, str]:
    """The device a session really runs on, given what it was opened with.

    Args:
        requested: The ``--device`` asked for.
        device: The device `onnx_providers` picked.
        note: Its note.
        session_providers: ``InferenceSession.get_providers()``.

    Returns:
        ``(device, note)``.

    Raises:
        DetectorDeviceError: ``cuda`` asked for and the session could not start it.
    """
    if device != "cuda" or CUDA_PROVIDER in session_providers:
        return device, note
    if requested == "cuda":
        raise DetectorDeviceError(
            "device",
            "cuda",
            f"a device onnxruntime can run here: {CUDA_PROVIDER} is listed but did not "
            "start (its CUDA libraries?); use --device cpu or auto",
        )
    return "cpu", f"onnxruntime CPUExecutionProvider, {CUDA_PROVIDER} did not start"
