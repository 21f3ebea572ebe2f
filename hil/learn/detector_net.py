"""hil's learned helipad detector: a small single-class CNN, its loss and its decode.

DroNet-sized (about 0.3 million weights, 0.1 GMAC a frame at the 320x192 input of
`hil.learn.detector_data.INPUT_SIZE`). A 4x4 patch stem and 3x3 convolutions
(batch-norm, ReLU) take the image to strides 4, 8, 16 and 32; the stride-16 and stride-32 maps are
upsampled onto the stride-8 map, a global average of the stride-32 map is added as
context (a big red square seen from 0.6 m is only red to a cell in its middle: the
whole image says it is the helipad), and a head predicts per stride-8 cell:

* a centre logit: the cell holds the target's centre (CenterNet's heatmap);
* the centre's offset from the cell's corner, -1 to 2 cells (``3 sigmoid - 1``), so a
  neighbour of the centre cell can place the centre too (YOLOv5's widened offset);
* the box's log width and log height in cells.

`decode` turns the head's maps into rows ``cx, cy, w, h, objectness, p_helipad`` in
input pixels, the YOLOv5 layout `hil.detect.layouts` reads (``p_helipad`` is 1: one
class), so the exported graph (`export_onnx`) runs in the ONNX detector slot with
nothing of its own. `loss` is CenterNet's penalty-reduced focal loss on a Gaussian
heatmap, with the box learnt at the centre cell and its eight neighbours (weighted
by the heatmap) by L1 on offset and log size and by GIoU: a peak one cell off still
gives the right box, and GIoU weighs a pixel of error on a five-pixel target as
the IoU-0.5 hit rule (`hil.detect.scoring`) does, where L1 in cells weighs it as
on a big one.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor, nn
from torch.nn import functional as F  # noqa: N812 (torch's own convention)

__all__ = [
    "STRIDE",
    "HelipadNet",
    "decode",
    "export_onnx",
    "export_with_decode",
    "giou",
    "loss",
    "targets",
]

#: Input pixels per cell of the head.
STRIDE = 8
#: Log-size outputs are clamped here before exp (a box of 1/50 of a cell to 400 cells).
_LOG_SIZE_RANGE = (-4.0, 6.0)
#: The centre offset spans cells -1 to 2 from a cell's corner: the cell and its neighbours.
_OFFSET_LO, _OFFSET_SPAN = -1.0, 3.0
#: Weight of the GIoU term in the loss (YOLOX weighs its IoU loss 5, with L1 beside it).
_GIOU_WEIGHT = 2.0


def _conv(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False),
        nn.BatchNorm2d(c_out),
        nn.ReLU(inplace=True),
    )


class HelipadNet(nn.Module):
    """The detector network: a BGR image scaled to 0-1 in, the head's maps out.

    Args:
        widths: Channels at strides 4 (the patch stem), 8, 16 and 32.
        head: Channels of the head.
    """

    def __init__(
        self, widths: tuple[int, int, int, int] = (24, 48, 64, 96), head: int = 48
    ) -> None:
        super().__init__()
        w4, w8, w16, w32 = widths
        self.widths = widths
        # A 4x4 patch stem: every input pixel reaches a feature (a 4-pixel target at
        # 30 m is one patch), at a tenth of the cost of two strided 3x3 layers.
        self.stem = nn.Sequential(
            nn.Conv2d(3, w4, 4, 4, 0, bias=False), nn.BatchNorm2d(w4), nn.ReLU(inplace=True)
        )
        self.s8 = nn.Sequential(_conv(w4, w8, 2), _conv(w8, w8))
        self.s16 = nn.Sequential(_conv(w8, w16, 2), _conv(w16, w16))
        self.s32 = nn.Sequential(_conv(w16, w32, 2), _conv(w32, w32))
        self.merge = nn.Sequential(
            nn.Conv2d(w8 + w16 + w32, head, 1, bias=False), nn.BatchNorm2d(head), nn.ReLU(True)
        )
        self.context = nn.Linear(w32, head)
        self.refine = _conv(head, head)
        self.out = nn.Conv2d(head, 5, 1)
        # Start the centre logit at a prior of 1 in 1000 cells (RetinaNet's init).
        bias = self.out.bias
        assert bias is not None  # nn.Conv2d has one unless told not to
        with torch.no_grad():
            bias.zero_()
            bias[0] = -math.log(999.0)

    def forward(self, x: Tensor) -> Tensor:
        """``[B, 3, H, W]`` image (0-1, BGR) to ``[B, 5, H/8, W/8]`` head maps."""
        f8 = self.s8(self.stem(x))
        f16 = self.s16(f8)
        f32 = self.s32(f16)
        size = f8.shape[-2:]
        up16 = F.interpolate(f16, size=size, mode="nearest")
        up32 = F.interpolate(f32, size=size, mode="nearest")
        merged = self.merge(torch.cat([f8, up16, up32], 1))
        ctx = self.context(f32.mean(dim=(2, 3)))[:, :, None, None]
        out: Tensor = self.out(self.refine(merged + ctx))
        return out


def _offset(logit: Tensor) -> Tensor:
    """A centre offset in cells from its logit: -1 to 2."""
    return _OFFSET_LO + _OFFSET_SPAN * torch.sigmoid(logit)


def decode(maps: Tensor) -> Tensor:
    """Head maps to YOLOv5 rows ``[B, cells, 6]``: cx, cy, w, h (input px), obj, 1."""
    b, _, gh, gw = maps.shape
    ys = torch.arange(gh, dtype=maps.dtype).view(1, gh, 1).expand(1, gh, gw)
    xs = torch.arange(gw, dtype=maps.dtype).view(1, 1, gw).expand(1, gh, gw)
    obj = torch.sigmoid(maps[:, 0])
    cx = (xs + _offset(maps[:, 1])) * STRIDE
    cy = (ys + _offset(maps[:, 2])) * STRIDE
    lo, hi = _LOG_SIZE_RANGE
    w = torch.exp(maps[:, 3].clamp(lo, hi)) * STRIDE
    h = torch.exp(maps[:, 4].clamp(lo, hi)) * STRIDE
    rows = torch.stack([cx, cy, w, h, obj, torch.ones_like(obj)], dim=-1)
    return rows.reshape(b, gh * gw, 6)


def targets(boxes: list[tuple[float, float, float, float] | None], grid: tuple[int, int]) -> Tensor:
    """Training targets ``[B, 6, gh, gw]``: heatmap, box weight, offset x/y, log w/h.

    The heatmap is a Gaussian around the centre cell whose spread grows with the
    box (CenterNet's, simplified to one sigma of a sixth of the box in cells, at
    least half a cell), 1 at the centre cell. The box is learnt at the centre cell
    and its eight neighbours, weighted by the heatmap there (1 at the centre), each
    with the offset of the true centre from its own corner (-1 to 2 cells). A frame
    without a target has all-zero targets.
    """
    gh, gw = grid
    out = torch.zeros(len(boxes), 6, gh, gw)
    ys = torch.arange(gh, dtype=torch.float32).view(gh, 1) + 0.5
    xs = torch.arange(gw, dtype=torch.float32).view(1, gw) + 0.5
    for i, box in enumerate(boxes):
        if box is None:
            continue
        x0, y0, x1, y1 = (v / STRIDE for v in box)
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        bw, bh = max(x1 - x0, 1e-3), max(y1 - y0, 1e-3)
        j = min(gw - 1, max(0, int(cx)))
        k = min(gh - 1, max(0, int(cy)))
        sx, sy = max(0.5, bw / 6.0), max(0.5, bh / 6.0)
        gauss = torch.exp(
            -((xs - (j + 0.5)) ** 2) / (2 * sx * sx) - (ys - (k + 0.5)) ** 2 / (2 * sy * sy)
        )
        out[i, 0] = gauss
        out[i, 0, k, j] = 1.0
        for kk in range(max(0, k - 1), min(gh, k + 2)):
            for jj in range(max(0, j - 1), min(gw, j + 2)):
                out[i, 1, kk, jj] = out[i, 0, kk, jj]
                out[i, 2, kk, jj] = min(max(cx - jj, -1.0), 2.0)
                out[i, 3, kk, jj] = min(max(cy - kk, -1.0), 2.0)
                out[i, 4, kk, jj] = math.log(bw)
                out[i, 5, kk, jj] = math.log(bh)
    return out


def giou(pred: Tensor, true: Tensor) -> Tensor:
    """Generalised IoU of ``[..., 4]`` boxes ``cx, cy, w, h`` (one cell's frame)."""
    p0, p1 = pred[..., :2] - pred[..., 2:] / 2, pred[..., :2] + pred[..., 2:] / 2
    t0, t1 = true[..., :2] - true[..., 2:] / 2, true[..., :2] + true[..., 2:] / 2
    inter = (torch.minimum(p1, t1) - torch.maximum(p0, t0)).clamp(min=0).prod(-1)
    union = pred[..., 2:].prod(-1) + true[..., 2:].prod(-1) - inter
    hull = (torch.maximum(p1, t1) - torch.minimum(p0, t0)).prod(-1)
    return inter / union - (hull - union) / hull


def loss(maps: Tensor, target: Tensor) -> tuple[Tensor, dict[str, float]]:
    """CenterNet's focal loss on the heatmap; L1 and GIoU on the box where it is learnt.

    Returns:
        The loss, and its parts as floats (for the training curve).
    """
    heat, weight = target[:, 0], target[:, 1]
    logit = maps[:, 0]
    p = torch.sigmoid(logit).clamp(1e-4, 1 - 1e-4)
    pos = (heat >= 1.0).float()
    neg_weight = (1 - heat) ** 4
    pos_loss = -(torch.log(p) * (1 - p) ** 2 * pos).sum()
    neg_loss = -(torch.log(1 - p) * p**2 * neg_weight * (1 - pos)).sum()
    n_pos = pos.sum().clamp(min=1.0)
    focal = (pos_loss + neg_loss) / n_pos
    total_weight = weight.sum().clamp(min=1e-6)
    offset = _offset(maps[:, 1:3])
    off_l1 = ((offset - target[:, 2:4]).abs() * weight[:, None]).sum() / total_weight
    size_l1 = ((maps[:, 3:5] - target[:, 4:6]).abs() * weight[:, None]).sum() / total_weight
    # GIoU only where the box is learnt (the rest would divide 0 by 0 on empty boxes).
    where = weight > 0
    lo, hi = _LOG_SIZE_RANGE
    pred = torch.stack(
        [
            offset[:, 0],
            offset[:, 1],
            maps[:, 3].clamp(lo, hi).exp(),
            maps[:, 4].clamp(lo, hi).exp(),
        ],
        dim=-1,
    )[where]
    true = torch.stack(
        [target[:, 2], target[:, 3], target[:, 4].exp(), target[:, 5].exp()], dim=-1
    )[where]
    giou_loss = ((1 - giou(pred, true)) * weight[where]).sum() / total_weight
    total = focal + off_l1 + 0.5 * size_l1 + _GIOU_WEIGHT * giou_loss
    parts = {
        "focal": float(focal.detach()),
        "offset": float(off_l1.detach()),
        "size": float(size_l1.detach()),
        "giou": float(giou_loss.detach()),
    }
    return total, parts


class _WithDecode(nn.Module):
    """A network with its decode: what an exported ONNX file holds."""

    def __init__(self, net: nn.Module, decode: Callable[[Tensor], Tensor]) -> None:
        super().__init__()
        self.net = net
        self.decode = decode

    def forward(self, x: Tensor) -> Tensor:
        return self.decode(self.net(x))


def export_with_decode(
    net: nn.Module,
    decode: Callable[[Tensor], Tensor],
    path: str | os.PathLike[str],
    dummy: Tensor,
    names: tuple[str, str],
    *,
    dynamic_batch: bool = False,
) -> None:
    """Write a network and its decode as ONNX (opset 17, constants folded).

    Args:
        net: The trained network (put in eval mode here).
        decode: Its raw outputs to what the graph gives.
        path: The ``.onnx`` file.
        dummy: An input of the graph's shape.
        names: The graph's input and output names.
        dynamic_batch: Leave the first axis of both open (a batch of windows).
    """
    # The wrapper in eval mode: the exporter restores its mode to every child after.
    model = _WithDecode(net, decode).eval()
    kwargs: dict[str, Any] = {
        "input_names": [names[0]],
        "output_names": [names[1]],
        "opset_version": 17,
        "do_constant_folding": True,
    }
    if dynamic_batch:
        kwargs["dynamic_axes"] = {names[0]: {0: "k"}, names[1]: {0: "k"}}
    try:
        torch.onnx.export(model, (dummy,), str(path), dynamo=False, **kwargs)
    except TypeError:  # a torch without the dynamo switch
        torch.onnx.export(model, (dummy,), str(path), **kwargs)
    net.eval()


def export_onnx(net: HelipadNet, path: str | os.PathLike[str], size: tuple[int, int]) -> None:
    """Write the network and its decode as ONNX: ``images [1, 3, H, W]`` → ``output0``.

    Args:
        net: The trained network (put in eval mode here).
        path: The ``.onnx`` file.
        size: Input ``(width, height)``.
    """
    w, h = size
    export_with_decode(net, decode, path, torch.zeros(1, 3, h, w), ("images", "output0"))
