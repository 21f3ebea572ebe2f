from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel
from hil.core.geometry import BBox, complete_cut_box, estimate_exact, relative_position
from hil.detect import Detection, Detector, FrameError, HsvDetector, HsvParams, HsvParamsError
from hil.errors import HilError
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose, render_target_bbox

P = MAVIC_AIR_LIVE
DET = HsvDetector()
FAR_AWAY = PlatformPose(1e4, 1e4, 0.0)
_RENDERERS: dict[RenderOptions, Renderer] = {}


def renderer(opts: RenderOptions) -> Renderer:
    # Shared across tests: building the noise tile costs tens of milliseconds.
    if opts not in _RENDERERS:
        _RENDERERS[opts] = Renderer(P, opts, seed=1)
    return _RENDERERS[opts]


def shot(opts, alt, pitch, u, v, yaw=35.0, heading=20.0, seed=0):
    pos = (4.0, -3.0, alt)
    g = ground_point_of_pixel(P, pos, yaw, pitch, u, v)
    assert g is not None
    plat = PlatformPose(g[0], g[1], heading)
    frame = renderer(opts).render(pos, yaw, pitch, plat, np.random.default_rng(seed))
    if opts.jpeg_quality:
        frame = decode_frame(*encode_frame(frame, opts.jpeg_quality))
    truth = render_target_bbox(P, pos, yaw, pitch, plat)
    assert truth is not None
    return frame, truth


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy
    return ix * iy / union


def assert_matches(det: Detection, truth):
    assert det.found, truth
    box = (det.xmin, det.ymin, det.xmax, det.ymax)
    cu, cv_ = det.center
    err = math.hypot(cu - 0.5 * (truth[0] + truth[2]), cv_ - 0.5 * (truth[1] + truth[3]))
    assert iou(box, truth) >= 0.7 or err <= 2.0, (box, truth, err)
    assert 0.0 < det.confidence <= 1.0


OPTIONS = {
    "clean-png": RenderOptions(jpeg_quality=0, ground="grass"),
    "dark-noisy-q50": RenderOptions(
        brightness=0.5, noise_std=8.0, jpeg_quality=50, ground="asphalt"
    ),
    "bright-blurred-q95": RenderOptions(
        brightness=1.5, blur_sigma=1.5, jpeg_quality=95, ground="sand"
    ),
    "everything-q50": RenderOptions(
        brightness=0.5, noise_std=8.0, blur_sigma=1.5, jpeg_quality=50, ground="grass"
    ),
}


# 30 m at 60 deg off the vertical, dark and noisy: the target is 10 x 5 px and often
# only part of its red survives (with everything at its worst about 1 in 3 boxes is
# partial or missing). These sets are checked there at 25 m instead.
MARGINAL_AT_RANGE = {"dark-noisy-q50", "everything-q50"}


def grid_cases():
    for name in OPTIONS:
        for pitch in (-90.0, -60.0, -30.0):
            for alt in (2.0, 5.0, 10.0, 20.0, 30.0):
                if alt == 30.0 and pitch == -30.0 and name in MARGINAL_AT_RANGE:
                    alt = 25.0
                yield pytest.param(name, pitch, alt, id=f"{name}-{alt:g}m-{-pitch:g}deg")


@pytest.mark.parametrize(("name", "pitch", "alt"), list(grid_cases()))
def test_detected_box_matches_the_rendered_target(name, pitch, alt):
    # The target on the centre row, as the gimbal keeps it (60 deg off vertical at -30).
    frame, truth = shot(OPTIONS[name], alt, pitch, 760.0, 360.0)
    assert_matches(DET.detect(frame), truth)


@settings(max_examples=25)
@given(
    alt=st.floats(2.0, 25.0),
    pitch=st.floats(-90.0, -30.0),
    u=st.floats(0.25, 0.75),
    v=st.floats(0.5, 0.75),
    yaw=st.floats(0.0, 360.0),
    heading=st.floats(0.0, 360.0),
    brightness=st.sampled_from([0.5, 0.8, 1.0, 1.2, 1.5]),
    noise=st.sampled_from([0.0, 4.0, 8.0]),
    blur=st.sampled_from([0.0, 0.8, 1.5]),
    quality=st.integers(50, 95),
    ground=st.sampled_from(["grass", "asphalt", "sand"]),
)
def test_detection_holds_over_random_views_and_conditions(
    alt, pitch, u, v, yaw, heading, brightness, noise, blur, quality, ground
):
    opts = RenderOptions(
        brightness=brightness, noise_std=noise, blur_sigma=blur, jpeg_quality=quality, ground=ground
    )
    frame, truth = shot(opts, alt, pitch, u * P.width, v * P.height, yaw, heading)
    assert_matches(DET.detect(frame), truth)


def test_box_is_tight_on_a_clean_close_view():
    frame, truth = shot(OPTIONS["clean-png"], 4.0, -80.0, 600.0, 400.0)
    det = DET.detect(frame)
    assert (det.xmin, det.ymin, det.xmax, det.ymax) == pytest.approx(truth, abs=1.0)
    assert det.confidence > 0.8


def test_detection_is_deterministic():
    frame, _ = shot(OPTIONS["everything-q50"], 12.0, -50.0, 640.0, 380.0)
    assert DET.detect(frame) == DET.detect(frame.copy())


@pytest.mark.parametrize("ground", ["grass", "asphalt", "sand"])
@pytest.mark.parametrize("brightness", [0.5, 1.5])
def test_not_found_on_empty_ground(ground, brightness):
    opts = RenderOptions(brightness=brightness, noise_std=8.0, jpeg_quality=50, ground=ground)
    rng = np.random.default_rng(3)
    for alt, pitch in ((2.0, -90.0), (10.0, -60.0), (30.0, -30.0), (5.0, -10.0)):
        frame = renderer(opts).render((7.0, 1.0, alt), 80.0, pitch, FAR_AWAY, rng)
        frame = decode_frame(*encode_frame(frame, 50))
        assert not DET.detect(frame).found


def test_not_found_when_the_red_square_is_painted_grey():
    frame, _ = shot(RenderOptions(noise_std=4.0, jpeg_quality=0), 6.0, -70.0, 640.0, 360.0)
    assert DET.detect(frame).found
    hsv = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    reddish = ((hsv[..., 0] <= 15) | (hsv[..., 0] >= 165)) & (hsv[..., 1] >= 25)
    painted = frame.copy()
    painted[reddish] = (188, 188, 188)
    det = DET.detect(painted)
    assert not det.found
    assert det == Detection.not_found()


def ground_frame() -> np.ndarray:
    return renderer(RenderOptions(ground="grass")).render(
        (0.0, 0.0, 10.0), 0.0, -90.0, FAR_AWAY, np.random.default_rng(0)
    )


RED = (36, 30, 200)


def test_not_found_on_a_red_blob_below_the_minimum_area():
    frame = ground_frame()
    cv2.rectangle(frame, (600, 300), (602, 302), RED, thickness=-1)  # 3 x 3 px
    assert not DET.detect(frame).found
    # The same blob at 7 x 7 px is big enough: size alone decided.
    cv2.rectangle(frame, (600, 300), (606, 306), RED, thickness=-1)
    assert DET.detect(frame).found


@pytest.mark.parametrize("angle", [0.0, 30.0, 90.0])
def test_not_found_on_a_long_thin_red_bar(angle):
    frame = ground_frame()
    rect = ((640.0, 360.0), (120.0, 12.0), angle)
    pts = cv2.boxPoints(rect).astype(np.int32)
    cv2.fillConvexPoly(frame, pts, RED)
    assert not DET.detect(frame).found


def test_not_found_on_an_l_shape():
    frame = ground_frame()
    cv2.rectangle(frame, (600, 300), (619, 379), RED, thickness=-1)
    cv2.rectangle(frame, (600, 360), (679, 379), RED, thickness=-1)
    assert not DET.detect(frame).found


def test_two_red_patches_with_ground_between_are_not_a_target():
    frame = ground_frame()
    cv2.rectangle(frame, (600, 300), (607, 339), RED, thickness=-1)
    cv2.rectangle(frame, (632, 300), (639, 339), RED, thickness=-1)
    assert not DET.detect(frame).found


def test_largest_plausible_square_wins_over_a_bar():
    frame = ground_frame()
    cv2.rectangle(frame, (100, 100), (399, 119), RED, thickness=-1)  # bigger, but a bar
    cv2.rectangle(frame, (700, 400), (739, 439), RED, thickness=-1)
    det = DET.detect(frame)
    # Within a pixel: the 3x3 mean blends the red edge with the grass around it.
    assert (det.xmin, det.ymin, det.xmax, det.ymax) == pytest.approx((700, 400, 740, 440), abs=1)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((720, 1280), np.uint8),
        np.zeros((720, 1280, 4), np.uint8),
        np.zeros((720, 1280, 3), np.float32),
        np.zeros((0, 1280, 3), np.uint8),
        [[0, 0, 0]],
    ],
)
def test_bad_frame_shapes_raise_a_hil_error(bad):
    with pytest.raises(FrameError, match=r"HsvDetector\.detect") as info:
        DET.detect(bad)
    assert isinstance(info.value, HilError)
    assert "(H, W, 3) uint8" in str(info.value)


def test_small_and_non_contiguous_frames_are_accepted():
    assert not DET.detect(np.zeros((5, 7, 3), np.uint8)).found
    frame, truth = shot(OPTIONS["clean-png"], 8.0, -90.0, 640.0, 360.0)
    assert_matches(DET.detect(frame[:, ::-1][:, ::-1]), truth)


def test_hsv_detector_is_a_detector():
    assert isinstance(DET, Detector)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("hue_low_max", 120),
        ("sat_min", 300),
        ("min_solidity", 1.5),
        ("downscale", 0),
        ("max_aspect", True),
    ],
)
def test_bad_parameters_raise(field, value):
    with pytest.raises(HsvParamsError, match=field):
        HsvParams(**{field: value})


def test_downscale_one_gives_the_same_box():
    frame, truth = shot(OPTIONS["dark-noisy-q50"], 10.0, -60.0, 640.0, 360.0)
    full = HsvDetector(HsvParams(downscale=1)).detect(frame)
    assert_matches(full, truth)
    assert full.xmin == pytest.approx(DET.detect(frame).xmin, abs=1.0)


@pytest.mark.parametrize(("ahead", "heading"), [(0.2, 0.0), (-0.22, 30.0), (0.18, 60.0)])
def test_a_rendered_target_cut_by_the_frame_border_completes_to_its_true_offset(ahead, heading):
    # Straight down from 0.9 m the helipad fills most of the frame's height; off
    # ahead or behind by ~20 cm, the top or bottom border cuts it and the box's
    # centre lies too near the image centre. Completed, it gives the true offset.
    pos, pitch = (0.0, 0.0, 0.9), -90.0
    plat = PlatformPose(ahead, 0.03, heading)
    frame = renderer(RenderOptions()).render(pos, 0.0, pitch, plat, np.random.default_rng(0))
    det = DET.detect(frame)
    assert det.found
    assert det.ymin <= 2.0 or det.ymax >= P.height - 2.0, det  # the border cuts it
    cut = BBox(det.xmin, det.ymin, det.xmax, det.ymax)
    raw = estimate_exact(cut, P, pitch, pos[2])
    whole = complete_cut_box(cut, P, 2.0, raw.omega_deg)
    assert whole is not None
    forward, right = relative_position(estimate_exact(whole, P, pitch, pos[2]))
    assert forward == pytest.approx(ahead, abs=0.02)
    assert right == pytest.approx(-0.03, abs=0.02)
    assert abs(relative_position(raw)[0] - ahead) > 0.04  # what completing fixes
