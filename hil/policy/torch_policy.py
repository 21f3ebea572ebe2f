"""A float MLP policy run by torch on a chosen device (the Jetson runner's GPU path).

`hil.policy.network.MlpPolicy` (numpy) is the reference and the default: for one
observation a 3 → 128 → 128 → 12 MLP is a few microseconds on a CPU, less than a
CUDA launch. This wrapper exists so that the runner can put a network on the device
it picked (``cuda`` on a Jetson with its GPU, else ``cpu``); the greedy branches
equal the numpy policy's up to float rounding on near-ties.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hil.core.command import Action
from hil.policy.network import BRANCH_SIZES, MlpParams

__all__ = ["TorchMlpPolicy", "pick_device"]


def pick_device(requested: str = "auto") -> tuple[str, str]:
    """The torch device for a network, and why.

    Args:
        requested: ``auto`` (``cuda`` when torch sees a GPU, else ``cpu``), ``cpu``
            or ``cuda``.

    Returns:
        ``(device, note)``; the note names torch's version and the GPU, or the reason
        for the CPU.
    """
    try:
        import torch
    except ImportError:
        return "cpu", "torch not installed"
    has_cuda = bool(torch.cuda.is_available())
    if requested == "cpu":
        return "cpu", f"torch {torch.__version__}, cpu requested"
    if has_cuda:
        return "cuda", f"torch {torch.__version__}, {torch.cuda.get_device_name(0)}"
    return "cpu", f"torch {torch.__version__}, no CUDA device"


class TorchMlpPolicy:
    """Greedy branches of an MLP evaluated by torch on ``device``.

    Args:
        params: The weights.
        device: A torch device string (``cpu``, ``cuda``).
        label: Name reported in summaries.
    """

    def __init__(self, params: MlpParams, device: str = "cpu", label: str = "mlp") -> None:
        import torch

        self._torch: Any = torch
        self.device = torch.device(device)
        self.params = params
        self.label = label
        layers: list[Any] = []
        for i, (w, b) in enumerate(zip(params.weights, params.biases, strict=True)):
            linear = torch.nn.Linear(w.shape[0], w.shape[1])
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(w.T.copy()))
                linear.bias.copy_(torch.from_numpy(b.copy()))
            layers.append(linear)
            if i < len(params.weights) - 1:
                layers.append(torch.nn.SiLU())
        self._net = torch.nn.Sequential(*layers).to(self.device).eval()

    @property
    def name(self) -> str:
        """Name reported in summaries."""
        return self.label

    @property
    def observation_kind(self) -> str:
        """``paper`` or ``extended``."""
        return self.params.observation

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation."""
        torch = self._torch
        with torch.inference_mode():
            x = torch.tensor([list(observation)], dtype=torch.float32, device=self.device)
            logits = self._net(x).reshape(len(BRANCH_SIZES), 3)
            choice = logits.argmax(dim=1).cpu().tolist()
        return Action(*(int(c) for c in choice))
