"""What the renderer's scene objects cost: a frame with none, with some, and set-up.

Usage: python tools/bench_render.py [--frames 300]

Prints the median, p95 and minimum time of `Renderer.render` (1280x720, the live profile, a
-60 deg view from 8 m) for: no objects (the cost every existing run pays), the
options' objects vs the same given per frame, four objects (a tarp, a car, a tinted
patch, a tree's shadow), one shadow filling the frame, and the low sun's warm cast;
and the time to construct a `Renderer` once its ground texture and noise tile are
cached (what a training set's generator pays when the options change per sample).
Then the machine's reference figure (tools/benchref.py).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.core.camera import MAVIC_AIR_LIVE
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scene_objects import Distractor, long_shadow
from hil.sim.target_box import PlatformPose

PLATFORM = PlatformPose(0.3, 0.0, 0.0)
OBJECTS = (
    Distractor("tarp", 4.0, 2.5, 30.0),
    Distractor("car", 2.0, -2.5, 100.0),
    Distractor("patch", -2.0, 2.0, 10.0),
    long_shadow(1.0, 0.5, radius_m=1.0, length_m=3.0, toward_deg=-60.0, factor=0.45),
)
FILLING = (long_shadow(-2.0, 0.0, radius_m=40.0, length_m=0.0, toward_deg=0.0, factor=0.5),)


def _times_ms(fn: Callable[[], object], n: int) -> tuple[float, float, float]:
    for _ in range(10):
        fn()
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        out.append((time.perf_counter() - t) * 1e3)
    out.sort()
    return statistics.median(out), out[int(0.95 * (len(out) - 1))], out[0]


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    plain = Renderer(MAVIC_AIR_LIVE, RenderOptions(), 0)
    with_objects = Renderer(MAVIC_AIR_LIVE, RenderOptions(objects=OBJECTS), 0)
    warm = Renderer(MAVIC_AIR_LIVE, RenderOptions(brightness=0.55, warm_cast=0.8), 0)
    view = ((-5.0, 0.0, 8.0), 0.0, -60.0)

    def frame(renderer: Renderer, objects: object = None) -> Callable[[], object]:
        return lambda: renderer.render(*view, PLATFORM, rng, objects=objects)  # type: ignore[arg-type]

    rows = [
        ("no objects", frame(plain)),
        ("4 objects from the options", frame(with_objects)),
        ("4 objects given per frame", frame(plain, OBJECTS)),
        ("a shadow filling the frame", frame(plain, FILLING)),
        ("warm cast (brightness 0.55)", frame(warm)),
    ]
    # The minimum is the figure to compare on a busy machine: load only adds to it.
    print(f"Renderer.render, 1280x720, {args.frames} frames: median / p95 / min ms")
    for name, fn in rows:
        med, p95, least = _times_ms(fn, args.frames)
        print(f"  {name:30s} {med:6.2f} / {p95:6.2f} / {least:6.2f}")
    Renderer(MAVIC_AIR_LIVE, RenderOptions(noise_std=2.0), 0)  # cache the noise tile

    def construct() -> None:
        Renderer(MAVIC_AIR_LIVE, RenderOptions(noise_std=2.0, objects=OBJECTS), 0)

    med, p95, least = _times_ms(construct, 200)
    print(f"  {'Renderer() again, cached':30s} {med:6.3f} / {p95:6.3f} / {least:6.3f}")
    print(reference_figure())


if __name__ == "__main__":
    main()
