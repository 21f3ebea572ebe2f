"""Closed-loop landings with rendered frames and the real HSV detector."""

import dataclasses

import pytest

from hil.core.controller import Phase
from hil.land import run_landing
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import UavStart, load_scenario

pytestmark = pytest.mark.slow


def test_different_seeds_fly_different_landings_with_different_digests():
    scenario = load_scenario("linear")
    a = run_landing(scenario, 1)
    b = run_landing(scenario, 2)
    assert a.inside_target
    assert b.inside_target
    assert a.digest != b.digest


def test_the_exact_geometry_model_also_lands_inside_the_target():
    result = run_landing(load_scenario("static"), 3, geometry="exact")
    assert result.geometry == "exact"
    assert result.inside_target


def test_jpeg_transport_is_decoded_by_the_pipeline_and_still_lands():
    scenario = load_scenario("static")
    jpeg = dataclasses.replace(scenario, render=RenderOptions(jpeg_quality=80))
    raw = run_landing(scenario, 4)
    compressed = run_landing(jpeg, 4)
    assert compressed.inside_target
    # The detector saw different pixels, so the output stream differs.
    assert compressed.digest != raw.digest


def test_a_target_out_of_view_gives_hover_then_a_bounded_climb_and_no_horizontal_motion():
    # Facing away from the platform, camera level: the target is never in view.
    scenario = dataclasses.replace(
        load_scenario("static"),
        uav=UavStart(
            start_m=(-5.0, 0.0, 6.0),
            yaw_deg=180.0,
            gimbal_pitch_deg=0.0,
            start_jitter_m=0.0,
            yaw_jitter_deg=0.0,
        ),
        timeout_s=12.0,
    )
    heights = []
    phases = []

    def watch(step, world):
        flight = step.output.flight
        assert step.output.target_lost
        assert (flight.roll, flight.pitch, flight.yaw) == (0.0, 0.0, 0.0)
        heights.append(world.state.uav.z)
        phases.append(step.output.phase)

    result = run_landing(scenario, 1, on_step=watch)
    assert not result.landed
    assert result.target_lost_frames == result.frames_processed > 0
    assert phases[0] == Phase.LOST_HOVER
    assert Phase.LOST_CLIMB in phases
    assert heights[0] == pytest.approx(6.0, abs=0.01)
    assert max(heights) <= 6.0 + 5.0 + 0.1  # search_climb_m above the start
    assert max(heights) > 7.0
