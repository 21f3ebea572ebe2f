"""The detection model: what the HSV detector would report, without rendering a frame.

The training environment does not render; it knows the exact image box of the red
target (`hil.sim.target_box.render_target_bbox`, clipped to the image) and turns it into
the box the rendered HSV pipeline would report, or a miss. The model is calibrated
against that pipeline by ``tools/calibrate_detection.py`` (the shipped values are in
``hil/learn/detection_model.toml``), and reproduces what the measurement shows:

* **Edges** move inward (the box shrinks) by ``bias_px + bias_px_per_m * h`` plus
  Gaussian noise of std ``sigma_px + sigma_px_per_m * h`` per edge (h: the camera's
  height above the platform, metres). The inward noise of the two opposite
  edges of an axis has correlation ``edge_corr``: the detector's box mostly grows or
  shrinks as a whole, so its centre is steadier than four independent edges make it.
  The edges are then rounded to the detector's ``quantum_px`` grid (whole pixels).
* **Large boxes** (a side over ``coarse_above_px``) are measured by the detector on
  its downscaled image: bias, noise and grid are ``coarse_factor`` times larger.
* **Misses**: a box with a side under ``min_box_px`` is never detected. Any other
  is missed with probability ``1 - (1 - p_h) (1 - p_a) (1 - p_t)``: ``p_h`` from the
  height table (``miss_heights_m``, ``miss_rates``); ``p_a`` from the aspect table
  (``aspect_points``, ``aspect_miss_rates``) over the box's long / short side, for a
  target seen nearly edge-on fails the detector's shape tests; and, for a box that
  the image border clips, ``p_t`` from (``truncated_aspects``,
  ``truncated_miss_rates``), for the visible sliver of a target fails them too.
  Tables are piecewise linear in their first column and clamped at their ends.
* **Image border**: an edge that the image clips stays on the border (the red
  reaches it).

The model draws exactly seven numbers per box from the generator, whatever the box
(one uniform, then six normals), so that the stream stays aligned however many
boxes were visible. Everything is in
pixels of the camera image, u right, v down, origin at the top-left corner
(``docs/conventions.md``).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from hil.core.geometry import BBox
from hil.errors import FieldError

__all__ = [
    "DRAWS_PER_BOX",
    "DetectionModel",
    "DetectionModelError",
    "apply_detection_model",
    "detect_with_draws",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Numbers drawn from the generator per box: one uniform (miss) and six normals.
DRAWS_PER_BOX = 7
#: A true edge this close to the image border (pixels) lies on it: clipped there.
_BORDER_EPS = 1e-6


class DetectionModelError(FieldError):
    """A detection model with an impossible value (``field`` names it)."""

    prefix = "bad detection model"


#: Bounds of the scalar fields: (low, high); every value must be finite.
_SCALAR_BOUNDS: dict[str, tuple[float, float]] = {
    "sigma_px": (0.0, 100.0),
    "sigma_px_per_m": (0.0, 100.0),
    "bias_px": (-50.0, 50.0),
    "bias_px_per_m": (-10.0, 10.0),
    "edge_corr": (0.0, 1.0),
    "quantum_px": (0.0, 16.0),
    "coarse_above_px": (1.0, 1e6),
    "coarse_factor": (1.0, 16.0),
    "min_box_px": (0.0, 1e4),
}
#: Table pairs: (x field, rate field, what x is).
_TABLES = (
    ("miss_heights_m", "miss_rates", "heights in metres"),
    ("aspect_points", "aspect_miss_rates", "aspect ratios >= 1"),
    ("truncated_aspects", "truncated_miss_rates", "aspect ratios >= 1"),
)


@dataclass(frozen=True, slots=True)
class DetectionModel:
    """How the HSV detector's box differs from the true box of the target.

    Attributes:
        sigma_px: Std of each edge's noise at height 0, pixels.
        sigma_px_per_m: Growth of that std per metre of height.
        bias_px: Mean inward shift of each edge at height 0, pixels (positive: the
            box shrinks).
        bias_px_per_m: Change of that shift per metre of height.
        edge_corr: Correlation in [0, 1] of the inward noise of the two opposite
            edges of an axis (1: the box only grows or shrinks, its centre keeps).
        quantum_px: The detector's grid: edges are rounded to multiples of it
            (1: whole pixels; 0: not rounded).
        coarse_above_px: A box with a side longer than this is measured on the
            detector's downscaled image (`hil.detect.HsvParams.fine_max_px`).
        coarse_factor: How much coarser that measurement is: bias, noise and grid
            scale by it (`hil.detect.HsvParams.downscale`; 1 disables it).
        min_box_px: A box with a side shorter than this is never detected.
        miss_heights_m: Heights of the miss-rate table, strictly increasing.
        miss_rates: Miss probability at those heights, in [0, 1].
        aspect_points: Aspect ratios (long / short side) of the miss-rate table of
            elongated boxes, strictly increasing.
        aspect_miss_rates: Miss probability of a box of that aspect.
        truncated_aspects: Aspect ratios (long / short side) of the miss-rate table
            of boxes clipped by the image border, strictly increasing.
        truncated_miss_rates: Extra miss probability of a clipped box there.

    Raises:
        DetectionModelError: A value is not a finite number in its range, or a
            table is empty, of unequal lengths or not strictly increasing.
    """

    sigma_px: float
    sigma_px_per_m: float
    bias_px: float
    bias_px_per_m: float
    edge_corr: float
    quantum_px: float
    coarse_above_px: float
    coarse_factor: float
    min_box_px: float
    miss_heights_m: tuple[float, ...]
    miss_rates: tuple[float, ...]
    aspect_points: tuple[float, ...]
    aspect_miss_rates: tuple[float, ...]
    truncated_aspects: tuple[float, ...]
    truncated_miss_rates: tuple[float, ...]

    def __post_init__(self) -> None:
        for name, (lo, hi) in _SCALAR_BOUNDS.items():
            value = getattr(self, name)
            if not _is_number(value) or not math.isfinite(value) or not lo <= value <= hi:
                raise DetectionModelError(name, value, f"a finite number in [{lo:g}, {hi:g}]")
            object.__setattr__(self, name, float(value))
        for x_name, rate_name, what in _TABLES:
            xs = _table(x_name, getattr(self, x_name), f"a non-empty list of {what}")
            lo = 0.0 if x_name == "miss_heights_m" else 1.0
            if any(x < lo for x in xs) or any(b <= a for a, b in itertools.pairwise(xs)):
                raise DetectionModelError(x_name, xs, f"strictly increasing {what}")
            rates = _table(rate_name, getattr(self, rate_name), "a list of probabilities")
            if len(rates) != len(xs):
                raise DetectionModelError(
                    rate_name, rates, f"{len(xs)} probabilities, one per {x_name} entry"
                )
            if any(not 0.0 <= r <= 1.0 for r in rates):
                raise DetectionModelError(rate_name, rates, "probabilities in [0, 1]")
            object.__setattr__(self, x_name, xs)
            object.__setattr__(self, rate_name, rates)

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the fields, in order (the keys of the TOML file)."""
        return tuple(f.name for f in fields(cls))

    def sigma_at(self, height_m: float) -> float:
        """Std of each edge's noise at a height, pixels (fine measurement)."""
        return self.sigma_px + self.sigma_px_per_m * max(0.0, height_m)

    def bias_at(self, height_m: float) -> float:
        """Mean inward shift of each edge at a height, pixels (fine measurement)."""
        return self.bias_px + self.bias_px_per_m * max(0.0, height_m)

    def miss_rate_at(self, height_m: float) -> float:
        """Miss probability of the height table."""
        return float(np.interp(height_m, self.miss_heights_m, self.miss_rates))

    def aspect_miss_rate_at(self, aspect: float) -> float:
        """Miss probability of the aspect table (long / short side)."""
        return float(np.interp(aspect, self.aspect_points, self.aspect_miss_rates))

    def truncated_miss_rate_at(self, aspect: float) -> float:
        """Extra miss probability of a detectable box clipped by the image border."""
        return float(np.interp(aspect, self.truncated_aspects, self.truncated_miss_rates))


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _table(name: str, value: object, expected: str) -> tuple[float, ...]:
    """A non-empty sequence of finite numbers, as a tuple of floats."""
    if not isinstance(value, tuple | list) or not value:
        raise DetectionModelError(name, value, expected)
    if not all(_is_number(v) and math.isfinite(v) for v in value):
        raise DetectionModelError(name, value, expected)
    return tuple(float(v) for v in value)


def apply_detection_model(
    model: DetectionModel,
    true_bbox: tuple[float, float, float, float] | None,
    height_m: float,
    rng: np.random.Generator,
    width: int,
    height: int,
) -> BBox | None:
    """Apply the model to one true box: the box the detector reports, or a miss.

    This and `detect_with_draws` are the one implementation of the model, used by
    both training environments and by calibration; plain Python floats, a few
    microseconds a box.

    Args:
        model: The detection model.
        true_bbox: The true box ``(xmin, ymin, xmax, ymax)`` clipped to the image
            (`hil.sim.target_box.render_target_bbox`), or None when no target is in
            view.
        height_m: Camera height above the platform, metres.
        rng: Source of the draws (`DRAWS_PER_BOX`, also when ``true_bbox`` is None).
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        A valid box inside the image, or None when the detector would find nothing.

    Raises:
        ValueError: The box does not have four values, or the image size is not
            positive.
    """
    if width < 1 or height < 1:
        raise ValueError(f"image size {width}x{height}, expected positive")
    u = float(rng.random())
    z: list[float] = rng.standard_normal(6).tolist()
    if true_bbox is None:
        return None
    if len(true_bbox) != 4:
        raise ValueError(f"true_bbox has {len(true_bbox)} values, expected 4")
    return detect_with_draws(model, true_bbox, height_m, u, z, width, height)


def detect_with_draws(
    model: DetectionModel,
    true_bbox: tuple[float, ...] | list[float] | None,
    height_m: float,
    u: float,
    z: list[float],
    width: int,
    height: int,
) -> BBox | None:
    """`apply_detection_model` on given draws (the model itself; the caller draws).

    Args:
        model: The detection model.
        true_bbox: The true box ``(xmin, ymin, xmax, ymax)``, or None (no target).
        height_m: Camera height above the platform, metres.
        u: The uniform draw that decides a miss.
        z: The six standard-normal draws of the edge noise.
        width: Image width, pixels.
        height: Image height, pixels.

    Returns:
        A valid box inside the image, or None when the detector would find nothing.
    """
    if true_bbox is None:
        return None
    edges = [float(v) for v in true_bbox]
    h = float(height_m)
    if not (math.isfinite(h) and all(math.isfinite(v) for v in edges)):
        return None
    h = max(h, 0.0)
    x0, y0, x1, y1 = edges
    short = min(x1 - x0, y1 - y0)
    long = max(x1 - x0, y1 - y0)
    if not (short >= model.min_box_px and short > 0.0):
        return None
    aspect = long / short
    eps = _BORDER_EPS
    border = (x0 <= eps, y0 <= eps, x1 >= width - eps, y1 >= height - eps)
    p_height = _interp(h, model.miss_heights_m, model.miss_rates)
    p_aspect = _interp(aspect, model.aspect_points, model.aspect_miss_rates)
    p_trunc = _interp(aspect, model.truncated_aspects, model.truncated_miss_rates)
    p_miss = 1.0 - (1.0 - p_height) * (1.0 - p_aspect) * (1.0 - (p_trunc if any(border) else 0.0))
    if not u >= p_miss:
        return None
    scale = model.coarse_factor if long > model.coarse_above_px else 1.0
    sigma = model.sigma_px + model.sigma_px_per_m * h
    bias = model.bias_px + model.bias_px_per_m * h
    shared, own = math.sqrt(model.edge_corr), math.sqrt(1.0 - model.edge_corr)
    grid = model.quantum_px * scale
    limits = (float(width), float(height), float(width), float(height))
    out = []
    for k, sign in enumerate((1.0, 1.0, -1.0, -1.0)):
        value = edges[k]
        if not border[k]:
            noise = shared * z[k % 2] + own * z[2 + k]
            value = value + scale * (bias + sigma * noise) * sign
            if grid > 0.0:
                if not math.isfinite(value):
                    return None
                value = math.floor(value / grid + 0.5) * grid
        out.append(min(max(value, 0.0), limits[k]))
    if not (out[2] > out[0] and out[3] > out[1] and all(math.isfinite(v) for v in out)):
        return None
    return BBox(out[0], out[1], out[2], out[3])


def _interp(x: float, xp: tuple[float, ...], fp: tuple[float, ...]) -> float:
    """`numpy.interp` of one value, to the bit (clamped at the ends)."""
    if x <= xp[0]:
        return fp[0]
    if x >= xp[-1]:
        return fp[-1]
    j = bisect.bisect_right(xp, x) - 1
    if x == xp[j]:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (x - xp[j]) + fp[j]
