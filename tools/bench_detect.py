"""Time the renderer, the frame codec and the HSV detector; measure detection accuracy.

Usage: ``python tools/bench_detect.py [--frames N] [--accuracy N] [--save DIR]``.

Timing: median and p95 over ``--frames`` renders of a 10 m, -60 deg view (default
options and the harshest option set), JPEG q85 encode + decode, and detection.
Accuracy: ``--accuracy`` random views (altitude 2-30 m, gimbal -90..-30, the target
anywhere in the middle 60% of the image rows, random lighting, noise, blur and JPEG
50-95), tabulated by altitude and by the target's angle off the vertical: detection
rate, box-centre error and IoU against `render_target_bbox`.
"""

from __future__ import annotations

import argparse
import functools
import math
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel
from hil.detect import HsvDetector
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose, render_target_bbox

PROFILE = MAVIC_AIR_LIVE


def _times_ms(fn: Callable[[], object], n: int) -> tuple[float, float]:
    fn()
    samples = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples) * 1e3), float(np.percentile(samples, 95) * 1e3)


def _iou(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy
    return ix * iy / union if union > 0 else 0.0


def _view(
    alt: float, pitch: float, u: float, v: float, yaw: float, heading: float
) -> tuple[tuple[float, float, float], PlatformPose]:
    pos = (12.3, -4.5, alt)
    ground = ground_point_of_pixel(PROFILE, pos, yaw, pitch, u, v)
    assert ground is not None
    return pos, PlatformPose(ground[0], ground[1], heading)


def bench_timing(n: int, save: Path | None) -> None:
    rng = np.random.default_rng(0)
    det = HsvDetector()
    pos, plat = _view(10.0, -60.0, 700.0, 380.0, 30.0, 15.0)
    for label, opts in (
        ("default", RenderOptions()),
        ("noise 8", RenderOptions(noise_std=8.0)),
        ("b1.5 n8 blur1.5", RenderOptions(brightness=1.5, noise_std=8.0, blur_sigma=1.5)),
    ):
        renderer = Renderer(PROFILE, opts, seed=1)
        med, p95 = _times_ms(functools.partial(renderer.render, pos, 30.0, -60.0, plat, rng), n)
        print(f"render [{label}]: median {med:.2f} ms, p95 {p95:.2f} ms")
    frame = Renderer(PROFILE, RenderOptions(), seed=1).render(pos, 30.0, -60.0, plat, rng)
    fmt, data = encode_frame(frame, 85)
    med_e, _ = _times_ms(lambda: encode_frame(frame, 85), n)
    med_d, _ = _times_ms(lambda: decode_frame(fmt, data), n)
    med_ed, p95_ed = _times_ms(lambda: decode_frame(*encode_frame(frame, 85)), n)
    print(
        f"jpeg q85: encode {med_e:.2f} ms, decode {med_d:.2f} ms, encode+decode median"
        f" {med_ed:.2f} ms p95 {p95_ed:.2f} ms, {len(data)} bytes"
    )
    med_p, _ = _times_ms(lambda: decode_frame(*encode_frame(frame, 0)), max(5, n // 10))
    print(f"png level 1: encode+decode median {med_p:.2f} ms, {len(encode_frame(frame, 0)[1])} B")
    noisy = Renderer(PROFILE, RenderOptions(noise_std=4.0), seed=1)
    for alt, pitch, ground in (
        (2.0, -90.0, "grass"),
        (10.0, -60.0, "asphalt"),
        (30.0, -40.0, "sand"),
    ):
        pos_a, plat_a = _view(alt, pitch, 700.0, 400.0, 30.0, 20.0)
        f = noisy.render(pos_a, 30.0, pitch, plat_a, rng)
        med, p95 = _times_ms(functools.partial(det.detect, f), n)
        print(f"detect @ {alt:.0f} m, pitch {pitch:.0f}: median {med:.2f} ms, p95 {p95:.2f} ms")
        if save is not None:
            sample = Renderer(PROFILE, RenderOptions(noise_std=4.0, ground=ground), seed=1)
            f = sample.render(pos_a, 30.0, pitch, plat_a, rng)
            out = save / f"hil_render_{alt:.0f}m_{ground}.png"
            cv2.imwrite(str(out), f)
            print(f"  saved {out} ({det.detect(f)})")
    empty = Renderer(PROFILE, RenderOptions(noise_std=8.0), seed=1).render(
        (0.0, 0.0, 10.0), 0.0, -90.0, PlatformPose(1e4, 1e4, 0.0), rng
    )
    med, p95 = _times_ms(lambda: det.detect(empty), n)
    print(f"detect, empty ground: median {med:.2f} ms, p95 {p95:.2f} ms")


def bench_accuracy(n: int) -> None:
    rng = np.random.default_rng(1)
    det = HsvDetector()
    by_alt: dict[int, list[tuple[bool, float, float]]] = defaultdict(list)
    by_view: dict[int, list[tuple[bool, float, float]]] = defaultdict(list)
    misses = []
    grounds = ("grass", "asphalt", "sand")
    # Ground-major order: the texture cache holds two grounds.
    for i in range(n):
        opts = RenderOptions(
            brightness=float(rng.uniform(0.5, 1.5)),
            noise_std=float(rng.uniform(0.0, 8.0)),
            blur_sigma=float(rng.uniform(0.0, 1.5)),
            jpeg_quality=int(rng.integers(50, 96)),
            ground=grounds[i * 3 // n],
        )
        alt = float(rng.uniform(2.0, 30.0))
        pitch = float(rng.uniform(-90.0, -30.0))
        u = float(rng.uniform(0.2, 0.8) * PROFILE.width)
        v = float(rng.uniform(0.2, 0.8) * PROFILE.height)
        yaw, heading = float(rng.uniform(0, 360)), float(rng.uniform(0, 360))
        pos, plat = _view(alt, pitch, u, v, yaw, heading)
        view = math.degrees(math.atan2(math.hypot(plat.x - pos[0], plat.y - pos[1]), alt))
        if view > 70.0:
            continue
        truth = render_target_bbox(PROFILE, pos, yaw, pitch, plat)
        assert truth is not None
        frame = Renderer(PROFILE, opts, seed=2).render(pos, yaw, pitch, plat, rng)
        frame = decode_frame(*encode_frame(frame, opts.jpeg_quality))
        d = det.detect(frame)
        if d.found:
            box = (d.xmin, d.ymin, d.xmax, d.ymax)
            cu, cv_ = d.center
            err = math.hypot(cu - 0.5 * (truth[0] + truth[2]), cv_ - 0.5 * (truth[1] + truth[3]))
            iou = _iou(box, truth)
        else:
            err, iou = math.inf, 0.0
        ok = d.found and (iou >= 0.7 or err <= 3.0)
        if not ok:
            misses.append((round(alt, 1), round(view), opts, d.found))
        rec = (ok, err, iou)
        by_alt[min(25, int(alt // 5) * 5)].append(rec)
        by_view[int(view // 10) * 10].append(rec)
    for title, table in (("altitude (m)", by_alt), ("view off vertical (deg)", by_view)):
        print(f"by {title}: bucket  ok/n  centre-error median/p95 px  IoU median/min")
        for key in sorted(table):
            recs = table[key]
            found = [r for r in recs if math.isfinite(r[1])]
            errs = [r[1] for r in found] or [math.nan]
            ious = [r[2] for r in found] or [math.nan]
            print(
                f"  {key:>3}  {sum(r[0] for r in recs):>3}/{len(recs):<3}"
                f"  {np.median(errs):.2f}/{np.percentile(errs, 95):.2f}"
                f"  {np.median(ious):.3f}/{min(ious):.3f}"
            )
    for miss in misses[:20]:
        print("  miss:", miss)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--accuracy", type=int, default=300)
    parser.add_argument("--save", type=Path, default=None)
    args = parser.parse_args()
    bench_timing(args.frames, args.save)
    if args.accuracy:
        bench_accuracy(args.accuracy)


if __name__ == "__main__":
    main()
