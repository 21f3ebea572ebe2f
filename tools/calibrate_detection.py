"""Calibrate the training environment's detection model against the rendered HSV pipeline.

Usage: ``python tools/calibrate_detection.py [--samples N] [--seed S] [--out FILE]
[--force] [--no-write]``.

Renders ``--samples`` frames (1280x720, the ``mavic-air-live`` profile, the scenery
seed of `hil.capture.SCENERY_SEED`, each frame with one of the built-in scenarios'
render options, JPEG included where a scenario sets it), runs `HsvDetector` on
them and compares its box with `render_target_bbox`. Views: height 1-22 m (the
high-altitude scenario starts at 20 m), any yaw and platform heading; 60 % with the
gimbal as the controller keeps it (pitch -90..-35, the target near the middle
row), 30 % off (pitch -90..-20, the target anywhere in or partly out of the view),
10 % with the target behind the camera (for false boxes).

The fit (`DetectionModel` fields; "unclipped": the true box is inside the image):

* ``miss_rates``: per height bin, the misses of unclipped, squarish boxes (short
  side >= 3 px, aspect < 2), where neither size nor shape matters;
* ``min_box_px`` and ``aspect_miss_rates``: size and aspect are confounded (the
  small boxes are edge-on views), so for each candidate minimum side the aspect
  table is fitted to the unclipped boxes above it, and the pair with the highest
  likelihood of the detector's hits and misses is kept;
* ``truncated_miss_rates``: per aspect bin, the extra misses of clipped boxes;
  aspect tables are made non-decreasing (pooled where sparse bins disagree);
* ``bias_px``, ``bias_px_per_m``: least squares over the height bins of the mean
  inward edge error; ``sigma_px``, ``sigma_px_per_m``: least squares (weighted by
  bin counts, slope and intercept >= 0) of the per-bin edge noise after taking off
  the rounding to whole pixels (variance 1/12); ``edge_corr`` from the variance
  of the box centre (both over unclipped boxes of the fine pass);
* ``quantum_px`` 1, ``coarse_above_px`` and ``coarse_factor`` from `HsvParams`
  (the detector's whole-pixel boxes and its coarse pass); the tables check them.

It prints the measurements beside the model's prediction on the same true boxes
and writes the TOML to ``--out`` (default ``detection_model.toml`` in the current
folder, never the package's own file unless named: the model ``hil`` ships is
``hil/learn/detection_model.toml``, and replacing it is a change to review; an
existing ``--out`` needs ``--force``).
Deterministic for a given ``--samples`` and ``--seed``. The default 10000 samples
take about 70 s of one core here (7 ms a frame: render, detect).
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hil.capture import SCENERY_SEED
from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel
from hil.detect import HsvDetector, HsvParams
from hil.learn.detection import DetectionModel, apply_detection_model
from hil.learn.detection_config import DEFAULT_DETECTION_MODEL_PATH, write_detection_model
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import builtin_scenarios, load_scenario
from hil.sim.target_box import PlatformPose, render_target_bbox

PROFILE = MAVIC_AIR_LIVE
W, H = PROFILE.width, PROFILE.height
HEIGHT_RANGE_M = (1.0, 22.0)
HEIGHT_BINS_M = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 13.0, 16.0, 19.0, 22.0)
LONG_BINS_PX = (0.0, 16.0, 32.0, 64.0, 128.0, 256.0, 400.0, 800.0, 4000.0)
SHORT_BINS_PX = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 1e9)
ASPECT_BINS = (1.0, 2.0, 2.5, 3.0, 3.5, 4.5, 6.0, 8.0, 12.0, 1e9)
TRUNC_ASPECT_BINS = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 3.5, 4.5, 6.0, 1e9)
REPORT_ASPECT_BINS = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 3.5, 4.5, 6.0, 8.0, 12.0, 1e9)
#: A detection overlapping the true box less than this (IoU) is a box of something else.
FALSE_IOU = 0.3
#: The model's prediction is averaged over this many draws per true box.
PREDICT_REPEATS = 8
_EPS = 1e-6

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Measurements:
    """One row per rendered frame.

    Attributes:
        height_m: Camera height.
        pitch_deg: Gimbal pitch.
        option: Index into the option sets.
        truth: (N, 4) true boxes, NaN where the target is not in view.
        found: Whether the detector found a box.
        det: (N, 4) detected boxes (zeros where not found).
        seconds: Wall time of rendering and detection.
    """

    height_m: FloatArray
    pitch_deg: FloatArray
    option: NDArray[np.int64]
    truth: FloatArray
    found: BoolArray
    det: FloatArray
    seconds: float

    @property
    def present(self) -> BoolArray:
        """Frames with some of the target in view."""
        return np.asarray(np.all(np.isfinite(self.truth), axis=1))

    @property
    def truncated(self) -> BoolArray:
        """Frames whose true box the image border clips."""
        t = np.nan_to_num(self.truth, nan=-1.0)
        edge = (t[:, 0] <= _EPS) | (t[:, 1] <= _EPS) | (t[:, 2] >= W - _EPS) | (t[:, 3] >= H - _EPS)
        return self.present & edge

    @property
    def full(self) -> BoolArray:
        """Frames with the whole target in view."""
        return self.present & ~self.truncated

    def sides(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Short side, long side and aspect of the true boxes (0s where absent)."""
        t = np.nan_to_num(self.truth, nan=0.0)
        bw, bh = t[:, 2] - t[:, 0], t[:, 3] - t[:, 1]
        short, long = np.minimum(bw, bh), np.maximum(bw, bh)
        return short, long, long / np.where(short > 0, short, 1.0)


def option_sets() -> list[tuple[str, RenderOptions]]:
    """The distinct render options of the built-in scenarios, with who uses them."""
    users: dict[RenderOptions, list[str]] = {}
    for name in builtin_scenarios():
        users.setdefault(load_scenario(name).render, []).append(name)
    return [(",".join(names), opts) for opts, names in users.items()]


def _view(
    rng: np.random.Generator,
) -> tuple[tuple[float, float, float], float, float, PlatformPose]:
    """One camera pose and platform pose (see the module docstring)."""
    h = float(rng.uniform(*HEIGHT_RANGE_M))
    pos = (float(rng.uniform(-100.0, 100.0)), float(rng.uniform(-100.0, 100.0)), h)
    yaw = float(rng.uniform(0.0, 360.0))
    heading = float(rng.uniform(0.0, 360.0))
    kind = float(rng.random())
    if kind < 0.6:  # tracking: the controller points the gimbal at the target
        pitch = float(rng.uniform(-90.0, -35.0))
        u = float(rng.uniform(-0.1, 1.1) * W)
        v = float(H / 2.0 + rng.normal(0.0, 0.12 * H))
    else:
        pitch = float(rng.uniform(-90.0, -20.0))
        u = float(rng.uniform(-0.15, 1.15) * W)
        v = float(rng.uniform(-0.15, 1.15) * H)
    ground = ground_point_of_pixel(PROFILE, pos, yaw, pitch, u, v) if kind < 0.9 else None
    if ground is None:  # behind the camera: nothing of it is in view
        back = math.radians(yaw + 180.0)
        ground = (pos[0] + 30.0 * math.cos(back), pos[1] + 30.0 * math.sin(back))
    return pos, yaw, pitch, PlatformPose(ground[0], ground[1], heading)


def measure(samples: int, seed: int) -> tuple[Measurements, list[tuple[str, RenderOptions]]]:
    """Render and detect ``samples`` frames."""
    sets = option_sets()
    renderers = [Renderer(PROFILE, opts, SCENERY_SEED) for _, opts in sets]
    detector = HsvDetector()
    rng = np.random.default_rng(seed)
    hs, pitches, options = np.zeros(samples), np.zeros(samples), np.zeros(samples, np.int64)
    truth = np.full((samples, 4), np.nan)
    found = np.zeros(samples, np.bool_)
    det = np.zeros((samples, 4))
    t0 = time.perf_counter()
    for i in range(samples):
        pos, yaw, pitch, platform = _view(rng)
        k = i % len(sets)
        frame = renderers[k].render(pos, yaw, pitch, platform, rng)
        quality = sets[k][1].jpeg_quality
        if quality > 0:
            frame = decode_frame(*encode_frame(frame, quality))
        box = render_target_bbox(PROFILE, pos, yaw, pitch, platform)
        d = detector.detect(frame)
        hs[i], pitches[i], options[i] = pos[2], pitch, k
        if box is not None:
            truth[i] = box
        if d.found:
            found[i] = True
            det[i] = (d.xmin, d.ymin, d.xmax, d.ymax)
    seconds = time.perf_counter() - t0
    return Measurements(hs, pitches, options, truth, found, det, seconds), sets


def iou(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise intersection over union of (N, 4) boxes (0 where a box is empty)."""
    ix = np.clip(np.minimum(a[:, 2], b[:, 2]) - np.maximum(a[:, 0], b[:, 0]), 0.0, None)
    iy = np.clip(np.minimum(a[:, 3], b[:, 3]) - np.maximum(a[:, 1], b[:, 1]), 0.0, None)
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    union = area_a + area_b - ix * iy
    out: FloatArray = np.where(union > 0, ix * iy / np.where(union > 0, union, 1.0), 0.0)
    return out


def inward_errors(truth: FloatArray, det: FloatArray) -> FloatArray:
    """(N, 4) edge errors, positive inward (the detected box is smaller)."""
    out: FloatArray = (det - truth) * np.array([1.0, 1.0, -1.0, -1.0])
    return out


def centre_errors(truth: FloatArray, det: FloatArray) -> FloatArray:
    """(N, 2) errors of the box centre, pixels."""
    return 0.5 * (det[:, :2] + det[:, 2:] - truth[:, :2] - truth[:, 2:])


def _bin_index(values: FloatArray, edges: tuple[float, ...]) -> NDArray[np.int64]:
    """Bin of each value (-1 outside), bins half-open except the last."""
    idx = np.searchsorted(np.asarray(edges), values, side="right") - 1
    idx = np.where(values == edges[-1], len(edges) - 2, idx)
    return np.where((idx >= 0) & (idx < len(edges) - 1), idx, -1).astype(np.int64)


def _rate_table(
    values: FloatArray,
    edges: tuple[float, ...],
    sel: BoolArray,
    found: BoolArray,
    p_other: FloatArray,
) -> tuple[list[float], list[float]]:
    """Miss-rate table over ``values`` (x: the median of each bin with >= 5 boxes).

    ``p_other`` is the miss probability the rest of the model already gives each
    box; the table holds what is left: ``1 - detected / (1 - p_other)``.
    """
    idx = _bin_index(values, edges)
    xs: list[float] = []
    rates: list[float] = []
    counts: list[int] = []
    for b in range(len(edges) - 1):
        s = sel & (idx == b)
        if int(np.sum(s)) < 5:
            continue
        keep = float(np.mean(1.0 - p_other[s]))
        x = round(float(np.median(values[s])), 3)
        if xs and x <= xs[-1]:
            continue  # rounded onto its neighbour
        xs.append(x)
        rates.append(min(1.0, max(0.0, 1.0 - float(np.mean(found[s])) / keep)))
        counts.append(int(np.sum(s)))
    return xs, [round(r, 4) for r in _increasing(rates, counts)]


def _increasing(values: list[float], weights: list[int]) -> list[float]:
    """The weighted least-squares non-decreasing fit (pool adjacent violators).

    A more elongated box is never easier to detect; sparse bins say otherwise by
    chance, so neighbouring bins that disagree are pooled.
    """
    blocks: list[list[float]] = []  # [mean, weight, count of values]
    for v, w in zip(values, weights, strict=True):
        blocks.append([v, float(w), 1.0])
        while len(blocks) > 1 and blocks[-2][0] > blocks[-1][0]:
            m2, w2, n2 = blocks.pop()
            m1, w1, n1 = blocks.pop()
            blocks.append([(m1 * w1 + m2 * w2) / (w1 + w2), w1 + w2, n1 + n2])
    return [mean for mean, _, n in blocks for _ in range(int(n))]


def _log_likelihood(p_found: FloatArray, found: BoolArray) -> float:
    p = np.clip(p_found, 1e-3, 1.0 - 1e-3)
    return float(np.sum(np.where(found, np.log(p), np.log1p(-p))))


@dataclass(frozen=True)
class Fit:
    """The fitted model and the per-height-bin numbers its edge noise was fitted to.

    Attributes:
        model: The model.
        edge_bins: Per height bin (centre m, boxes, mean inward error px,
            continuous sigma px).
    """

    model: DetectionModel
    edge_bins: list[tuple[float, int, float, float]]


def fit(m: Measurements) -> Fit:
    """Fit a `DetectionModel` to the measurements (see the module docstring)."""
    params = HsvParams()
    quantum = 1.0
    short, long, aspect = m.sides()
    full = m.full
    hbin = _bin_index(m.height_m, HEIGHT_BINS_M)
    centres = [0.5 * (a + b) for a, b in itertools.pairwise(HEIGHT_BINS_M)]
    # Heights: on squarish, not tiny boxes, where neither size nor aspect matters.
    squarish = full & (short >= 3.0) & (aspect < 2.0)
    miss_rates = []
    for b in range(len(centres)):
        sel = squarish & (hbin == b)
        miss_rates.append(round(float(np.mean(~m.found[sel])), 5) if np.any(sel) else 0.0)
    p_h = np.interp(m.height_m, centres, miss_rates)

    # Size and aspect are confounded (small boxes are edge-on views): for each
    # minimum size, fit the aspect table above it; keep the likeliest pair.
    best: tuple[float, float, list[float], list[float]] | None = None
    for min_box in np.arange(0.0, 4.01, 0.25):
        big = full & (short >= min_box)
        a_x, a_rates = _rate_table(aspect, ASPECT_BINS, big, m.found, p_h)
        if not a_x:
            a_x, a_rates = [1.0], [0.0]
        p_found = np.where(big, (1.0 - p_h) * (1.0 - np.interp(aspect, a_x, a_rates)), 0.0)
        ll = _log_likelihood(p_found[full], m.found[full])
        if best is None or ll > best[0] + 1e-9:
            best = (ll, float(min_box), a_x, a_rates)
    assert best is not None
    _, min_box, a_x, a_rates = best
    p_a = np.interp(aspect, a_x, a_rates)

    trunc = m.truncated & (short >= min_box)
    t_x, t_rates = _rate_table(
        aspect, TRUNC_ASPECT_BINS, trunc, m.found, 1.0 - (1.0 - p_h) * (1.0 - p_a)
    )
    if not t_x:
        t_x, t_rates = [1.0], [0.0]

    good = full & m.found & (iou(m.truth, m.det) >= 0.5) & (long <= params.fine_max_px)
    e = inward_errors(m.truth[good], m.det[good])
    c = centre_errors(m.truth[good], m.det[good])
    q_var = quantum**2 / 12.0
    bins: list[tuple[float, int, float, float]] = []
    resid: list[FloatArray] = []
    for b, centre in enumerate(centres):
        sel = hbin[good] == b
        if int(np.sum(sel)) < 10:
            continue
        mean = float(np.mean(e[sel]))
        var = float(np.mean((e[sel] - mean) ** 2))
        bins.append((centre, int(np.sum(sel)), mean, math.sqrt(max(0.0, var - q_var))))
        resid.append(e[sel] - mean)
    bias_px, bias_per_m = _fit_line([(x, n, mu) for x, n, mu, _ in bins], nonnegative=False)
    sigma_px, sigma_per_m = _fit_line([(x, n, sd) for x, n, _, sd in bins], nonnegative=True)
    var_edge = float(np.mean(np.concatenate(resid) ** 2)) - q_var if resid else 0.0
    var_centre = float(np.mean(c**2)) if len(c) else 0.0
    # Centre variance = sigma^2 (1 - rho) / 2 + (rounding of two edges) q^2 / 24.
    corr = 1.0 - 2.0 * (var_centre - quantum**2 / 24.0) / var_edge if var_edge > 0 else 0.0

    model = DetectionModel(
        sigma_px=round(sigma_px, 4),
        sigma_px_per_m=round(sigma_per_m, 5),
        bias_px=round(bias_px, 4),
        bias_px_per_m=round(bias_per_m, 5),
        edge_corr=round(min(1.0, max(0.0, corr)), 4),
        quantum_px=quantum,
        coarse_above_px=float(params.fine_max_px),
        coarse_factor=float(params.downscale),
        min_box_px=min_box,
        miss_heights_m=tuple(centres),
        miss_rates=tuple(miss_rates),
        aspect_points=tuple(a_x),
        aspect_miss_rates=tuple(a_rates),
        truncated_aspects=tuple(t_x),
        truncated_miss_rates=tuple(t_rates),
    )
    return Fit(model, bins)


def _fit_line(points: list[tuple[float, int, float]], *, nonnegative: bool) -> tuple[float, float]:
    """Weighted least squares ``y = a + b x`` over (x, weight, y); a, b >= 0 if asked."""
    if not points:
        return 0.0, 0.0
    x = np.array([p[0] for p in points])
    w = np.array([p[1] for p in points], dtype=np.float64)
    y = np.array([p[2] for p in points])
    mean = float(np.sum(w * y) / np.sum(w))
    if len(points) < 2:
        return (max(0.0, mean) if nonnegative else mean), 0.0
    a_mat = np.column_stack([np.ones_like(x), x]) * np.sqrt(w)[:, None]
    (a, b), *_ = np.linalg.lstsq(a_mat, y * np.sqrt(w), rcond=None)
    if not nonnegative or (a >= 0.0 and b >= 0.0):
        return float(a), float(b)
    # On the boundary: the better of a constant and a line through the origin.
    slope = max(0.0, float(np.sum(w * x * y) / np.sum(w * x * x)))
    res_mean = float(np.sum(w * (y - mean) ** 2))
    res_origin = float(np.sum(w * (y - slope * x) ** 2))
    return (max(0.0, mean), 0.0) if res_mean <= res_origin else (0.0, slope)


# --- the report ----------------------------------------------------------------------


@dataclass(frozen=True)
class _Side:
    """One side of the comparison: the detector's boxes, or the model's (repeated)."""

    truth: FloatArray
    height_m: FloatArray
    found: BoolArray
    det: FloatArray

    @property
    def good(self) -> BoolArray:
        """Detections of the target (not of something else)."""
        return self.found & (iou(self.truth, self.det) >= FALSE_IOU)

    def edge_stats(self, sel: BoolArray) -> tuple[float, float, float]:
        """Mean and std of the inward edge errors and rms centre error over ``sel``."""
        sel = sel & self.good
        if not np.any(sel):
            return math.nan, math.nan, math.nan
        e = inward_errors(self.truth[sel], self.det[sel])
        c = centre_errors(self.truth[sel], self.det[sel])
        return float(np.mean(e)), float(np.std(e)), float(np.sqrt(np.mean(c**2)))

    def rate(self, sel: BoolArray) -> float:
        """Detection rate over ``sel``."""
        return float(np.mean(self.found[sel])) if np.any(sel) else math.nan


def _fmt(x: float, spec: str = ".2f") -> str:
    return "-" if not math.isfinite(x) else format(x, spec)


def _pair(a: float, b: float, spec: str = ".2f") -> str:
    return f"{_fmt(a, spec):>6} / {_fmt(b, spec):<6}"


def _on_border(t: FloatArray) -> BoolArray:
    """(N, 4) mask of true edges that lie on the image border."""
    return np.column_stack(
        [t[:, 0] <= _EPS, t[:, 1] <= _EPS, t[:, 2] >= W - _EPS, t[:, 3] >= H - _EPS]
    )


def _predict(
    model: DetectionModel, truth: FloatArray, heights: FloatArray, rng: np.random.Generator
) -> tuple[FloatArray, BoolArray]:
    """The model's boxes (zeros where it misses) and hits for each true box in turn."""
    det = np.zeros_like(truth)
    found = np.zeros(len(truth), np.bool_)
    for k, (row, h) in enumerate(zip(truth.tolist(), heights.tolist(), strict=True)):
        box = None if any(math.isnan(v) for v in row) else (row[0], row[1], row[2], row[3])
        got = apply_detection_model(model, box, h, rng, W, H)
        if got is not None:
            det[k] = (got.xmin, got.ymin, got.xmax, got.ymax)
            found[k] = True
    return det, found


def report(m: Measurements, sets: list[tuple[str, RenderOptions]], f: Fit, seed: int) -> None:
    """Print the measurement tables beside the model's prediction on the same boxes."""
    model = f.model
    rng = np.random.default_rng([seed, 1])
    reps = PREDICT_REPEATS
    t_truth, t_h = np.tile(m.truth, (reps, 1)), np.tile(m.height_m, reps)
    p_det, p_found = _predict(model, t_truth, t_h, rng)
    meas = _Side(m.truth, m.height_m, m.found, m.det)
    pred = _Side(t_truth, t_h, p_found, p_det)

    def both(mask: BoolArray) -> tuple[BoolArray, BoolArray]:
        return mask, np.tile(mask, reps)

    short, long, aspect = m.sides()
    full, trunc, present = m.full, m.truncated, m.present
    squarish = (short >= 3.0) & (aspect < 2.0)
    n = len(m.height_m)
    print(
        f"{n} frames rendered and detected in {m.seconds:.1f} s ({m.seconds / n * 1e3:.2f} ms each)"
    )
    for k, (names, opts) in enumerate(sets):
        print(f"  options {k} ({names}): {opts}: {int(np.sum(m.option == k))} frames")
    print(
        f"  target unclipped {int(np.sum(full))}, clipped by the image border"
        f" {int(np.sum(trunc))}, not in view {int(np.sum(~present))}"
    )
    print("\nFitted model:")
    for name in DetectionModel.field_names():
        print(f"  {name} = {getattr(model, name)}")

    print("\nEdge fit (unclipped boxes, long side <= coarse_above_px, detected):")
    print("  sigma = sqrt(var - 1/12), the noise before rounding to whole pixels")
    print("  height m      n    bias meas / fit     sigma meas / fit")
    for centre, count, mean, sd in f.edge_bins:
        print(
            f"  {centre:8.1f} {count:6d}    {_pair(mean, model.bias_at(centre), '.3f')}"
            f"    {_pair(sd, model.sigma_at(centre), '.3f')}"
        )

    print("\nBy height, unclipped boxes (measured / model); edge: inward error px; centre: rms px")
    print(
        "  height m     n  miss, squarish   miss, all       edge mean       edge std"
        "        centre rms    long px"
    )
    hbin = _bin_index(m.height_m, HEIGHT_BINS_M)
    for b in range(len(HEIGHT_BINS_M) - 1):
        sel, tsel = both(full & (hbin == b))
        r, tr = both(full & (hbin == b) & squarish)
        me, pe = meas.edge_stats(sel), pred.edge_stats(tsel)
        print(
            f"  {HEIGHT_BINS_M[b]:4.0f}-{HEIGHT_BINS_M[b + 1]:<4.0f} {int(np.sum(sel)):5d}"
            f"  {_pair(1 - meas.rate(r), 1 - pred.rate(tr), '.3f')}"
            f"  {_pair(1 - meas.rate(sel), 1 - pred.rate(tsel), '.3f')}"
            f"  {_pair(me[0], pe[0])}  {_pair(me[1], pe[1])}  {_pair(me[2], pe[2])}"
            f"  {_fmt(float(np.median(long[sel])), '.0f') if np.any(sel) else '-':>6}"
        )

    print("\nBy long side, unclipped boxes (measured / model)")
    print("  long px         n       edge mean       edge std        centre rms")
    lbin = _bin_index(long, LONG_BINS_PX)
    for b in range(len(LONG_BINS_PX) - 1):
        sel, tsel = both(full & (lbin == b))
        if not np.any(sel & m.found):
            continue
        me, pe = meas.edge_stats(sel), pred.edge_stats(tsel)
        print(
            f"  {LONG_BINS_PX[b]:4.0f}-{LONG_BINS_PX[b + 1]:<6.0f} {int(np.sum(sel & m.found)):6d}"
            f"  {_pair(me[0], pe[0])}  {_pair(me[1], pe[1])}  {_pair(me[2], pe[2])}"
        )

    for title, label, values, edges, mask in (
        ("By short side, unclipped boxes", "short px", short, SHORT_BINS_PX, full),
        (
            "By aspect, unclipped boxes with short side >= min_box_px",
            "aspect",
            aspect,
            REPORT_ASPECT_BINS,
            full & (short >= model.min_box_px),
        ),
        (
            "By aspect, boxes clipped by the image border, short side >= min_box_px",
            "aspect",
            aspect,
            REPORT_ASPECT_BINS,
            trunc & (short >= model.min_box_px),
        ),
    ):
        print(f"\n{title}: detection rate (measured / model)")
        print(f"  {label:<12}      n  detected")
        idx = _bin_index(values, edges)
        for b in range(len(edges) - 1):
            sel, tsel = both(mask & (idx == b))
            if not np.any(sel):
                continue
            hi = "inf" if edges[b + 1] >= 1e8 else f"{edges[b + 1]:g}"
            label_b = f"{edges[b]:g}-{hi}"
            rates = _pair(meas.rate(sel), pred.rate(tsel), ".3f")
            print(f"  {label_b:<12} {int(np.sum(sel)):6d}  {rates}")

    sel, tsel = both(trunc)
    dm, dp = sel & meas.good, tsel & pred.good
    inner_m = ~_on_border(m.truth[dm])
    inner_p = ~_on_border(t_truth[dp])
    e_m = inward_errors(m.truth[dm], m.det[dm])
    e_p = inward_errors(t_truth[dp], p_det[dp])
    print(
        "\nClipped boxes, detected: edges inside the image: inward error mean"
        f" {_pair(float(np.mean(e_m[inner_m])), float(np.mean(e_p[inner_p])))},"
        f" std {_pair(float(np.std(e_m[inner_m])), float(np.std(e_p[inner_p])))};"
        f" edges on the border: mean {_fmt(float(np.mean(e_m[~inner_m])))},"
        f" max |error| {_fmt(float(np.max(np.abs(e_m[~inner_m]), initial=0.0)))}"
    )
    partial = present & m.found & (iou(m.truth, m.det) < FALSE_IOU)
    print(
        f"Off boxes: {int(np.sum(m.found & ~present))} detections in {int(np.sum(~present))}"
        f" frames without the target; {int(np.sum(partial))} of {int(np.sum(present & m.found))}"
        f" detections with IoU < {FALSE_IOU} to the true box ({int(np.sum(partial & trunc))}"
        " of them clipped by the border: a piece of the target); the model makes none"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=10000, help="frames to render")
    parser.add_argument("--seed", type=int, default=0, help="seed of the views")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("detection_model.toml"),
        help="model file to write (default: detection_model.toml here; the shipped one is "
        f"{DEFAULT_DETECTION_MODEL_PATH.name} in hil/learn)",
    )
    parser.add_argument("--force", action="store_true", help="let --out replace a file")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)
    if not args.no_write and args.out.exists() and not args.force:
        print(f"error: --out {args.out}: already exists (--force replaces it)", file=sys.stderr)
        return 2
    if not args.no_write and not args.out.parent.is_dir():
        print(f"error: --out {args.out}: folder {args.out.parent} does not exist", file=sys.stderr)
        return 2
    if args.samples < 100:
        print("error: --samples: expected at least 100", file=sys.stderr)
        return 2
    if args.seed < 0:
        print("error: --seed: expected an integer >= 0", file=sys.stderr)
        return 2
    m, sets = measure(args.samples, args.seed)
    f = fit(m)
    report(m, sets, f, args.seed)
    if not args.no_write:
        header = (
            "Detection model of the training environment (hil.learn.detection), calibrated\n"
            "against the rendered HSV pipeline by:\n"
            f"  python tools/calibrate_detection.py --samples {args.samples} --seed {args.seed}\n"
            f"({len(m.height_m)} frames, heights {HEIGHT_RANGE_M[0]:g}-{HEIGHT_RANGE_M[1]:g} m,"
            " mavic-air-live 1280x720,\n the built-in scenarios' render options.)"
        )
        write_detection_model(f.model, args.out, header)
        print(
            f"wrote the detection model to {args.out} (to ship it, replace "
            "hil/learn/detection_model.toml with it)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
