"""The second stage of hil's CNN detector: a look at the full-resolution window.

`RefineNet` takes a ``size x size`` window (`hil.detect.crop`) round a first-stage
candidate, BGR scaled to 0-1, and answers two things: whether the target is there
(`hil.learn.refine_data.is_positive`'s rule: a logit), and where its box is, in the
window's unit square: centre ``0.5 + dx``, ``0.5 + dy`` and log width and height.
Four stride-2 stages of 3x3 convolutions (batch-norm, ReLU) take a 64-pixel window
to 4x4 cells; the cells, flattened (where the target is is what they say), feed a
small fully connected layer. About 7 MMAC a window: three windows a frame cost less
than the first stage.

The exported graph (`export_refiner`) applies the sigmoid and the box decode: input
``windows [K, 3, S, S]``, output ``refined [K, 5]`` rows ``score, cx, cy, w, h``
(score 0-1, the box in the window's unit square), what `hil.detect.refine` reads.
`refine_loss` is binary cross-entropy on the logit, and, on positive windows, L1 on
the centre and the log size and GIoU on the box (as the first stage's).
"""

from __future__ import annotations

import math
import os

import torch
from torch import Tensor, nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

from hil.learn.detector_net import export_with_decode, giou

__all__ = ["RefineNet", "decode_refined", "export_refiner", "refine_loss"]

#: Log-size outputs are clamped here before exp (1/150 of the window to 7 windows).
_LOG_SIZE_RANGE = (-5.0, 2.0)
#: The GIoU term's weight (the first stage's).
_GIOU_WEIGHT = 2.0


def _stage(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, 2, 1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
        nn.Conv2d(c_out, c_out, 3, 1, 1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class RefineNet(nn.Module):
    """Window in, ``[K, 5]`` raw out: logit, dx, dy, log w, log h.

    Args:
        size: The window's side, pixels (a multiple of 16).
        widths: Channels of the four stride-2 stages.
        hidden: Width of the fully connected layer.
    """

    def __init__(
        self,
        size: int = 64,
        widths: tuple[int, int, int, int] = (16, 32, 48, 64),
        hidden: int = 96,
    ) -> None:
        super().__init__()
        if size % 16:
            raise ValueError(f"size={size}: expected a multiple of 16")
        self.size = size
        c1, c2, c3, c4 = widths
        # The first stage strides at once: at 64 pixels a full-width layer would
        # cost more than the rest together.
        self.stem = nn.Sequential(
            nn.Conv2d(3, c1, 3, 2, 1, bias=False), nn.BatchNorm2d(c1), nn.ReLU(inplace=True)
        )
        self.body = nn.Sequential(_stage(c1, c2), _stage(c2, c3), _stage(c3, c4))
        cells = (size // 16) ** 2
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(c4 * cells, hidden), nn.ReLU(True))
        self.out = nn.Linear(hidden, 5)
        bias = self.out.bias
        with torch.no_grad():
            bias.zero_()
            # A box of 1/2.5 of the window (the cut's own context) to start from.
            bias[3] = bias[4] = math.log(0.4)

    def forward(self, x: Tensor) -> Tensor:
        """``[K, 3, S, S]`` window (0-1, BGR) to ``[K, 5]`` raw outputs."""
        out: Tensor = self.out(self.fc(self.body(self.stem(x))))
        return out


def _box(raw: Tensor) -> Tensor:
    """Raw outputs to ``[K, 4]`` ``cx, cy, w, h`` in the window's unit square."""
    lo, hi = _LOG_SIZE_RANGE
    return torch.cat([0.5 + raw[:, 1:3], raw[:, 3:5].clamp(lo, hi).exp()], dim=1)


def refine_loss(raw: Tensor, labels: Tensor, boxes: Tensor) -> tuple[Tensor, dict[str, float]]:
    """Cross-entropy on the score; L1 and GIoU on positive windows' boxes.

    Args:
        raw: `RefineNet`'s ``[K, 5]``.
        labels: ``[K]`` 1 positive, 0 not.
        boxes: ``[K, 4]`` the true ``x1, y1, x2, y2`` in the window's unit square.

    Returns:
        The loss, and its parts as floats.
    """
    bce = F.binary_cross_entropy_with_logits(raw[:, 0], labels)
    pos = labels > 0.5
    if not bool(pos.any()):
        zero = raw.sum() * 0.0
        return bce + zero, {"bce": float(bce.detach()), "l1": 0.0, "giou": 0.0}
    true = boxes[pos]
    t_c = 0.5 * (true[:, :2] + true[:, 2:])
    t_wh = (true[:, 2:] - true[:, :2]).clamp(min=1e-4)
    r = raw[pos]
    l1 = (r[:, 1:3] + 0.5 - t_c).abs().sum(1).mean() + 0.5 * (r[:, 3:5] - t_wh.log()).abs().sum(
        1
    ).mean()
    g = (1 - giou(_box(r), torch.cat([t_c, t_wh], 1))).mean()
    total = bce + l1 + _GIOU_WEIGHT * g
    return total, {"bce": float(bce.detach()), "l1": float(l1.detach()), "giou": float(g.detach())}


def decode_refined(raw: Tensor) -> Tensor:
    """Raw outputs to the exported rows ``score, cx, cy, w, h`` (the unit square)."""
    return torch.cat([torch.sigmoid(raw[:, 0:1]), _box(raw)], dim=1)


def export_refiner(net: RefineNet, path: str | os.PathLike[str]) -> None:
    """Write the network and its decode as ONNX: ``windows [K, 3, S, S]`` → ``refined``."""
    dummy = torch.zeros(1, 3, net.size, net.size)
    export_with_decode(net, decode_refined, path, dummy, ("windows", "refined"), dynamic_batch=True)
