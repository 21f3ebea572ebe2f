"""The detector's training images: real renders whose boxes are where the target is."""

from __future__ import annotations

import cv2
import numpy as np

from hil.core.camera import MAVIC_AIR_LIVE
from hil.learn.detector_data import (
    CONDITIONS,
    INPUT_SIZE,
    DataConfig,
    draw_spec,
    render_images,
    render_spec,
    to_input,
)
from hil.sim.scene_objects import Distractor, Shadow, object_boxes
from hil.sim.target_box import render_target_bbox

GRASS = DataConfig(grounds=("grass",), texture_seeds=1)


def _red_mask(frame):
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    lo = cv2.inRange(hsv, (0, 120, 60), (10, 255, 255))
    hi = cv2.inRange(hsv, (170, 120, 60), (180, 255, 255))
    return (lo | hi) > 0


def test_the_same_seed_gives_the_same_images_and_another_seed_others():
    a = render_images(7, 0, 6, data=GRASS)
    b = render_images(7, 0, 6, data=GRASS)
    c = render_images(8, 0, 6, data=GRASS)
    d = render_images(7, 1, 6, data=GRASS)
    assert a.specs == b.specs
    assert np.array_equal(a.images, b.images)
    assert a.boxes == b.boxes
    assert a.specs != c.specs
    assert a.specs != d.specs


def test_images_have_the_network_input_size_and_boxes_lie_inside():
    iw, ih = INPUT_SIZE
    images = render_images(3, 0, 12, data=GRASS)
    for image, box in zip(images.images, images.boxes, strict=True):
        assert image.shape == (ih, iw, 3)
        assert image.dtype == np.uint8
        if box is not None:
            assert 0.0 <= box[0] < box[2] <= iw
            assert 0.0 <= box[1] < box[3] <= ih


def test_the_red_target_is_inside_its_box_and_nowhere_else():
    """On clean frames (no objects, JPEG, blur or noise), the red pixels lie in the box."""
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 15:
        spec = draw_spec(rng, DataConfig(grounds=("grass", "asphalt"), object_share=0.0))
        if spec.jpeg_quality or spec.blur_sigma or spec.noise_std or spec.warm_cast:
            continue
        frame, box = render_spec(spec)
        red = _red_mask(frame)
        if box is None:
            assert red.sum() == 0, spec
        else:
            x0, y0, x1, y1 = box
            ys, xs = np.nonzero(red)
            if len(xs) == 0:  # a sliver of target too thin to survive the colour test
                assert (x1 - x0) * (y1 - y0) < 50, spec
                continue
            # Every red pixel centre lies in the box, within a pixel of anti-aliasing.
            assert xs.min() + 0.5 >= x0 - 1.0, spec
            assert xs.max() + 0.5 <= x1 + 1.0, spec
            assert ys.min() + 0.5 >= y0 - 1.0, spec
            assert ys.max() + 0.5 <= y1 + 1.0, spec
            # And the red fills most of its box's extent.
            assert xs.max() - xs.min() + 1 >= 0.8 * (x1 - x0) - 2, spec
        checked += 1


def test_to_input_scales_the_box_with_the_image():
    frame = np.zeros((720, 1280, 3), np.uint8)
    frame[360:400, 640:720] = 255
    small, box = to_input(frame, (640.0, 360.0, 720.0, 400.0))
    assert box == (160.0, 96.0, 180.0, 96.0 + 40 * 192 / 720)
    _ys, xs = np.nonzero(small[:, :, 0] > 127)
    assert (xs.min(), xs.max() + 1) == (160, 180)
    assert to_input(frame, None)[1] is None


def test_a_distractor_drawn_for_an_image_is_red_where_its_box_says():
    """In good light and out of any shadow, a car's or tarp's box holds red pixels."""
    rng = np.random.default_rng(2)
    data = DataConfig(grounds=("grass",), object_share=1.0)
    while True:
        spec = draw_spec(rng, data)
        cars = [o for o in spec.objects if isinstance(o, Distractor) and o.kind != "patch"]
        lit = spec.brightness >= 0.8 and spec.warm_cast == 0.0
        shaded = any(isinstance(o, Shadow) for o in spec.objects)
        if not (cars and lit and not shaded and 3.0 < spec.altitude_m < 15.0):
            continue
        view = (MAVIC_AIR_LIVE, spec.camera, spec.yaw_deg, spec.pitch_deg)
        boxes = [b for b in object_boxes(*view, cars) if b and b[2] - b[0] > 4]
        if boxes:
            break
    frame, _ = render_spec(spec)
    assert spec.condition == "distractor"
    x0, y0, x1, y1 = (int(v) for v in boxes[0])
    assert _red_mask(frame)[max(0, y0) : y1, max(0, x0) : x1].any()


def test_a_share_of_the_images_has_no_target_and_all_altitudes_are_drawn():
    rng = np.random.default_rng(0)
    specs = [draw_spec(rng) for _ in range(400)]
    heights = np.array([s.altitude_m for s in specs])
    assert heights.min() >= 0.6
    assert heights.max() <= 30.0
    for lo, hi in ((0.6, 5), (5, 10), (10, 20), (20, 30)):
        assert ((heights >= lo) & (heights < hi)).sum() >= 40, (lo, hi)
    assert {s.condition for s in specs} == set(CONDITIONS)
    profile = MAVIC_AIR_LIVE
    boxes = [
        render_target_bbox(profile, s.camera, s.yaw_deg, s.pitch_deg, s.platform) for s in specs
    ]
    empty = sum(b is None for b in boxes)
    assert 0.05 * len(specs) <= empty <= 0.25 * len(specs)
