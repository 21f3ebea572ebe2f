"""Closed-loop landings with rendered frames and the real default detector (fused)."""

import dataclasses
import math
from pathlib import Path

import pytest

from hil.core.controller import Phase
from hil.land import run_landing
from hil.sim.scenario import UavStart, load_scenario

pytestmark = pytest.mark.slow


#: A short complete landing (2.2 m start): for properties that hold for any scenario.
FIXTURE = str(Path(__file__).resolve().parent.parent / "fixtures/scenarios/fixture-landing.toml")


def test_different_seeds_fly_different_landings_with_different_digests():
    scenario = load_scenario(FIXTURE)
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
    scenario = load_scenario(FIXTURE)
    raw_scene = dataclasses.replace(
        scenario, render=dataclasses.replace(scenario.render, jpeg_quality=0)
    )
    jpeg = dataclasses.replace(
        scenario, render=dataclasses.replace(scenario.render, jpeg_quality=80)
    )
    raw = run_landing(raw_scene, 4)
    compressed = run_landing(jpeg, 4)
    assert raw.inside_target
    assert compressed.inside_target
    # The detector saw different pixels, so the output stream differs.
    assert compressed.digest != raw.digest


def test_a_target_behind_the_aircraft_is_found_by_the_search_and_landed_on():
    # Facing away from the platform, camera level: the target is not in view.
    scenario = dataclasses.replace(
        load_scenario("static"),
        uav=UavStart(
            start_m=(-5.0, 0.0, 6.0),
            yaw_deg=180.0,
            gimbal_pitch_deg=0.0,
            start_jitter_m=0.0,
            yaw_jitter_deg=0.0,
        ),
        timeout_s=40.0,
    )
    before = []  # (phase, flight, uav) until the first sighting

    def watch(step, world):
        if not before or before[-1][0] != Phase.TRACKING:
            before.append((step.output.phase, step.output.flight, world.state.uav))

    result = run_landing(scenario, 1, on_step=watch)
    assert result.inside_target, result
    phases = [p for p, _, _ in before]
    assert phases[0] == Phase.LOST_HOVER
    assert Phase.SEARCH in phases
    assert phases[-1] == Phase.TRACKING
    for _phase, flight, uav in before[:-1]:
        # Not seen: no horizontal command and no drift from the start.
        assert (flight.roll, flight.pitch) == (0.0, 0.0)
        assert math.hypot(uav.x + 5.0, uav.y) < 0.05
        assert uav.z == pytest.approx(6.0, abs=0.05)
    turned = abs(before[-1][2].yaw_deg - 180.0)
    assert 90.0 < turned < 270.0  # it turned round to face the platform
