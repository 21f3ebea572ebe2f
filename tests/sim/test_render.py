from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from hil.core.camera import MAVIC_AIR_4_3, MAVIC_AIR_LIVE, ground_point_of_pixel, project_points
from hil.errors import HilError
from hil.sim.platform import TARGET_SIZE_M
from hil.sim.render import Renderer, RenderError
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose, render_target_bbox
from hil.sim.texture import GROUNDS, TILE_TEXELS, ground_texture

P = MAVIC_AIR_LIVE
FAR_AWAY = PlatformPose(1e4, 1e4, 0.0)


def red_mask(frame: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    return ((hue <= 10) | (hue >= 170)) & (sat >= 100) & (val >= 50)


def view_with_target_at(alt, pitch, u, v, yaw=25.0, heading=40.0, x=3.0, y=-7.0):
    pos = (x, y, alt)
    g = ground_point_of_pixel(P, pos, yaw, pitch, u, v)
    assert g is not None
    return pos, yaw, pitch, PlatformPose(g[0], g[1], heading)


@pytest.fixture(scope="module")
def clean() -> Renderer:
    return Renderer(P, RenderOptions(), seed=1)


@pytest.fixture(scope="module")
def noisy() -> Renderer:
    return Renderer(P, RenderOptions(noise_std=6.0), seed=1)


def test_frame_has_the_profile_size_and_is_bgr_uint8(clean):
    frame = clean.render((0.0, 0.0, 10.0), 0.0, -90.0, FAR_AWAY, np.random.default_rng(0))
    assert frame.shape == (720, 1280, 3)
    assert frame.dtype == np.uint8
    other = Renderer(MAVIC_AIR_4_3, RenderOptions(), seed=1)
    assert other.render((0.0, 0.0, 10.0), 0.0, -90.0, FAR_AWAY, np.random.default_rng(0)).shape == (
        720,
        960,
        3,
    )


def test_same_inputs_and_rng_state_give_identical_bytes(noisy):
    pos, yaw, pitch, plat = view_with_target_at(8.0, -60.0, 700.0, 400.0)
    a = noisy.render(pos, yaw, pitch, plat, np.random.default_rng(7))
    b = noisy.render(pos, yaw, pitch, plat, np.random.default_rng(7))
    c = Renderer(P, RenderOptions(noise_std=6.0), seed=1).render(
        pos, yaw, pitch, plat, np.random.default_rng(7)
    )
    assert a.tobytes() == b.tobytes() == c.tobytes()


def test_different_rng_gives_different_noise_but_the_same_scene(noisy, clean):
    pos, yaw, pitch, plat = view_with_target_at(8.0, -60.0, 700.0, 400.0)
    a = noisy.render(pos, yaw, pitch, plat, np.random.default_rng(1))
    b = noisy.render(pos, yaw, pitch, plat, np.random.default_rng(2))
    assert a.tobytes() != b.tobytes()
    # Without noise the rng is not used at all.
    c = clean.render(pos, yaw, pitch, plat, np.random.default_rng(1))
    d = clean.render(pos, yaw, pitch, plat, np.random.default_rng(2))
    assert c.tobytes() == d.tobytes()


def test_texture_seed_changes_the_ground():
    pos = (0.0, 0.0, 5.0)
    rng = np.random.default_rng(0)
    a = Renderer(P, RenderOptions(), seed=1).render(pos, 0.0, -90.0, FAR_AWAY, rng)
    b = Renderer(P, RenderOptions(), seed=2).render(pos, 0.0, -90.0, FAR_AWAY, rng)
    assert np.mean(np.abs(a.astype(int) - b.astype(int))) > 3.0


def test_the_ground_repeats_with_the_texture_period(clean):
    # Moving camera and platform by one period must not change the picture.
    period = ground_texture("grass", 1).tile_m
    pos, yaw, pitch, plat = view_with_target_at(6.0, -70.0, 640.0, 360.0)
    a = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0))
    moved = (pos[0] + 3 * period, pos[1] - 2 * period, pos[2])
    plat2 = PlatformPose(plat.x + 3 * period, plat.y - 2 * period, plat.heading_deg)
    b = clean.render(moved, yaw, pitch, plat2, np.random.default_rng(0))
    # Nearest sampling may flip a few texels at float rounding boundaries.
    assert np.mean(np.any(a != b, axis=2)) < 0.01


def test_texture_levels_are_periodic_and_read_only():
    tex = ground_texture("sand", 1)
    assert len({lv.shape for lv in tex.levels}) == 1
    assert tex.levels[0].shape == (TILE_TEXELS, TILE_TEXELS, 3)
    lv2 = tex.levels[2]
    period = TILE_TEXELS // 4
    assert np.array_equal(lv2[:period, :period], lv2[period : 2 * period, 3 * period :])
    assert not lv2.flags.writeable


@pytest.mark.parametrize(
    ("alt", "pitch", "u", "v"),
    [(10.0, -90.0, 640.0, 360.0), (6.0, -50.0, 900.0, 200.0), (20.0, -40.0, 300.0, 500.0)],
)
def test_red_target_appears_where_project_points_says(clean, alt, pitch, u, v):
    pos, yaw, pitch, plat = view_with_target_at(alt, pitch, u, v)
    frame = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0))
    red = red_mask(frame)
    # Points of the red ring (between the H and the edge), in platform coordinates.
    h = math.radians(plat.heading_deg)
    local = [(0.25, 0.0), (-0.25, 0.0), (0.0, 0.22), (0.0, -0.22)]
    world = np.array(
        [
            [
                plat.x + a * math.cos(h) - b * math.sin(h),
                plat.y + a * math.sin(h) + b * math.cos(h),
                0.0,
            ]
            for a, b in local
        ]
    )
    uv, depth = project_points(P, pos, yaw, pitch, world)
    assert np.all(depth > 0)
    for pu, pv in uv:
        assert red[int(pv), int(pu)], (pu, pv)
    # No red outside the true target box, and the red fills it to the edges.
    box = render_target_bbox(P, pos, yaw, pitch, plat)
    assert box is not None
    ys, xs = np.nonzero(red)
    red_box = (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)
    assert red_box == pytest.approx(box, abs=1.0)


def test_target_centre_is_the_white_h(clean):
    pos, yaw, pitch, plat = view_with_target_at(4.0, -90.0, 640.0, 360.0)
    frame = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0))
    (centre,), _ = project_points(P, pos, yaw, pitch, np.array([[plat.x, plat.y, 0.0]]))
    b, g, r = frame[int(centre[1]), int(centre[0])]
    assert min(b, g, r) >= 220


def test_target_box_of_a_nadir_view_is_a_centred_square():
    alt = 10.0
    plat = PlatformPose(2.0, 3.0, 0.0)
    box = render_target_bbox(P, (2.0, 3.0, alt), 90.0, -90.0, plat)
    assert box is not None
    side_u = TARGET_SIZE_M * P.fx / alt
    side_v = TARGET_SIZE_M * P.fy / alt
    assert box == pytest.approx(
        (640 - side_u / 2, 360 - side_v / 2, 640 + side_u / 2, 360 + side_v / 2)
    )


def test_target_box_is_none_when_out_of_view_or_behind():
    assert render_target_bbox(P, (0.0, 0.0, 10.0), 0.0, -90.0, FAR_AWAY) is None
    behind = PlatformPose(-20.0, 0.0, 0.0)
    assert render_target_bbox(P, (0.0, 0.0, 2.0), 0.0, -10.0, behind) is None


def test_target_box_is_clipped_to_the_image():
    box = render_target_bbox(P, (0.0, 0.0, 0.5), 0.0, -90.0, PlatformPose(0.0, 0.0, 0.0))
    half = 0.5 * TARGET_SIZE_M * P.fx / 0.5  # wider than the image is tall
    assert box == pytest.approx((640.0 - half, 0.0, 640.0 + half, 720.0))


def test_sky_appears_when_gimbal_is_level(clean):
    frame = clean.render((0.0, 0.0, 10.0), 0.0, 0.0, FAR_AWAY, np.random.default_rng(0))
    top = frame[:300].astype(int)
    # Each sky row is one colour, blue (B > R), and lighter towards the horizon.
    assert np.all(top == top[:, :1])
    assert np.all(top[..., 0] > top[..., 2])
    assert top[299, 0].sum() > top[0, 0].sum()
    # Below the horizon is textured ground.
    assert frame[500:].std() > 5.0


def test_no_sky_when_looking_down(clean):
    frame = clean.render((0.0, 0.0, 10.0), 0.0, -45.0, FAR_AWAY, np.random.default_rng(0))
    assert not np.all(frame[0] == frame[0, :1])


def test_camera_low_above_the_platform_sees_the_target_fill_the_frame(clean):
    plat = PlatformPose(5.0, 5.0, 0.0)
    frame = clean.render((5.0, 5.0, 0.3), 0.0, -90.0, plat, np.random.default_rng(0))
    frac = red_mask(frame).mean() + (frame.min(axis=2) > 200).mean()
    assert frac > 0.95  # red target and white H, nothing else


@pytest.mark.parametrize("z", [0.0, -1.0, 0.01])
def test_camera_on_or_under_the_ground_does_not_crash(clean, z):
    frame = clean.render(
        (5.0, 5.0, z), 0.0, -90.0, PlatformPose(5.0, 5.0, 0.0), np.random.default_rng(0)
    )
    assert frame.shape == (720, 1280, 3)


@pytest.mark.parametrize(
    ("pitch", "plat"),
    [
        (-10.0, PlatformPose(-20.0, 0.0, 0.0)),
        (-20.0, PlatformPose(0.3, 0.0, 30.0)),
        (-90.0, PlatformPose(0.0, 0.4, 0.0)),
    ],
)
def test_platform_behind_or_straddling_the_camera_does_not_crash(clean, pitch, plat):
    frame = clean.render((0.0, 0.0, 0.3), 0.0, pitch, plat, np.random.default_rng(0))
    assert frame.shape == (720, 1280, 3)
    if plat.x < -1.0:
        assert not red_mask(frame).any()


def test_pitch_outside_the_gimbal_range_is_clamped(clean):
    plat = PlatformPose(0.0, 8.0, 0.0)
    a = clean.render((0.0, 0.0, 5.0), 90.0, -120.0, plat, np.random.default_rng(0))
    b = clean.render((0.0, 0.0, 5.0), 90.0, -90.0, plat, np.random.default_rng(0))
    assert a.tobytes() == b.tobytes()


def test_brightness_scales_the_frame(clean):
    pos, yaw, pitch, plat = view_with_target_at(10.0, -70.0, 640.0, 360.0)
    base = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0)).astype(float)
    dark = Renderer(P, RenderOptions(brightness=0.5), seed=1).render(
        pos, yaw, pitch, plat, np.random.default_rng(0)
    )
    assert dark.mean() == pytest.approx(0.5 * base.mean(), rel=0.02)
    bright = Renderer(P, RenderOptions(brightness=1.3), seed=1).render(
        pos, yaw, pitch, plat, np.random.default_rng(0)
    )
    unclipped = base * 1.3 < 250
    assert bright[unclipped].mean() == pytest.approx(1.3 * base[unclipped].mean(), rel=0.02)


def test_noise_has_the_requested_standard_deviation(clean):
    pos, yaw, pitch, plat = view_with_target_at(10.0, -70.0, 640.0, 360.0)
    base = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0)).astype(float)
    noisy = Renderer(P, RenderOptions(noise_std=8.0), seed=1).render(
        pos, yaw, pitch, plat, np.random.default_rng(0)
    )
    diff = noisy.astype(float) - base
    inside = (base > 30) & (base < 225)  # away from saturation
    assert diff[inside].std() == pytest.approx(8.0, rel=0.05)
    assert abs(diff[inside].mean()) < 0.3


def test_blur_removes_fine_detail(clean):
    pos, yaw, pitch, plat = view_with_target_at(3.0, -90.0, 640.0, 360.0)
    sharp = clean.render(pos, yaw, pitch, plat, np.random.default_rng(0))
    blurred = Renderer(P, RenderOptions(blur_sigma=1.5), seed=1).render(
        pos, yaw, pitch, plat, np.random.default_rng(0)
    )

    def detail(img):
        return cv2.Laplacian(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY), cv2.CV_64F).var()

    assert detail(blurred) < 0.5 * detail(sharp)
    assert blurred.mean() == pytest.approx(sharp.mean(), abs=1.0)


@pytest.mark.parametrize("ground", [g for g in GROUNDS if g != "red-clay"])
def test_ground_is_never_red(ground):
    renderer = Renderer(P, RenderOptions(ground=ground, noise_std=8.0, brightness=1.5), seed=1)
    rng = np.random.default_rng(0)
    for alt, pitch in ((2.0, -90.0), (30.0, -90.0), (5.0, -20.0)):
        frame = renderer.render((1.0, 2.0, alt), 30.0, pitch, FAR_AWAY, rng)
        small = cv2.resize(frame, (640, 360), interpolation=cv2.INTER_AREA)
        assert red_mask(small).sum() == 0


@pytest.mark.parametrize(
    ("field", "value"),
    [("ground", "snow"), ("brightness", 0.0), ("noise_std", -1.0), ("blur_sigma", 100.0)],
)
def test_bad_options_raise_a_render_error(field, value):
    with pytest.raises(RenderError, match=field) as info:
        Renderer(P, RenderOptions(**{field: value}), seed=0)
    assert isinstance(info.value, HilError)
    assert info.value.field == field


@pytest.mark.parametrize("seed", [-1, 1.5, "7"])
def test_bad_seed_raises_a_render_error(seed):
    with pytest.raises(RenderError, match="seed"):
        Renderer(P, RenderOptions(), seed=seed)
