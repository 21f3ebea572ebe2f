"""Scene objects: red distractors and shadows, drawn by the real renderer and boxed."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE, CameraProfile, ground_point_of_pixel
from hil.detect.hsv import HsvDetector
from hil.sim.render import Renderer, RenderError
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import load_scenario
from hil.sim.scene_objects import (
    Distractor,
    Shadow,
    is_convex,
    long_shadow,
    object_boxes,
    object_outline,
    random_objects,
)
from hil.sim.target_box import PlatformPose, render_target_bbox

#: A small camera: the renders of these tests cost a fraction of a millisecond.
SMALL = CameraProfile("small", 320, 192, 70.0, 45.0)
FAR_AWAY = PlatformPose(1e4, 1e4, 0.0)
NADIR = ((0.0, 0.0, 8.0), 0.0, -90.0)


def red_mask(frame: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    return ((hue <= 10) | (hue >= 170)) & (sat >= 100) & (val >= 50)


def red_box(frame: np.ndarray) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(red_mask(frame))
    assert len(xs), "no red pixel"
    return (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


@pytest.fixture(scope="module")
def small() -> Renderer:
    return Renderer(SMALL, RenderOptions(), seed=1)


def render(renderer: Renderer, view, platform=FAR_AWAY, objects=None) -> np.ndarray:
    pos, yaw, pitch = view
    return renderer.render(pos, yaw, pitch, platform, np.random.default_rng(0), objects=objects)


@pytest.mark.parametrize("kind", ["car", "tarp"])
def test_a_distractor_is_red_exactly_where_its_box_says(small: Renderer, kind: str) -> None:
    objects = (Distractor(kind, 0.5, -0.3, heading_deg=25.0),)
    frame = render(small, NADIR, objects=objects)
    (box,) = object_boxes(SMALL, *NADIR, objects)
    assert box is not None
    assert red_box(frame) == pytest.approx(box, abs=1.0)


def test_the_car_has_a_dark_windscreen_and_the_tarp_a_fold(small: Renderer) -> None:
    # Straight down, facing east: east (the heading 0 length) is up the image.
    px_per_m = SMALL.fy / 8.0
    column = SMALL.width // 2
    for kind, band, body in (("car", 0.36, 0.0), ("tarp", 0.0, 0.2)):
        d = Distractor(kind, 0.0, 0.0, heading_deg=0.0, length_m=4.0)
        frame = render(small, NADIR, objects=(d,)).astype(int)
        band_px = frame[int(SMALL.cy - band * 4.0 * px_per_m), column]
        body_px = frame[int(SMALL.cy - body * 4.0 * px_per_m), column]
        assert band_px.sum() < 0.85 * body_px.sum(), kind
        assert red_mask(frame.astype(np.uint8))[int(SMALL.cy - body * 4.0 * px_per_m), column]


def test_a_patch_reddens_the_ground_under_it_and_keeps_its_texture(small: Renderer) -> None:
    patch = (Distractor("patch", 0.0, 0.0, length_m=6.0, width_m=4.0),)
    plain = render(small, NADIR).astype(float)
    tinted = render(small, NADIR, objects=patch).astype(float)
    centre = (slice(80, 112), slice(140, 180))
    b, g, r = (tinted[centre][..., c].mean() / plain[centre][..., c].mean() for c in range(3))
    assert (b, g, r) == pytest.approx((0.45, 0.42, 1.4), abs=0.02)
    assert red_mask(tinted.astype(np.uint8))[centre].mean() > 0.5
    assert tinted[centre].std() > 0.5 * plain[centre].std()  # the texture shows through


def test_the_platform_is_drawn_over_a_distractor(small: Renderer) -> None:
    platform = PlatformPose(0.0, 0.0, 0.0)  # square to the image: its box is all plate
    under = (Distractor("tarp", 0.2, 0.1, heading_deg=-10.0),)
    alone = render(small, NADIR, platform)
    covered = render(small, NADIR, platform, under)
    target = render_target_bbox(SMALL, *NADIR, platform)
    assert target is not None
    x0, y0, x1, y1 = (round(v) for v in target)
    inner = (slice(y0 + 1, y1 - 1), slice(x0 + 1, x1 - 1))
    assert np.array_equal(alone[inner], covered[inner])  # the target, unchanged
    assert not np.array_equal(alone, covered)  # the tarp shows round the plate


@pytest.mark.parametrize("factor", [0.3, 0.5, 0.8])
def test_a_shadow_darkens_everything_under_it_by_its_factor(factor: float) -> None:
    renderer = Renderer(SMALL, RenderOptions(), seed=1)
    platform = PlatformPose(0.0, 0.0, 0.0)
    shadow = (Shadow(((-2.0, -1.0), (2.0, -1.0), (2.0, 3.0), (-2.0, 3.0)), factor),)
    plain = render(renderer, NADIR, platform).astype(float)
    shaded = render(renderer, NADIR, platform, shadow).astype(float)
    box = object_boxes(SMALL, *NADIR, shadow)[0]
    assert box is not None
    x0, y0, x1, y1 = (round(v) for v in box)
    inside = (slice(y0 + 2, y1 - 2), slice(x0 + 2, x1 - 2))
    assert np.abs(shaded[inside] - plain[inside] * factor).max() <= 0.5  # rounded
    outside = (slice(0, y0 - 2), slice(None))
    assert np.array_equal(shaded[outside], plain[outside])
    # The platform (the target's middle, the white H) is darkened too.
    cy, cx = int(SMALL.cy), int(SMALL.cx)
    assert shaded[cy, cx].max() <= plain[cy, cx].max() * factor + 2.0


def test_a_shadow_edge_is_antialiased_and_a_small_one_exactly_covered(small: Renderer) -> None:
    # A shadow a few pixels wide: its darkening sums to its projected area.
    far = ((0.0, 0.0, 25.0), 0.0, -90.0)
    side = 0.6
    shadow = (Shadow(((0.0, 0.0), (side, 0.0), (side, side), (0.0, side)), 0.0 + 0.5),)
    plain = render(small, far).astype(float)
    shaded = render(small, far, objects=shadow).astype(float)
    lost = (plain - shaded).sum() / 3.0
    px_per_m = SMALL.fy / 25.0
    area_px = (side * px_per_m) ** 2
    mean_level = plain.mean()
    assert lost == pytest.approx(0.5 * mean_level * area_px, rel=0.25)


def test_objects_behind_the_camera_or_across_the_near_plane_do_not_break_it(
    small: Renderer,
) -> None:
    level = ((0.0, 0.0, 0.05), 0.0, 0.0)  # a landed camera looking at the horizon
    objects = (
        Distractor("tarp", -5.0, 0.0),  # behind
        Distractor("car", 0.0, 0.0, length_m=4.0),  # under the camera: cut by the near plane
        Shadow(((-3.0, -3.0), (3.0, -3.0), (3.0, 3.0), (-3.0, 3.0)), 0.5),  # round the camera
        long_shadow(-30.0, 0.0, radius_m=2.0, length_m=10.0, toward_deg=180.0),  # behind
    )
    frame = render(small, level, objects=objects)
    assert frame.shape == (SMALL.height, SMALL.width, 3)
    boxes = object_boxes(SMALL, *level, objects)
    assert boxes[0] is None
    assert boxes[3] is None
    assert boxes[1] is not None
    assert boxes[2] is not None
    plain = render(small, level)
    assert not np.array_equal(frame, plain)
    # Far off in the distance (at the horizon, almost nothing): drawn without error.
    distant = (Distractor("tarp", 1500.0, 0.0, length_m=50.0, width_m=50.0),)
    render(small, ((0.0, 0.0, 2.0), 0.0, -1.0), objects=distant)


def test_per_frame_objects_replace_the_options_objects(small: Renderer) -> None:
    objects = (
        Distractor("car", 1.0, 0.0),
        long_shadow(0.0, 0.0, radius_m=1.0, length_m=2.0, toward_deg=45.0),
    )
    with_options = Renderer(SMALL, RenderOptions(objects=objects), seed=1)
    a = render(with_options, NADIR)
    b = render(small, NADIR, objects=objects)
    assert a.tobytes() == b.tobytes()
    # () draws none, whatever the options hold; None draws the options' own.
    assert render(with_options, NADIR, objects=()).tobytes() == render(small, NADIR).tobytes()
    assert render(with_options, NADIR, objects=None).tobytes() == a.tobytes()


def test_red_clay_ground_is_red_to_a_colour_threshold_and_the_warm_cast_is_warm() -> None:
    clay = Renderer(SMALL, RenderOptions(ground="red-clay"), seed=1)
    frame = render(clay, NADIR)
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    red_hue = (hsv[..., 0] <= 14) & (hsv[..., 1] >= 40) & (hsv[..., 2] >= 50)
    assert red_hue.mean() > 0.8  # HsvParams' red band
    plain = render(Renderer(SMALL, RenderOptions(brightness=0.55), seed=1), NADIR).astype(float)
    warm = Renderer(SMALL, RenderOptions(brightness=0.55, warm_cast=1.0), seed=1)
    cast = render(warm, NADIR).astype(float)
    ratios = [cast[..., c].mean() / plain[..., c].mean() for c in range(3)]
    assert ratios == pytest.approx([0.70, 0.88, 1.0], abs=0.02)


@pytest.mark.parametrize(
    ("objects", "field"),
    [
        ((Distractor("boat", 0.0, 0.0),), "objects[0].kind"),
        ((Distractor("car", math.nan, 0.0),), "objects[0]"),
        ((Distractor("car", 0.0, 0.0, length_m=-1.0),), "objects[0].length_m"),
        ((Shadow(((0, 0), (1, 1), (1, 0), (0, 1)), 0.5),), "objects[0].polygon"),  # a bow tie
        ((Shadow(((0, 0), (1, 0)), 0.5),), "objects[0].polygon"),
        ((Distractor("car", 0, 0), Shadow(((0, 0), (1, 0), (0, 1)), 0.0)), "objects[1].factor"),
        (("tarp",), "objects[0]"),
        ((Distractor("car", 0.0, 0.0),) * 300, "objects"),
    ],
)
def test_objects_that_cannot_be_drawn_are_one_render_error(objects, field) -> None:
    with pytest.raises(RenderError) as info:
        Renderer(SMALL, RenderOptions(objects=objects), seed=1)
    assert info.value.field == field
    small = Renderer(SMALL, RenderOptions(), seed=1)
    with pytest.raises(RenderError):
        render(small, NADIR, objects=objects)


def test_convexity() -> None:
    assert is_convex([(0, 0), (1, 0), (1, 1), (0, 1)])
    assert is_convex([(0, 0), (0, 1), (1, 1), (1, 0)])  # clockwise
    assert is_convex([(0, 0), (0.5, 0), (1, 0), (0, 1)])  # a collinear vertex
    assert not is_convex([(0, 0), (2, 0), (1, 0.2), (1, 2)])  # a dent
    assert not is_convex([(0, 0), (1, 0), (2, 0)])  # no area
    star = [(math.cos(4 * math.pi * k / 5), math.sin(4 * math.pi * k / 5)) for k in range(5)]
    assert not is_convex(star)  # turns the same way at every vertex, but twice round
    for length in (0.0, 5.0):
        shadow = long_shadow(1.0, 2.0, radius_m=1.5, length_m=length, toward_deg=200.0)
        assert is_convex(shadow.polygon)
        xs = [p[0] for p in shadow.polygon]
        assert max(xs) - min(xs) == pytest.approx(
            3.0 + abs(length * math.cos(math.radians(200))), abs=0.05
        )


def test_object_outline_is_the_box_of_what_is_drawn() -> None:
    d = Distractor("tarp", 3.0, -1.0, heading_deg=90.0)
    xs = [p[0] for p in object_outline(d)]
    ys = [p[1] for p in object_outline(d)]
    assert (min(xs), max(xs), min(ys), max(ys)) == pytest.approx((2.0, 4.0, -2.5, 0.5))
    assert d.size_m == (3.0, 2.0)


@settings(max_examples=25)
@given(
    kind=st.sampled_from(["car", "tarp"]),
    heading=st.floats(-180.0, 180.0),
    alt=st.floats(3.0, 25.0),
    pitch=st.floats(-90.0, -45.0),
    yaw=st.floats(-180.0, 180.0),
    u=st.floats(60.0, 260.0),
    v=st.floats(40.0, 150.0),
)
def test_the_object_box_bounds_its_red_pixels(small, kind, heading, alt, pitch, yaw, u, v):
    pos = (1.0, -2.0, alt)
    g = ground_point_of_pixel(SMALL, pos, yaw, pitch, u, v)
    assert g is not None
    objects = (Distractor(kind, g[0], g[1], heading_deg=heading),)
    box = object_boxes(SMALL, pos, yaw, pitch, objects)[0]
    assert box is not None
    if kind == "car":  # its windscreen is not red: the red reaches the box when all in view
        assume(box[0] > 0 and box[1] > 0 and box[2] < SMALL.width and box[3] < SMALL.height)
    frame = small.render(pos, yaw, pitch, FAR_AWAY, np.random.default_rng(0), objects=objects)
    x0, y0, x1, y1 = red_box(frame)
    # Never red outside the box; and the red reaches each side to within the fill's
    # inset, which moves a sharp corner (an oblique view's) inward by more than 1 px.
    assert box[0] - 1 <= x0
    assert box[1] - 1 <= y0
    assert x1 <= box[2] + 1
    assert y1 <= box[3] + 1
    assert (x0, y0, x1, y1) == pytest.approx(box, abs=2.0)


def test_the_distractor_scenario_fools_the_colour_detector_at_the_handover() -> None:
    # The first frame of `hil land --scenario distractor`, without its start jitter:
    # HSV takes the tarp (the biggest red square in view), not the target.
    scenario = load_scenario("distractor")
    renderer = Renderer(MAVIC_AIR_LIVE, scenario.render, seed=0)
    start = scenario.uav.start_m
    platform = PlatformPose(0.0, 0.0, scenario.platform.heading_deg)
    view = (start, scenario.uav.yaw_deg, scenario.uav.gimbal_pitch_deg)
    frame = renderer.render(*view, platform, np.random.default_rng(0))
    found = HsvDetector().detect(frame)
    assert found.found
    centre = ((found.xmin + found.xmax) / 2.0, (found.ymin + found.ymax) / 2.0)
    target = render_target_bbox(MAVIC_AIR_LIVE, *view, platform)
    assert target is not None
    tarp = object_boxes(MAVIC_AIR_LIVE, *view, scenario.render.objects)[0]
    assert tarp is not None
    assert tarp[0] <= centre[0] <= tarp[2]
    assert tarp[1] <= centre[1] <= tarp[3]
    assert not (target[0] <= centre[0] <= target[2] and target[1] <= centre[1] <= target[3])


def test_random_objects_are_seeded_drawable_and_clear_of_the_platform(small: Renderer) -> None:
    a = random_objects(np.random.default_rng(5), 3.0, -1.0)
    assert a == random_objects(np.random.default_rng(5), 3.0, -1.0)
    kinds = set()
    for seed in range(40):
        objects = random_objects(np.random.default_rng(seed), 3.0, -1.0, max_distractors=4)
        Renderer(SMALL, RenderOptions(objects=objects), seed=1)  # every one drawable
        for o in objects:
            if isinstance(o, Distractor):
                kinds.add(o.kind)
                nearest = min(math.hypot(px - 3.0, py + 1.0) for px, py in object_outline(o))
                assert nearest >= 0.8 - 1e-9
    assert kinds == {"car", "tarp", "patch"}
