"""The detection model of the training environment, and its tie to the real detector."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hil.capture import SCENERY_SEED
from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel
from hil.core.geometry import BBox, validate_bbox
from hil.detect import HsvDetector
from hil.errors import HilError
from hil.learn.detection import (
    DRAWS_PER_BOX,
    DetectionModel,
    DetectionModelError,
    apply_detection_model,
)
from hil.learn.detection_config import (
    DEFAULT_DETECTION_MODEL_PATH,
    DetectionConfigError,
    format_detection_model,
    load_detection_model,
    parse_detection_model,
    write_detection_model,
)
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose, render_target_bbox

P = MAVIC_AIR_LIVE
W, H = P.width, P.height

#: A model that only adds Gaussian edge noise (no bias, rounding, misses or coarse pass).
PLAIN = DetectionModel(
    sigma_px=0.5,
    sigma_px_per_m=0.1,
    bias_px=0.0,
    bias_px_per_m=0.0,
    edge_corr=0.0,
    quantum_px=0.0,
    coarse_above_px=1e6,
    coarse_factor=1.0,
    min_box_px=0.0,
    miss_heights_m=(0.0,),
    miss_rates=(0.0,),
    aspect_points=(1.0,),
    aspect_miss_rates=(0.0,),
    truncated_aspects=(1.0,),
    truncated_miss_rates=(0.0,),
)
#: A box well inside the image, 40 x 30 px.
INSIDE = (600.0, 300.0, 640.0, 330.0)


def table(xs_min: float):
    """Strictly increasing x values with one probability each."""
    return st.lists(
        st.floats(xs_min, 40.0, allow_nan=False), min_size=1, max_size=6, unique=True
    ).flatmap(
        lambda xs: st.tuples(
            st.just(tuple(sorted(xs))),
            st.lists(st.floats(0.0, 1.0), min_size=len(xs), max_size=len(xs)).map(tuple),
        )
    )


@st.composite
def models(draw):
    heights, rates = draw(table(0.0))
    aspects, aspect_rates = draw(table(1.0))
    t_aspects, t_rates = draw(table(1.0))
    return DetectionModel(
        sigma_px=draw(st.floats(0.0, 5.0)),
        sigma_px_per_m=draw(st.floats(0.0, 0.5)),
        bias_px=draw(st.floats(-3.0, 3.0)),
        bias_px_per_m=draw(st.floats(-0.1, 0.1)),
        edge_corr=draw(st.floats(0.0, 1.0)),
        quantum_px=draw(st.sampled_from([0.0, 0.5, 1.0, 2.0])),
        coarse_above_px=draw(st.floats(1.0, 2000.0)),
        coarse_factor=draw(st.floats(1.0, 4.0)),
        min_box_px=draw(st.floats(0.0, 20.0)),
        miss_heights_m=heights,
        miss_rates=rates,
        aspect_points=aspects,
        aspect_miss_rates=aspect_rates,
        truncated_aspects=t_aspects,
        truncated_miss_rates=t_rates,
    )


@st.composite
def true_boxes(draw):
    """A true box as render_target_bbox gives it: clipped to the image, non-empty."""
    x0 = draw(st.floats(-300.0, W + 100.0))
    y0 = draw(st.floats(-300.0, H + 100.0))
    bw = draw(st.floats(0.5, 900.0))
    bh = draw(st.floats(0.5, 900.0))
    box = (max(0.0, x0), max(0.0, y0), min(float(W), x0 + bw), min(float(H), y0 + bh))
    if box[2] <= box[0] or box[3] <= box[1]:
        return None
    return box


seeds = st.integers(0, 2**32 - 1)
heights = st.floats(0.0, 40.0)


def _many(model, boxes, heights, rng, width, height):
    """The model over many boxes in turn (its draws per box, in order): boxes, found."""
    boxes = np.asarray(boxes, dtype=np.float64)
    hs = np.broadcast_to(np.asarray(heights, dtype=np.float64), (len(boxes),))
    out = np.zeros_like(boxes)
    found = np.zeros(len(boxes), np.bool_)
    for k, (row, h) in enumerate(zip(boxes.tolist(), hs.tolist(), strict=True)):
        box = None if any(math.isnan(v) for v in row) else tuple(row)
        got = apply_detection_model(model, box, h, rng, width, height)
        if got is not None:
            out[k] = (got.xmin, got.ymin, got.xmax, got.ymax)
            found[k] = True
    return out, found


# --- the model -----------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(models(), true_boxes(), heights, seeds)
def test_output_is_a_valid_box_inside_the_image_or_none(model, box, h, seed):
    out = apply_detection_model(model, box, h, np.random.default_rng(seed), W, H)
    if box is None:
        assert out is None
    if out is not None:
        assert isinstance(out, BBox)
        validate_bbox(out, P)  # finite, inside [0, W] x [0, H], xmin < xmax, ymin < ymax


@settings(max_examples=60, deadline=None)
@given(models(), heights, seeds)
def test_no_target_in_gives_no_detection_out(model, h, seed):
    assert apply_detection_model(model, None, h, np.random.default_rng(seed), W, H) is None


@settings(max_examples=60, deadline=None)
@given(models(), true_boxes(), heights, seeds)
def test_deterministic_for_a_seed_and_the_stream_advances_by_a_fixed_count(model, box, h, seed):
    a = np.random.default_rng(seed)
    b = np.random.default_rng(seed)
    assert apply_detection_model(model, box, h, a, W, H) == apply_detection_model(
        model, box, h, b, W, H
    )
    # Whatever the box (or none), the same draws were used: the streams stay aligned.
    c = np.random.default_rng(seed)
    apply_detection_model(model, None, h, c, W, H)
    assert a.random() == c.random()
    d = np.random.default_rng(seed)
    d.random(1)
    d.standard_normal((1, DRAWS_PER_BOX - 1))
    assert b.random() == d.random()


def test_noise_std_grows_with_height_as_the_model_says():
    rng = np.random.default_rng(3)
    n = 20000
    boxes = np.tile(INSIDE, (n, 1))
    stds = {}
    for h in (2.0, 10.0, 20.0):
        out, found = _many(PLAIN, boxes, np.full(n, h), rng, W, H)
        assert found.all()
        err = out - boxes
        stds[h] = float(np.std(err))
        assert stds[h] == pytest.approx(PLAIN.sigma_at(h), rel=0.03)
        assert abs(float(np.mean(err))) < 0.05 * PLAIN.sigma_at(h)
    assert stds[2.0] < stds[10.0] < stds[20.0]


@settings(max_examples=12, deadline=None)
@given(st.floats(0.0, 0.5), st.floats(0.0, 0.5), st.floats(0.5, 20.0), st.floats(0.5, 20.0))
def test_sampled_std_is_ordered_like_heights(sigma, slope, h1, h2):
    model = dataclasses.replace(PLAIN, sigma_px=sigma + 0.05, sigma_px_per_m=slope + 0.01)
    lo, hi = sorted((h1, h2))
    if hi - lo < 2.0:
        hi = lo + 2.0
    n = 6000
    boxes = np.tile((400.0, 200.0, 800.0, 500.0), (n, 1))
    rng = np.random.default_rng(0)
    e_lo = _many(model, boxes, np.full(n, lo), rng, W, H)[0] - boxes
    e_hi = _many(model, boxes, np.full(n, hi), rng, W, H)[0] - boxes
    assert np.std(e_hi) > np.std(e_lo)


@settings(max_examples=15, deadline=None)
@given(table(0.0), st.floats(-5.0, 45.0), seeds)
def test_miss_rate_follows_the_height_table(tab, h, seed):
    xs, rates = tab
    model = dataclasses.replace(
        PLAIN, sigma_px=0.0, sigma_px_per_m=0.0, miss_heights_m=xs, miss_rates=rates
    )
    n = 4000
    _, found = _many(
        model, np.tile(INSIDE, (n, 1)), np.full(n, h), np.random.default_rng(seed), W, H
    )
    expected = float(np.interp(max(h, 0.0), xs, rates))  # clamped at the ends
    tol = 5.0 * math.sqrt(max(expected * (1 - expected), 1e-4) / n) + 1e-3
    assert abs(float(np.mean(~found)) - expected) <= tol


def test_miss_rates_of_aspect_and_border_tables_combine():
    model = dataclasses.replace(
        PLAIN,
        miss_rates=(0.2,),
        aspect_points=(1.0, 3.0),
        aspect_miss_rates=(0.0, 0.5),
        truncated_aspects=(1.0,),
        truncated_miss_rates=(0.25,),
    )
    n = 20000
    rng = np.random.default_rng(11)
    cases = {
        INSIDE: 0.2 + 0.8 * 0.5 * (40 / 30 - 1) / 2,  # aspect 4/3
        (0.0, 300.0, 30.0, 330.0): 1 - 0.8 * 0.75,  # clipped, square
        (500.0, 300.0, 590.0, 330.0): 1 - 0.8 * 0.5,  # aspect 3
    }
    for box, expected in cases.items():
        _, found = _many(model, np.tile(box, (n, 1)), 5.0, rng, W, H)
        assert float(np.mean(~found)) == pytest.approx(expected, abs=0.015)


def test_small_boxes_are_never_detected():
    model = dataclasses.replace(PLAIN, min_box_px=6.0)
    n = 2000
    rng = np.random.default_rng(0)
    _, found = _many(model, np.tile((100.0, 100.0, 105.9, 200.0), (n, 1)), 5.0, rng, W, H)
    assert not found.any()
    _, found = _many(model, np.tile((100.0, 100.0, 106.0, 200.0), (n, 1)), 5.0, rng, W, H)
    assert found.all()


def test_clipped_edges_stay_on_the_border_and_the_rest_move():
    box = (0.0, 100.0, 50.0, float(H))
    rng = np.random.default_rng(1)
    out, found = _many(PLAIN, np.tile(box, (500, 1)), 5.0, rng, W, H)
    assert found.all()
    assert (out[:, 0] == 0.0).all()
    assert (out[:, 3] == H).all()
    assert np.std(out[:, 1]) > 0.5
    assert np.std(out[:, 2]) > 0.5


def test_rounding_bias_and_coarse_pass():
    model = dataclasses.replace(
        PLAIN,
        sigma_px=0.0,
        sigma_px_per_m=0.0,
        bias_px=0.4,
        quantum_px=1.0,
        coarse_above_px=256.0,
        coarse_factor=2.0,
    )
    rng = np.random.default_rng(0)
    fine = apply_detection_model(model, (100.3, 100.0, 300.0, 200.7), 3.0, rng, W, H)
    # Edges moved in by 0.4: 100.7 -> 101, 100.4 -> 100, 299.6 -> 300, 200.3 -> 200.
    assert fine == BBox(101.0, 100.0, 300.0, 200.0)
    # Longer than 256 px: bias 0.8 and a 2 px grid.
    coarse = apply_detection_model(model, (100.3, 100.0, 400.0, 200.7), 3.0, rng, W, H)
    assert coarse == BBox(102.0, 100.0, 400.0, 200.0)


def test_edge_correlation_steadies_the_centre():
    n = 20000
    boxes = np.tile(INSIDE, (n, 1))
    rng = np.random.default_rng(5)
    centre_std = {}
    for rho in (0.0, 0.9):
        model = dataclasses.replace(PLAIN, edge_corr=rho, sigma_px_per_m=0.0, sigma_px=1.0)
        out, _ = _many(model, boxes, 0.0, rng, W, H)
        cx = 0.5 * (out[:, 0] + out[:, 2]) - 620.0
        centre_std[rho] = float(np.std(cx))
        assert float(np.std(out[:, 0] - boxes[:, 0])) == pytest.approx(1.0, rel=0.03)
        # Centre = (e_min - e_max) / 2 with inward errors correlated rho.
        assert centre_std[rho] == pytest.approx(math.sqrt((1 - rho) / 2), rel=0.04)


def test_scalar_rejects_bad_input():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="4"):
        apply_detection_model(PLAIN, (1.0, 2.0, 3.0), 1.0, rng, W, H)
    with pytest.raises(ValueError, match="image size"):
        apply_detection_model(PLAIN, INSIDE, 1.0, rng, 0, H)
    assert apply_detection_model(PLAIN, (1.0, math.nan, 3.0, 4.0), 1.0, rng, W, H) is None
    assert apply_detection_model(PLAIN, INSIDE, math.nan, rng, W, H) is None


def test_model_module_is_pure():
    import ast

    import hil.learn.detection as module

    tree = ast.parse(Path(module.__file__).read_text())
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module]
        for name in names:
            assert name in {"__future__", "bisect", "itertools", "math", "dataclasses"} or (
                name.split(".")[0] == "numpy" or name.startswith(("hil.core", "hil.errors"))
            ), name
    assert "open(" not in Path(module.__file__).read_text()


# --- values --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("sigma_px", -0.1),
        ("sigma_px", math.nan),
        ("sigma_px_per_m", -1.0),
        ("edge_corr", 1.5),
        ("quantum_px", math.inf),
        ("coarse_factor", 0.5),
        ("min_box_px", True),
        ("miss_rates", (0.5, 1.2)),
        ("miss_rates", (0.5,)),
        ("miss_heights_m", (3.0, 3.0)),
        ("miss_heights_m", ()),
        ("aspect_points", (0.5, 2.0)),
        ("truncated_miss_rates", "0.1"),
    ],
)
def test_impossible_values_name_the_field(field, value):
    base = dataclasses.replace(PLAIN, miss_heights_m=(1.0, 2.0), miss_rates=(0.0, 0.1))
    with pytest.raises(DetectionModelError) as info:
        dataclasses.replace(base, **{field: value})
    assert info.value.field == field
    assert isinstance(info.value, HilError)


# --- files ---------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(models())
def test_toml_round_trip(model):
    assert parse_detection_model(format_detection_model(model, "a header\nof two lines")) == model


def test_write_and_load(tmp_path):
    path = tmp_path / "m.toml"
    write_detection_model(PLAIN, path, "test model")
    assert path.read_text().startswith("# test model\n")
    assert load_detection_model(path) == PLAIN


def test_shipped_model_loads_and_is_calibrated():
    assert DEFAULT_DETECTION_MODEL_PATH.name == "detection_model.toml"
    model = load_detection_model()
    assert model == load_detection_model(DEFAULT_DETECTION_MODEL_PATH)
    text = DEFAULT_DETECTION_MODEL_PATH.read_text()
    assert "tools/calibrate_detection.py" in text
    assert model.quantum_px == 1.0
    assert 0.0 < model.sigma_at(10.0) < 2.0


def _good_text():
    return format_detection_model(PLAIN)


@pytest.mark.parametrize(
    ("edit", "key", "expected"),
    [
        (
            lambda t: t.replace("edge_corr = 0.0", "edge_corr = 2.0"),
            "[detection] edge_corr",
            "[0, 1]",
        ),
        (lambda t: t + "colour = 'red'\n", "[detection] colour", "unknown key 'colour'"),
        (lambda t: t.replace("sigma_px = 0.5\n", ""), "[detection] sigma_px", "no such key"),
        (lambda t: t + "[extra]\na = 1\n", "[extra]", "unknown '[extra]'"),
        (lambda t: "top = 1\n" + t, "top", "unknown 'top'"),
        (lambda t: t.replace("[detection]", "[detector]"), "[detector]", "unknown"),
        (lambda t: "", "[detection]", "no such table"),
        (
            lambda t: t.replace("min_box_px = 0.0", "min_box_px = 'big'"),
            "[detection] min_box_px",
            "'big'",
        ),
        (
            lambda t: t.replace("\nmiss_rates = [0.0]", "\nmiss_rates = [0.0, 0.1]"),
            "[detection] miss_rates",
            "one per miss_heights_m",
        ),
        (
            lambda t: t.replace("miss_heights_m = [0.0]", "miss_heights_m = []"),
            "[detection] miss_heights_m",
            "non-empty",
        ),
        (lambda t: t.replace("bias_px = 0.0", "bias_px = true"), "[detection] bias_px", "True"),
        (lambda t: t.replace("bias_px = 0.0", "bias_px = "), "line ", "valid TOML"),
    ],
)
def test_bad_file_gives_one_line_error_naming_file_and_key(tmp_path, edit, key, expected):
    path = tmp_path / "bad.toml"
    path.write_text(edit(_good_text()))
    with pytest.raises(DetectionConfigError) as info:
        load_detection_model(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"detection model {path}: {key}")
    assert expected in message
    assert isinstance(info.value, HilError)


def test_missing_file_and_bad_bytes(tmp_path):
    with pytest.raises(DetectionConfigError, match="no such file"):
        load_detection_model(tmp_path / "none.toml")
    with pytest.raises(DetectionConfigError, match="a directory"):
        load_detection_model(tmp_path)
    bad = tmp_path / "bin.toml"
    bad.write_bytes(b"\xff\xfe[detection]")
    with pytest.raises(DetectionConfigError, match="UTF-8"):
        load_detection_model(bad)


# --- the tie to the real detector ----------------------------------------------------

#: (height m, gimbal pitch, target centre u, v, yaw, platform heading, ground)
VIEWS = [
    (2.5, -90.0, 640.0, 360.0, 10.0, 35.0, "grass"),
    (4.0, -70.0, 500.0, 400.0, 100.0, 0.0, "asphalt"),
    (6.0, -60.0, 700.0, 330.0, 200.0, 80.0, "grass"),
    (8.0, -55.0, 900.0, 380.0, 300.0, 15.0, "sand"),
    (11.0, -65.0, 300.0, 350.0, 45.0, 60.0, "asphalt"),
    (14.0, -75.0, 640.0, 300.0, 135.0, 5.0, "sand"),
    (17.0, -70.0, 1000.0, 420.0, 250.0, 45.0, "grass"),
    (20.0, -70.0, 640.0, 360.0, 0.0, 20.0, "sand"),
]


def test_hsv_detector_error_lies_within_four_sigma_of_the_model():
    model = load_detection_model()
    detector = HsvDetector()
    rng = np.random.default_rng(0)
    renderers: dict[str, Renderer] = {}
    for h, pitch, u, v, yaw, heading, ground in VIEWS:
        if ground not in renderers:
            renderers[ground] = Renderer(P, RenderOptions(ground=ground), SCENERY_SEED)
        pos = (3.0, -7.0, h)
        g = ground_point_of_pixel(P, pos, yaw, pitch, u, v)
        assert g is not None
        platform = PlatformPose(g[0], g[1], heading)
        truth = render_target_bbox(P, pos, yaw, pitch, platform)
        assert truth is not None
        det = detector.detect(renderers[ground].render(pos, yaw, pitch, platform, rng))
        assert det.found, (h, truth)  # the model misses these with probability ~0
        long = max(truth[2] - truth[0], truth[3] - truth[1])
        scale = model.coarse_factor if long > model.coarse_above_px else 1.0
        # Edge std: the model's noise plus its rounding to the detector's grid.
        sd = scale * math.sqrt(model.sigma_at(h) ** 2 + model.quantum_px**2 / 12.0)
        inward = np.array([det.xmin, det.ymin, det.xmax, det.ymax]) - np.array(truth)
        inward *= np.array([1.0, 1.0, -1.0, -1.0])
        assert np.all(np.abs(inward - scale * model.bias_at(h)) <= 4.0 * sd), (h, truth, inward)
