"""The committed descent (`Phase.LANDING`) corrects the track from what its box still shows."""

from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.command import ActionMapping
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    Phase,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.final_stage import landing_offset
from hil.core.geometry import BBox
from hil.core.tracking import (
    PlatformTrack,
    track_add_sighting,
    track_advance,
    world_to_body,
)
from hil.policy.baseline import BaselinePolicy

CAM = MAVIC_AIR_LIVE
PARAMS = ControllerParams(mapping=ActionMapping(horizontal_mps=0.5, vertical_mps=0.4))
MS = 1_000_000
PAUSE_NS = int(PARAMS.final_pause_s * 1e9)
WHOLE = BBox(390, 110, 890, 610)  # 500 px along u, uncut: the target's extent
LOW = Telemetry(0.5, -90.0)
#: At the commit (0.59 m) the pad overfills v and spans 1000 px of u, so at 0.5 m
#: it spans 1000 x 0.59 / 0.5 = 1180 px: a box cut at the right border with its
#: far (left) edge at x0 places the centre at x0 + 590.
COMMIT = BBox(140, 0, 1140, 720)
HALF_PX = 1000 * 0.59 / 0.5 / 2


def _x0_for(right_m: float) -> int:
    """The far (left) edge that places the pad ``right_m`` to the right at 0.5 m."""
    return round(CAM.cx + right_m * CAM.fx / LOW.height_m - HALF_PX)


def _committed(low_box, params=PARAMS):
    """Whole boxes of a platform standing still below, the commit at 0.59 m, then one
    frame at 0.5 m with ``low_box``; returns the state and the last output."""
    frames = [
        (0, WHOLE, Telemetry(1.0, -90.0)),
        (PAUSE_NS // 2, WHOLE, Telemetry(1.0, -90.0)),
        (PAUSE_NS + 1, WHOLE, Telemetry(0.7, -90.0)),
        (PAUSE_NS + 125 * MS, COMMIT, Telemetry(0.59, -90.0)),
        (PAUSE_NS + 250 * MS, low_box, LOW),
    ]
    state = initial_state()
    out = None
    for t_ns, bbox, tel in frames:
        inputs = ControllerInput(t_ns, bbox, tel)
        state, out = controller_step(state, inputs, params, CAM, BaselinePolicy().act)
    assert out is not None
    return state, out


def test_a_far_edge_after_the_commit_corrects_the_lateral_command():
    # v overfilled, u cut at the right border: the left corner, 6 cm right of the
    # prediction (the platform was still, so the prediction is straight below).
    box = BBox(_x0_for(0.06), 0, 1280, 720)
    state, out = _committed(box)
    blind_state, blind = _committed(None)
    _, old = _committed(box, replace(PARAMS, landing_measure_m=0.0))
    assert out.phase == blind.phase == Phase.LANDING
    assert out.flight.vertical_throttle == pytest.approx(-PARAMS.final_blind_descent_mps)
    # Towards the right (DJI pitch), where before it flew the prediction alone.
    assert out.flight.pitch > blind.flight.pitch + 0.03
    assert old.flight == blind.flight
    # It corrects the command, not the track's fit.
    assert state.track.sightings == blind_state.track.sightings


@pytest.mark.parametrize(
    "box",
    [
        BBox(_x0_for(0.16), 0, 1280, 720),  # 16 cm off the prediction: a stop, or the H
        BBox(700, 0, 800, 720),  # uncut but a sixth of the extent: the H's split
        BBox(0, 0, 1280, 720),  # overfilled both ways: nothing to read
    ],
)
def test_a_reading_that_cannot_be_the_pad_leaves_the_prediction(box):
    _, out = _committed(box)
    _, blind = _committed(None)
    assert out.phase == Phase.LANDING
    assert out.flight == blind.flight


def _track_at(offset):
    track = track_advance(PlatformTrack(), 0, (0.0, 0.0))
    for k in range(6):
        track = track_advance(track, k * 125 * MS, (0.0, 0.0))
        track = track_add_sighting(track, offset, PARAMS.track_window_s)
    return track


@given(
    xmin=st.integers(0, 1279),
    width=st.integers(1, 1280),
    ymin=st.integers(0, 719),
    height=st.integers(1, 720),
    centre_row=st.none() | st.floats(0.0, 720.0),
    off=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    yaw=st.floats(-180.0, 179.0),
    extent=st.floats(100.0, 3000.0),
)
def test_a_committed_descent_measures_only_within_its_limit_of_the_prediction(
    xmin, width, ymin, height, centre_row, off, yaw, extent
):
    box = BBox(xmin, ymin, min(1280, xmin + width), min(720, ymin + height))
    tel = Telemetry(0.45, -90.0, yaw_deg=yaw)
    track = _track_at(off)
    measured, axes = landing_offset(box, centre_row, 0.0, extent, track, tel, CAM, PARAMS)
    if measured is None:
        assert axes == (False, False)
        return
    assert any(axes)
    got, want = world_to_body(measured, yaw), world_to_body(off, yaw)
    for axis in (0, 1):
        limit = PARAMS.landing_measure_m if axes[axis] else 0.0
        assert abs(got[axis] - want[axis]) <= limit + 1e-6
