"""``--detector cnn``: hil's own learned detector, shipped in fixtures/detector/.

A small CNN (`hil.learn.detector_net.HelipadNet`) trained on the simulator's renders
by ``hil train-detector`` (fixtures/detector/README.md says how it was made) and
exported to ONNX with a sidecar in the YOLOv5 output layout, so it runs in the same
slot as anyone's ONNX detector (`hil.detect.onnx_detector`): on the CPU, or on CUDA
with ``--device cuda`` where onnxruntime has the provider. Results and recordings
name it ``cnn``, so replay loads the shipped file again.
"""

from __future__ import annotations

from pathlib import Path

from hil.detect.protocol import Detector

__all__ = ["CNN_NAME", "SHIPPED_CNN", "load_cnn"]

#: The registered name.
CNN_NAME = "cnn"
#: The shipped network (its sidecar is ``cnn.onnx.toml`` beside it).
SHIPPED_CNN = Path(__file__).resolve().parents[2] / "fixtures" / "detector" / "cnn.onnx"


def load_cnn(device: str = "cpu") -> Detector:
    """Load the shipped CNN detector.

    Args:
        device: ``cpu``, ``cuda`` or ``auto``.

    Returns:
        The detector, named ``cnn``.

    Raises:
        DetectorFileError: The shipped file is missing or does not fit its sidecar.
        DetectorDeviceError: ``cuda`` where onnxruntime has no CUDA provider.
    """
    from hil.detect.onnx_detector import load_onnx_detector  # onnxruntime: load on use

    detector = load_onnx_detector(str(SHIPPED_CNN), device)
    detector.name = CNN_NAME
    return detector
