"""Held-out renders for the detector tests: frames no detector was trained on.

`hsv_fooled` draws the frames where a red distractor takes the colour mask's box,
the frames on which a detector that tells the helipad from red clutter is judged.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

import numpy as np

from hil.detect import HsvDetector
from hil.detect.scoring import iou
from hil.learn.detector_data import DataConfig, draw_spec, render_spec
from hil.sim.scene_objects import Distractor, random_objects

# Never used in training (seed 0, texture seeds 0-19 and 1000-1019).
HELD_OUT = DataConfig(grounds=("grass", "asphalt"), texture_seed=7000, object_share=0.0)


def box(d):
    """A detection's box, or None."""
    return (d.xmin, d.ymin, d.xmax, d.ymax) if d.found else None


def hsv_fooled(seed: int, altitude_m: tuple[float, float], tries: int) -> Iterator[tuple]:
    """``(frame, truth)`` of renders with a red car or tarp where HSV's box misses.

    Args:
        seed: The draw's seed.
        altitude_m: The open range of heights drawn.
        tries: How many specs to draw at most.
    """
    rng = np.random.default_rng(seed)
    hsv = HsvDetector()
    for _ in range(tries):
        spec = draw_spec(rng, HELD_OUT)
        if not altitude_m[0] < spec.altitude_m < altitude_m[1]:
            continue
        objects = random_objects(rng, spec.platform.x, spec.platform.y, reach_m=6.0)
        if not any(isinstance(o, Distractor) and o.kind != "patch" for o in objects):
            continue
        spec = dataclasses.replace(spec, objects=objects, brightness=1.0, jpeg_quality=0)
        frame, truth = render_spec(spec)
        if truth is None:
            continue
        h = box(hsv.detect(frame))
        if h is not None and iou(h, truth) < 0.5:
            yield frame, truth
