import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.camera import (
    MAVIC_AIR_4_3,
    MAVIC_AIR_LIVE,
    CameraProfile,
    camera_rotation,
    ground_homography,
    ground_point_of_pixel,
    profile_by_name,
    project_points,
)
from hil.core.errors import CameraProfileError


def test_mavic_air_live_view_has_the_documented_fields_of_view():
    assert MAVIC_AIR_LIVE.width == 1280
    assert MAVIC_AIR_LIVE.height == 720
    assert MAVIC_AIR_LIVE.hfov_deg == pytest.approx(72.5, abs=0.05)
    assert MAVIC_AIR_LIVE.vfov_deg == pytest.approx(44.8, abs=0.05)
    assert MAVIC_AIR_4_3.vfov_deg == pytest.approx(57.6, abs=0.1)


def test_square_pixels_give_equal_focal_lengths():
    assert MAVIC_AIR_LIVE.fx == pytest.approx(MAVIC_AIR_LIVE.fy, rel=1e-12)


def test_an_impossible_profile_is_rejected_with_the_field_named():
    with pytest.raises(CameraProfileError, match="hfov_deg"):
        CameraProfile("x", 640, 480, 0.0, 40.0)
    with pytest.raises(CameraProfileError, match="width"):
        CameraProfile("x", 4, 480, 60.0, 40.0)


def test_an_unknown_profile_name_lists_the_known_ones():
    with pytest.raises(CameraProfileError, match="mavic-air-live"):
        profile_by_name("gopro")


@given(yaw=st.floats(-360, 360), pitch=st.floats(-90, 0))
def test_camera_rotation_is_a_proper_rotation(yaw, pitch):
    rot = camera_rotation(yaw, pitch)
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0, abs=1e-12)


def test_straight_down_camera_sees_the_point_below_at_the_image_centre():
    uv, depth = project_points(
        MAVIC_AIR_LIVE, (3.0, -2.0, 10.0), 37.0, -90.0, np.array([[3.0, -2.0, 0.0]])
    )
    assert uv[0] == pytest.approx([640.0, 360.0])
    assert depth[0] == pytest.approx(10.0)


def test_top_of_a_nadir_image_is_the_uav_forward_direction():
    # Yaw 90 deg CCW from east = facing north: a point north of the UAV is above centre.
    uv, _ = project_points(
        MAVIC_AIR_LIVE, (0.0, 0.0, 10.0), 90.0, -90.0, np.array([[0.0, 2.0, 0.0]])
    )
    assert uv[0, 0] == pytest.approx(640.0)
    assert uv[0, 1] < 360.0


@given(
    u=st.floats(0, 1280),
    v=st.floats(0, 720),
    pitch=st.floats(-90, -5),
    yaw=st.floats(-180, 180),
    h=st.floats(0.5, 50),
)
def test_ground_point_of_pixel_projects_back_onto_that_pixel(u, v, pitch, yaw, h):
    pos = (1.5, -4.0, h)
    ground = ground_point_of_pixel(MAVIC_AIR_LIVE, pos, yaw, pitch, u, v)
    if ground is None:
        return
    uv, depth = project_points(
        MAVIC_AIR_LIVE, pos, yaw, pitch, np.array([[ground[0], ground[1], 0.0]])
    )
    assert depth[0] > 0
    assert uv[0] == pytest.approx([u, v], abs=1e-6 * max(1.0, math.hypot(ground[0], ground[1])))
    hom = ground_homography(MAVIC_AIR_LIVE, pos, yaw, pitch)
    p = hom @ np.array([ground[0], ground[1], 1.0])
    assert p[:2] / p[2] == pytest.approx([u, v], abs=1e-5 * max(1.0, abs(p[2])))
