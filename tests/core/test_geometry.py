import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE, ground_point_of_pixel, project_points
from hil.core.errors import BBoxError
from hil.core.geometry import (
    BBox,
    complete_corner_box,
    complete_cut_box,
    complete_overfilled_box,
    estimate_exact,
    estimate_linear,
    far_edge_centre,
    linear_angle_error_deg,
    pixel_offset_m,
    platform_speed,
    relative_position,
    target_extent_px,
    uncut_axes,
)
from hil.core.tracking import body_to_world

CAM = MAVIC_AIR_LIVE
W, H = CAM.width, CAM.height


def box_at(u, v, half=2.0):
    return BBox(u - half, v - half, u + half, v + half)


@given(
    u=st.floats(3, W - 3),
    v=st.floats(3, H - 3),
    pitch=st.floats(-90, 0),
    yaw=st.floats(-180, 180),
    h=st.floats(0.5, 50),
)
def test_exact_model_recovers_distance_and_bearing_of_a_projected_ground_point(u, v, pitch, yaw, h):
    pos = (2.0, 7.0, h)
    ground = ground_point_of_pixel(CAM, pos, yaw, pitch, u, v)
    assume(ground is not None)
    gx, gy = ground
    uv, _ = project_points(CAM, pos, yaw, pitch, np.array([[gx, gy, 0.0]]))
    est = estimate_exact(box_at(uv[0, 0], uv[0, 1]), CAM, pitch, h)
    assume(est.omega_deg < 88.0)
    psi = math.radians(yaw)
    dx, dy = gx - pos[0], gy - pos[1]
    true_forward = dx * math.cos(psi) + dy * math.sin(psi)
    true_right = dx * math.sin(psi) - dy * math.cos(psi)
    forward, right = relative_position(est)
    dist = math.hypot(true_forward, true_right)
    tol = 1e-7 * max(1.0, dist)
    assert forward == pytest.approx(true_forward, abs=tol)
    assert right == pytest.approx(true_right, abs=tol)
    assert math.hypot(forward, right) == pytest.approx(dist, abs=tol)
    if dist > 1e-3:
        bearing = math.atan2(right, forward)
        assert math.atan2(true_right, true_forward) == pytest.approx(bearing, abs=1e-6)


@given(pitch=st.floats(-90, 0), h=st.floats(0.5, 50))
def test_linear_and_exact_models_agree_at_the_image_centre(pitch, h):
    box = box_at(W / 2, H / 2)
    lin = estimate_linear(box, CAM, pitch, h)
    ex = estimate_exact(box, CAM, pitch, h)
    assert lin == ex
    assert lin.theta_deg == 0.0
    assert lin.phi_deg == 0.0
    assert lin.omega_deg == pytest.approx(90.0 + pitch)
    assert lin.d1_m == pytest.approx(h * math.tan(math.radians(min(90.0 + pitch, 89.0))))


@given(
    u=st.floats(3, W - 3), v=st.floats(3, H - 3), pitch=st.floats(-90, -20), h=st.floats(0.5, 50)
)
def test_linear_angle_error_is_within_the_documented_bound(u, v, pitch, h):
    box = box_at(u, v)
    lin = estimate_linear(box, CAM, pitch, h)
    ex = estimate_exact(box, CAM, pitch, h)
    bound_h = linear_angle_error_deg(u - W / 2, W, CAM.hfov_deg)
    bound_v = linear_angle_error_deg(H / 2 - v, H, CAM.vfov_deg)
    assert abs(lin.theta_deg - ex.theta_deg) <= bound_h + 1e-9
    assert abs(lin.phi_deg - ex.phi_deg) <= bound_v + 1e-9
    assert abs(lin.omega_deg - ex.omega_deg) <= bound_v + 1e-9


def test_linear_angle_error_vanishes_at_centre_and_edge_and_peaks_as_documented():
    for fov, size in ((CAM.hfov_deg, W), (CAM.vfov_deg, H)):
        assert linear_angle_error_deg(0.0, size, fov) == 0.0
        assert linear_angle_error_deg(size / 2, size, fov) == pytest.approx(0.0, abs=1e-9)
    peak_h = max(linear_angle_error_deg(o, W, CAM.hfov_deg) for o in range(0, W // 2 + 1))
    peak_v = max(linear_angle_error_deg(o, H, CAM.vfov_deg) for o in range(0, H // 2 + 1))
    assert 1.9 < peak_h < 2.1
    assert 0.4 < peak_v < 0.5


@given(
    du=st.floats(5, W / 2 - 5),
    dv=st.floats(5, H / 2 - 5),
    pitch=st.floats(-80, -10),
    h=st.floats(0.5, 50),
    model=st.sampled_from([estimate_linear, estimate_exact]),
)
def test_signs_follow_left_right_and_above_below(du, dv, pitch, h, model):
    centre = model(box_at(W / 2, H / 2), CAM, pitch, h)
    right = model(box_at(W / 2 + du, H / 2), CAM, pitch, h)
    left = model(box_at(W / 2 - du, H / 2), CAM, pitch, h)
    above = model(box_at(W / 2, H / 2 - dv), CAM, pitch, h)
    below = model(box_at(W / 2, H / 2 + dv), CAM, pitch, h)
    assert right.theta_deg > 0 > left.theta_deg
    assert relative_position(right)[1] > 0 > relative_position(left)[1]
    assert above.phi_deg > 0 > below.phi_deg
    assert above.d1_m > centre.d1_m > below.d1_m


@given(
    u=st.floats(3, W - 3),
    v=st.floats(3, H - 3),
    pitch=st.floats(-90, 0),
    h=st.floats(0.5, 50),
    model=st.sampled_from([estimate_linear, estimate_exact]),
)
def test_d2_is_at_least_d1_and_both_are_non_negative_ahead(u, v, pitch, h, model):
    est = model(box_at(u, v), CAM, pitch, h)
    assume(est.omega_deg >= 0.0)
    assert est.d2_m >= est.d1_m >= 0.0


@given(
    d0=st.floats(1, 40),
    vp=st.floats(-3, 3),
    vd=st.floats(-3, 3),
    dt=st.floats(0.05, 2.0),
)
def test_platform_speed_matches_the_true_speed_for_constant_motion(d0, vp, vd, dt):
    d_later = d0 + (vp - vd) * dt
    assert platform_speed(d0, d_later, dt, vd) == pytest.approx(vp, abs=1e-9)


@pytest.mark.parametrize(
    ("box", "field"),
    [
        (BBox(100, 100, 100, 200), "xmax"),
        (BBox(100, 100, 90, 200), "xmax"),
        (BBox(100, 200, 150, 200), "ymax"),
        (BBox(-5, 100, 150, 200), "xmin"),
        (BBox(100, 100, 1300, 200), "xmax"),
        (BBox(100, 100, 150, 721), "ymax"),
        (BBox(float("nan"), 100, 150, 200), "xmin"),
        (BBox(100, float("inf"), 150, 200), "ymin"),
    ],
)
def test_a_degenerate_bbox_raises_an_error_naming_the_value(box, field):
    for model in (estimate_linear, estimate_exact):
        with pytest.raises(BBoxError) as info:
            model(box, CAM, -60.0, 5.0)
        assert info.value.field == field
        assert field in str(info.value)


def _clip(box):
    return BBox(max(0.0, box.xmin), max(0.0, box.ymin), min(W, box.xmax), min(H, box.ymax))


@given(
    cu=st.floats(40, W - 40),
    cv=st.floats(5, H - 5),
    extent=st.floats(60, 640),
    omega=st.floats(0, 60),
)
def test_a_box_cut_by_one_border_is_completed_to_the_square_targets_centre(cu, cv, extent, omega):
    # The whole target's box: extent along u, the foreshortened extent along v.
    ev = extent * CAM.fy / CAM.fx * math.cos(math.radians(omega))
    whole = BBox(cu - extent / 2, cv - ev / 2, cu + extent / 2, cv + ev / 2)
    assume(whole.xmin > 3 and whole.xmax < W - 3)  # u not cut
    assume((whole.ymin < -3) != (whole.ymax > H + 3))  # v cut on one side only
    done = complete_cut_box(_clip(whole), CAM, 2.0, omega)
    assert done is not None
    centre = ((done.xmin + done.xmax) / 2, (done.ymin + done.ymax) / 2)
    assert centre == pytest.approx((cu, cv), abs=1e-6)
    assert 0 <= done.xmin < done.xmax <= W
    assert 0 <= done.ymin < done.ymax <= H


@given(cv=st.floats(60, H - 60), extent=st.floats(100, 900))
def test_a_box_cut_along_u_takes_its_extent_from_v(cv, extent):
    ev = extent * CAM.fy / CAM.fx
    # Two thirds of it in the image, so its centre is too.
    whole = BBox(W - 2 * extent / 3, cv - ev / 2, W + extent / 3, cv + ev / 2)
    assume(whole.ymin > 3 and whole.ymax < H - 3)
    done = complete_cut_box(_clip(whole), CAM, 2.0, 0.0)
    assert done is not None
    assert (done.xmin + done.xmax) / 2 == pytest.approx((whole.xmin + whole.xmax) / 2)


def test_a_box_that_touches_no_border_is_returned_unchanged():
    box = BBox(300, 200, 500, 400)
    assert complete_cut_box(box, CAM, 2.0, 10.0) is box


@pytest.mark.parametrize(
    "box",
    [
        BBox(100, 0, 600, H),  # v cut on both sides: the target overfills the frame
        BBox(0, 100, W, 300),  # u cut on both sides
        BBox(0, 0, 300, 200),  # a corner: both axes cut, no extent is known
        BBox(W - 50, 100, W, 500),  # completed centre outside the image
    ],
)
def test_a_box_whose_centre_cannot_be_known_gives_none(box):
    assert complete_cut_box(box, CAM, 2.0, 0.0) is None


@pytest.mark.parametrize(
    ("box", "axes"),
    [
        (BBox(300, 200, 500, 400), (True, True)),
        (BBox(100, 0, 600, H), (True, False)),  # overfills along v: u still measures
        (BBox(0, 100, W, 300), (False, True)),
        (BBox(0, 0, 300, H), (False, False)),
        (BBox(300, 1, 500, 400), (True, False)),  # within the margin of the top border
    ],
)
def test_uncut_axes_say_along_which_axis_the_box_touches_no_border(box, axes):
    assert uncut_axes(box, CAM, 2.0) == axes


MARGIN_PX = 2.0


@given(
    xmin=st.floats(MARGIN_PX + 0.01, W - MARGIN_PX - 1.02),
    ymin=st.floats(MARGIN_PX + 0.01, H - MARGIN_PX - 1.02),
    du=st.floats(1, W),
    dv=st.floats(1, H),
    omega=st.floats(0, 60),
)
def test_a_box_uncut_along_both_axes_is_taken_whole(xmin, ymin, du, dv, omega):
    # Every drawn box clears the margin of all four borders, so each example checks.
    xmax = min(W - MARGIN_PX - 0.01, xmin + du)
    ymax = min(H - MARGIN_PX - 0.01, ymin + dv)
    box = BBox(xmin, ymin, xmax, ymax)
    assert uncut_axes(box, CAM, MARGIN_PX) == (True, True)
    assert complete_cut_box(box, CAM, MARGIN_PX, omega) is box


@given(
    corner=st.sampled_from([(0, 0), (0, 1), (1, 0), (1, 1)]),
    fu=st.floats(0.55, 0.95),
    fv=st.floats(0.55, 0.95),
    extent=st.floats(300, 1200),
    omega=st.floats(0, 30),
)
def test_a_box_cut_at_a_corner_is_completed_from_a_known_extent(corner, fu, fv, extent, omega):
    # The whole target's box sticks out of one corner; fu, fv of it inside the image
    # (more than half, so its centre is in the image too).
    ev = extent * CAM.fy / CAM.fx * math.cos(math.radians(omega))
    xmin = -extent * (1 - fu) if corner[0] == 0 else W - extent * fu
    ymin = -ev * (1 - fv) if corner[1] == 0 else H - ev * fv
    whole = BBox(xmin, ymin, xmin + extent, ymin + ev)
    # The far edges stay clear of the borders: one side of each axis is cut.
    assume(whole.xmax < W - 5 if corner[0] == 0 else whole.xmin > 5)
    assume(whole.ymax < H - 5 if corner[1] == 0 else whole.ymin > 5)
    cut = _clip(whole)
    assert complete_cut_box(cut, CAM, 2.0, omega) is None
    done = complete_corner_box(cut, CAM, 2.0, omega, extent)
    assert done is not None
    centre = ((done.xmin + done.xmax) / 2, (done.ymin + done.ymax) / 2)
    assert centre == pytest.approx((xmin + extent / 2, ymin + ev / 2), abs=1e-6)
    assert 0 <= done.xmin < done.xmax <= W
    assert 0 <= done.ymin < done.ymax <= H


@pytest.mark.parametrize(
    "box",
    [
        BBox(300, 200, 500, 400),  # not cut
        BBox(100, 0, 600, 400),  # one border only: complete_cut_box's case
        BBox(0, 0, W, 300),  # u cut on both sides
    ],
)
def test_only_a_box_cut_at_one_corner_is_completed_from_the_extent(box):
    assert complete_corner_box(box, CAM, 2.0, 0.0, 500.0) is None


def test_a_corner_box_whose_completed_centre_is_outside_the_image_gives_none():
    # Its far edges 100 px in: a 500 px target's centre lies 150 px outside.
    assert complete_corner_box(BBox(0, 0, 100, 100), CAM, 2.0, 0.0, 500.0) is None


def test_the_targets_extent_comes_from_an_uncut_axis():
    assert target_extent_px(BBox(300, 0, 700, H), CAM, 2.0, 0.0) == pytest.approx(400)
    v_per_u = CAM.fy / CAM.fx
    assert target_extent_px(BBox(0, 100, 300, 400), CAM, 2.0, 0.0) == pytest.approx(300 / v_per_u)
    assert target_extent_px(BBox(0, 0, 300, H), CAM, 2.0, 0.0) is None


@given(
    cu=st.floats(-400, W + 400),
    cv=st.floats(-400, H + 400),
    extent=st.floats(200, 1800),
    omega=st.floats(0, 30),
)
def test_far_edges_place_a_leaving_targets_centre_even_outside_the_image(cu, cv, extent, omega):
    # A box cut at a corner (or along one axis only) whose far edges lie inside:
    # the centre comes back exactly, wherever it lies.
    ev = extent * CAM.fy / CAM.fx * math.cos(math.radians(omega))
    whole = BBox(cu - extent / 2, cv - ev / 2, cu + extent / 2, cv + ev / 2)
    cut_u = (whole.xmin < -3, whole.xmax > W + 3)
    cut_v = (whole.ymin < -3, whole.ymax > H + 3)
    assume(not all(cut_u) and not all(cut_v))
    assume(all(3 < e < W - 3 for e, c in ((whole.xmin, cut_u[0]), (whole.xmax, cut_u[1])) if not c))
    assume(all(3 < e < H - 3 for e, c in ((whole.ymin, cut_v[0]), (whole.ymax, cut_v[1])) if not c))
    assume((whole.xmax > 0 and whole.xmin < W) and (whole.ymax > 0 and whole.ymin < H))
    got = far_edge_centre(_clip(whole), CAM, 2.0, omega, extent)
    assert got == pytest.approx((cu, cv), abs=1e-6)


def test_an_overfilled_axis_has_no_far_edge():
    assert far_edge_centre(BBox(0, 0, 300, H), CAM, 2.0, 0.0, 900.0) == (300.0 - 450.0, None)
    assert far_edge_centre(BBox(0, 0, W, H), CAM, 2.0, 0.0, 900.0) == (None, None)


@given(
    u=st.floats(-600, W + 600),
    v=st.floats(-300, H + 300),
    pitch=st.floats(-90, -60),
    h=st.floats(0.2, 5.0),
)
def test_a_pixels_ground_offset_is_the_pinhole_rays(u, v, pitch, h):
    ground = ground_point_of_pixel(CAM, (0.0, 0.0, h), 0.0, pitch, u, v)
    assume(ground is not None and math.hypot(*ground) < 50 * h)
    forward, right = pixel_offset_m((u, v), CAM, pitch, h)
    assert forward is not None
    assert right is not None
    assert body_to_world((forward, right), 0.0) == pytest.approx(ground, rel=1e-6, abs=1e-6)


@given(
    u=st.floats(300, W - 300),
    v=st.floats(20, H - 20),
    extent=st.floats(200, 560),
    omega=st.floats(0, 20),
    pitch=st.floats(-90, -80),
    h=st.floats(0.5, 1.2),
)
def test_a_box_overfilled_along_v_is_measured_at_the_masks_centre_row(
    u, v, extent, omega, pitch, h
):
    # The box spans v (no box completion can place it) while u holds it whole;
    # the mask's side corners say its row: the box about it is on the target.
    over = BBox(u - extent / 2, 0.0, u + extent / 2, float(H))
    assert complete_cut_box(over, CAM, 2.0, omega) is None
    done = complete_overfilled_box(over, CAM, 2.0, omega, v)
    assert done is not None
    assert ((done.xmin + done.xmax) / 2, (done.ymin + done.ymax) / 2) == pytest.approx((u, v))
    assert 0 <= done.ymin < done.ymax <= H
    ground = ground_point_of_pixel(CAM, (0.0, 0.0, h), 0.0, pitch, u, v)
    assert ground is not None
    got = relative_position(estimate_exact(done, CAM, pitch, h))
    assert body_to_world(got, 0.0) == pytest.approx(ground, rel=1e-6, abs=1e-6)


@pytest.mark.parametrize(
    ("box", "row"),
    [
        (BBox(400, 0, 800, H), None),  # no row from the mask
        (BBox(400, 0, 800, H), 0.0),  # a row on the border
        (BBox(400, 0, 800, H), float("nan")),
        (BBox(0, 0, 800, H), 300.0),  # u cut as well
        (BBox(400, 100, 800, H), 300.0),  # v cut at one side: complete_cut_box's
        (BBox(400, 100, 800, 600), 300.0),  # uncut: the box's own
    ],
)
def test_only_a_box_overfilled_along_v_alone_takes_the_masks_row(box, row):
    assert complete_overfilled_box(box, CAM, 2.0, 0.0, row) is None
