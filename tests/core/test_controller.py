import math
from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.core.camera import MAVIC_AIR_LIVE
from hil.core.command import (
    Action,
    ActionMapping,
    FlightControl,
    GimbalMode,
    VerticalMode,
    YawMode,
)
from hil.core.controller import (
    ControllerInput,
    ControllerParams,
    Phase,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.geometry import (
    BBox,
    complete_corner_box,
    complete_cut_box,
    complete_overfilled_box,
    estimate_linear,
    relative_position,
)
from hil.core.tracking import body_to_world, track_advance, track_offset
from hil.policy.baseline import BaselinePolicy

CAM = MAVIC_AIR_LIVE
PARAMS = ControllerParams(mapping=ActionMapping(horizontal_mps=0.5, vertical_mps=0.4))
MS = 1_000_000
CENTRE = BBox(620, 340, 660, 380)


BASELINE = BaselinePolicy()


def run(frames, params=PARAMS, act=BASELINE.act):
    state = initial_state()
    outs = []
    for t_ns, bbox, tel in frames:
        state, out = controller_step(state, ControllerInput(t_ns, bbox, tel), params, CAM, act)
        outs.append(out)
    return state, outs


def test_policy_forward_and_right_become_roll_and_pitch_by_the_dji_axis_swap():
    _, outs = run([(0, CENTRE, Telemetry(5.0, -60.0))], act=lambda obs: Action(forward=1, side=1))
    flight = outs[0].flight
    assert flight.roll == pytest.approx(0.5)
    assert flight.pitch == pytest.approx(0.5)
    assert outs[0].phase == Phase.TRACKING


def test_gimbal_is_pointed_at_omega_to_centre_the_target_vertically():
    above_centre = BBox(620, 100, 660, 140)
    _, outs = run([(0, above_centre, Telemetry(5.0, -60.0))])
    est = outs[0].estimate
    assert est is not None
    assert outs[0].gimbal.mode == GimbalMode.ABSOLUTE_ANGLE
    assert outs[0].gimbal.pitch == pytest.approx(est.omega_deg - 90.0)
    assert outs[0].gimbal.pitch > -60.0  # target above centre: raise the camera


def fly_lost(h, pitch, frames):
    """A sighting, then ``frames`` frames without one, the aircraft obeying each command:

    the heading of a yaw ANGLE command, the altitude of a vertical POSITION command and
    the gimbal's absolute angle are reached by the next frame, so the search sweeps
    on and climbs as it would in flight.
    """
    state = initial_state()
    state, _ = controller_step(
        state, ControllerInput(0, CENTRE, Telemetry(h, pitch)), PARAMS, CAM, BASELINE.act
    )
    height, yaw, gimbal = h, 0.0, pitch
    outs = []
    for k in range(1, frames + 1):
        tel = Telemetry(height, gimbal, yaw_deg=yaw)
        inputs = ControllerInput(k * 125 * MS, None, tel)
        state, out = controller_step(state, inputs, PARAMS, CAM, BASELINE.act)
        outs.append(out)
        if out.flight.yaw_mode == YawMode.ANGLE:
            yaw = out.flight.yaw
        if out.flight.vertical_mode == VerticalMode.POSITION:
            height = out.flight.vertical_throttle
        if out.gimbal.mode == GimbalMode.ABSOLUTE_ANGLE:
            gimbal = out.gimbal.pitch
    return outs


@given(h=st.floats(1.2, 30), pitch=st.floats(-90, -30), frames=st.integers(1, 200))
def test_a_lost_target_never_gives_horizontal_motion_and_the_climb_is_bounded(h, pitch, frames):
    outs = fly_lost(h, pitch, frames)
    ceiling = min(h + PARAMS.search_climb_m, PARAMS.search_ceiling_m)
    for out in outs:
        assert out.target_lost
        assert out.flight.roll == 0.0
        assert out.flight.pitch == 0.0
        if out.flight.vertical_mode == VerticalMode.POSITION:
            assert h < out.flight.vertical_throttle <= ceiling
        else:
            assert out.flight.vertical_throttle == 0.0
        if out.phase != Phase.SEARCH:
            assert (out.flight.yaw_mode, out.flight.yaw) == (YawMode.ANGULAR_VELOCITY, 0.0)


@pytest.mark.parametrize("h", [5.0, 20.0, 27.0])
def test_the_search_climbs_in_steps_to_the_bound_above_the_loss_height_and_no_higher(h):
    # Three sweeps at the three gimbal pitches, then a climb step, sweeps, another step...
    outs = fly_lost(h, -60.0, 400)
    climbs = [
        o.flight.vertical_throttle for o in outs if o.flight.vertical_mode == VerticalMode.POSITION
    ]
    bound = min(h + PARAMS.search_climb_m, PARAMS.search_ceiling_m)
    step = PARAMS.search.climb_step_m
    expected = [min(h + step * (i + 1), bound) for i in range(math.ceil((bound - h) / step))]
    assert climbs == pytest.approx(expected)
    assert all(
        o.phase == Phase.LOST_CLIMB for o in outs if o.flight.vertical_mode == VerticalMode.POSITION
    )


def test_lost_target_hovers_for_the_reacquire_window_then_sweeps():
    tel = Telemetry(5.0, -60.0)
    frames = [(0, CENTRE, tel)] + [(k * 125 * MS, None, tel) for k in range(1, 20)]
    _, outs = run(frames)
    hover_frames = [o for o in outs[1:] if o.phase == Phase.LOST_HOVER]
    sweep_frames = [o for o in outs[1:] if o.phase == Phase.SEARCH]
    assert hover_frames
    assert sweep_frames
    assert all(o.flight == FlightControl() for o in hover_frames)
    assert all(o.flight.yaw_mode == YawMode.ANGLE for o in sweep_frames)
    assert all(o.gimbal.pitch == PARAMS.search.pitches_deg[0] for o in sweep_frames)
    first_sweep = outs.index(sweep_frames[0])
    assert first_sweep * 125 * MS >= PARAMS.lost_hover_s * 1e9
    assert outs[first_sweep - 1].phase == Phase.LOST_HOVER


def test_reacquired_target_returns_to_tracking():
    tel = Telemetry(5.0, -60.0)
    _, outs = run([(0, CENTRE, tel), (125 * MS, None, tel), (250 * MS, CENTRE, tel)])
    assert [o.phase for o in outs] == [Phase.TRACKING, Phase.LOST_HOVER, Phase.TRACKING]


def test_final_stage_pauses_descends_commits_at_0_6_m_and_sets_the_land_flag_at_0_3_m():
    pause = int(PARAMS.final_pause_s * 1e9)
    frames = [
        (0, CENTRE, Telemetry(1.05, -90.0)),
        (pause // 2, CENTRE, Telemetry(1.05, -90.0)),
        (pause + 1, CENTRE, Telemetry(1.0, -90.0)),
        (pause + 125 * MS, CENTRE, Telemetry(0.8, -90.0)),
        (pause + 250 * MS, CENTRE, Telemetry(0.59, -90.0)),
        (pause + 375 * MS, CENTRE, Telemetry(0.45, -90.0)),
        (pause + 500 * MS, CENTRE, Telemetry(0.29, -90.0)),
    ]
    _, outs = run(frames)
    assert [o.phase for o in outs] == [
        Phase.FINAL_PAUSE,
        Phase.FINAL_PAUSE,
        Phase.FINAL_DESCENT,
        Phase.FINAL_DESCENT,
        Phase.LANDING,
        Phase.LANDING,
        Phase.LANDING,
    ]
    assert outs[0].flight.vertical_throttle == 0.0
    assert outs[2].flight.vertical_throttle == pytest.approx(-PARAMS.final_descent_mps)
    # Committed from 0.6 m, at the auto-landing's speed; the flag latches only below
    # the abort height.
    assert not any(o.flight.land for o in outs[:6])
    assert outs[4].flight.vertical_throttle == pytest.approx(-PARAMS.final_blind_descent_mps)
    assert outs[5].flight.vertical_throttle == pytest.approx(-PARAMS.final_blind_descent_mps)
    assert outs[6].flight.land
    # With the abort height at the land height the flag is set at the commit, as before.
    _, old = run(frames[:5], params=replace(PARAMS, abort_height_m=PARAMS.land_height_m))
    assert old[4].flight.land


PAUSE_NS = int(PARAMS.final_pause_s * 1e9)
WHOLE = BBox(390, 110, 890, 610)  # 500 px along u, uncut at 1 m: the target's extent


def _into_final_descent(height_m):
    """Three frames of a whole box: the final stage at 1.0 m, its pause, then
    ``FINAL_DESCENT`` at ``height_m`` (the next frame is due at ``PAUSE_NS + 125 ms``)."""
    return [
        (0, WHOLE, Telemetry(1.0, -90.0)),
        (PAUSE_NS // 2, WHOLE, Telemetry(1.0, -90.0)),
        (PAUSE_NS + 1, WHOLE, Telemetry(height_m, -90.0)),
    ]


def _committed(frames_low):
    """Fly to the commit (whole box at 1.0 m: extent 500 px at 1 m), then ``frames_low``."""
    frames = [*_into_final_descent(0.7), (PAUSE_NS + 125 * MS, CENTRE, Telemetry(0.59, -90.0))]
    return run(
        frames
        + [(PAUSE_NS + (250 + 125 * i) * MS, b, tel) for i, (b, tel) in enumerate(frames_low)]
    )


def test_a_platform_seen_leaving_a_corner_after_the_commit_aborts_above_the_abort_height():
    # The platform stopped under a committed descent: at 0.45 m its far edges show it
    # 0.3-0.4 m away, its completed centre outside the image (no corner box for the
    # estimate). Above abort_height_m the descent climbs back towards it; the flag
    # was never sent.
    low = Telemetry(0.45, -90.0)
    corner = BBox(0, 0, 300, 300)
    state, outs = _committed([(corner, low)])
    assert outs[-2].phase == Phase.LANDING
    out = outs[-1]
    assert out.phase == Phase.FINAL_DESCENT
    assert not out.flight.land
    assert out.flight.vertical_throttle == pytest.approx(PARAMS.final_descent_mps)
    assert state.recovering
    # It flies towards the far edges' reading: forward (up in the image), left.
    assert out.flight.roll > 0.0
    assert out.flight.pitch < 0.0
    # Below the abort height the same view is too late: the flag latches.
    _, late = _committed([(CENTRE, Telemetry(0.4, -90.0)), (corner, Telemetry(0.28, -90.0))])
    assert late[-1].phase == Phase.LANDING
    assert late[-1].flight.land


def test_a_box_overfilled_along_one_axis_after_the_commit_does_not_abort():
    # The white H splits the red square this low: a box over the whole height and
    # cut at one side is no far edge to climb after.
    _, outs = _committed([(BBox(0, 0, 300, 720), Telemetry(0.45, -90.0))])
    assert outs[-1].phase == Phase.LANDING
    assert outs[-1].flight.vertical_throttle == pytest.approx(-PARAMS.final_blind_descent_mps)


@given(vx=st.floats(-1.0, 1.0), vy=st.floats(-1.0, 1.0), yaw=st.floats(-180.0, 179.0))
def test_the_final_stage_damps_the_aircrafts_speed_over_a_still_centred_target(vx, vy, yaw):
    # The target straight below (offset 0), no platform velocity yet: what is left of
    # the command is the derivative term, -gain x damping x the relative velocity.
    tel = Telemetry(1.0, -90.0, yaw_deg=yaw, velocity_mps=(vx, vy))
    _, outs = run([(0, CENTRE, tel)])
    flight = outs[0].flight
    wx, wy = body_to_world((flight.roll, flight.pitch), yaw)
    gain = PARAMS.final_gain_per_s * PARAMS.final_damping_s
    assert outs[0].phase == Phase.FINAL_PAUSE
    assert wx == pytest.approx(-gain * vx, abs=1e-3)
    assert wy == pytest.approx(-gain * vy, abs=1e-3)
    _, undamped = run([(0, CENTRE, tel)], params=replace(PARAMS, final_damping_s=0.0))
    assert abs(undamped[0].flight.roll) < 1e-3
    assert abs(undamped[0].flight.pitch) < 1e-3


def test_the_final_stage_integrates_measured_offsets_only():
    # A seen target off to one side winds the integral; a frame whose box
    # overfills the frame (so the offset is the track's prediction) must not.
    off_side = BBox(800, 340, 840, 380)  # 0.15 m right at 1 m: within final_recover_m
    overfilled = BBox(0, 0, CAM.width, CAM.height)
    tel = Telemetry(1.0, -90.0)
    state, _ = run([(0, off_side, tel), (125 * MS, off_side, tel)])
    wound = state.offset_integral_ms
    assert abs(wound[1]) > 0.0
    after, _ = controller_step(
        state, ControllerInput(250 * MS, overfilled, tel), PARAMS, CAM, BASELINE.act
    )
    assert after.offset_integral_ms == wound


def test_the_final_stage_does_not_integrate_an_offset_beyond_the_recovery_radius():
    # 0.23 m right at 1 m: a transient (a platform that stopped), not the wind's
    # residual; wound in, it would hold a steady lag once the offset is closed.
    far_side = BBox(900, 340, 940, 380)
    tel = Telemetry(1.0, -90.0)
    state, outs = run([(0, far_side, tel), (125 * MS, far_side, tel)])
    assert outs[-1].estimate is not None
    assert relative_position(outs[-1].estimate)[1] > PARAMS.final_recover_m
    assert state.offset_integral_ms == (0.0, 0.0)
    wide, _ = run(
        [(0, far_side, tel), (125 * MS, far_side, tel)],
        params=replace(PARAMS, final_recover_m=0.5),
    )
    assert abs(wide.offset_integral_ms[1]) > 0.0


def test_final_stage_does_not_use_the_policy():
    def exploding_policy(obs):
        raise AssertionError("the network must not be used below 1.1 m")

    _, outs = run([(0, CENTRE, Telemetry(1.0, -90.0))], act=exploding_policy)
    assert outs[0].phase == Phase.FINAL_PAUSE


def test_landed_telemetry_gives_zero_commands():
    _, outs = run([(0, CENTRE, Telemetry(0.0, -90.0, landed=True))])
    assert outs[0].phase == Phase.LANDED
    assert outs[0].flight == replace(
        outs[0].flight, roll=0.0, pitch=0.0, yaw=0.0, vertical_throttle=0.0
    )


def test_an_unusable_bbox_counts_as_lost_and_is_flagged():
    _, outs = run([(0, BBox(700, 100, 600, 200), Telemetry(5.0, -60.0))])
    assert outs[0].bbox_rejected
    assert outs[0].target_lost


def paper_d2(box, h, gimbal_pitch):
    """Eqs. 1-7 by hand: the distance to the box's centre on the ground."""
    cx, cy = (box.xmin + box.xmax) / 2, (box.ymin + box.ymax) / 2
    theta = CAM.hfov_deg * (cx - CAM.width / 2) / CAM.width
    phi = CAM.vfov_deg * (CAM.height / 2 - cy) / CAM.height
    omega = phi + 90.0 + gimbal_pitch
    return h * math.tan(math.radians(omega)) / math.cos(math.radians(theta))


def test_platform_speed_is_eq_8_over_consecutive_frames():
    # The aircraft flies at 0.3 m/s east and 0.1 m/s north, heading 30° (CCW from east).
    vx, vy, yaw = 0.3, 0.1, 30.0
    tel = Telemetry(5.0, -60.0, yaw_deg=yaw, velocity_mps=(vx, vy))
    later = BBox(620, 330, 660, 370)  # the target moved away (higher in the image)
    _, outs = run([(0, CENTRE, tel), (125 * MS, later, tel)])
    assert outs[0].estimate is not None
    assert outs[1].estimate is not None
    assert outs[0].estimate.platform_speed_mps == 0.0  # one frame: no speed yet
    # Vp = (D2 - D1) / T + Vd, Vd the aircraft's forward speed.
    vd = vx * math.cos(math.radians(yaw)) + vy * math.sin(math.radians(yaw))
    d1, d2 = paper_d2(CENTRE, 5.0, -60.0), paper_d2(later, 5.0, -60.0)
    assert outs[1].estimate.platform_speed_mps == pytest.approx((d2 - d1) / 0.125 + vd)
    assert d2 > d1


def test_the_final_stage_takes_the_observed_drift_out_of_its_command():
    # The policy hovers (no branch), yet the aircraft reports 0.2 m/s east: that is
    # drift. At the handover the final stage asks for that much less.
    def hover(obs):
        return Action()

    def tel(h):
        return Telemetry(h, -90.0, velocity_mps=(0.2, 0.0))

    frames = [(k * 125 * MS, CENTRE, tel(5.0)) for k in range(40)]
    frames.append((40 * 125 * MS, CENTRE, tel(1.0)))
    _, compensated = run(frames, act=hover)
    _, plain = run(frames, params=replace(PARAMS, drift_gain=0.0), act=hover)
    assert compensated[-1].phase == Phase.FINAL_PAUSE
    assert all(o.flight.roll == 0.0 for o in compensated[:-1])
    # yaw 0: body forward (roll) is world +x, body right (pitch) is world -y.
    assert compensated[-1].flight.roll - plain[-1].flight.roll == pytest.approx(-0.2, abs=0.01)
    assert compensated[-1].flight.pitch == pytest.approx(plain[-1].flight.pitch, abs=1e-9)


def test_a_box_cut_by_the_border_is_measured_at_its_completed_centre():
    cut = BBox(540, 0, 740, 150)  # the top border cuts it: its centre is higher up
    raw = estimate_linear(cut, CAM, -90.0, 1.0)
    whole = complete_cut_box(cut, CAM, PARAMS.edge_margin_px, raw.omega_deg)
    assert whole is not None
    assert whole != cut
    state, outs = run([(0, cut, Telemetry(1.0, -90.0))])
    assert outs[0].estimate == estimate_linear(whole, CAM, -90.0, 1.0)
    assert outs[0].estimate.d1_m > raw.d1_m
    assert len(state.track.sightings) == 1
    overfilled, _ = run([(0, BBox(540, 0, 740, CAM.height), Telemetry(1.0, -90.0))])
    assert overfilled.track.sightings == ()


def test_the_final_descent_speeds_up_while_the_target_overfills_the_frame():
    pause = int(PARAMS.final_pause_s * 1e9)
    over = BBox(400, 0, 880, CAM.height)
    frames = [
        (0, CENTRE, Telemetry(1.0, -90.0)),
        (pause // 2, CENTRE, Telemetry(1.0, -90.0)),
        (pause + 1, CENTRE, Telemetry(0.9, -90.0)),
        (pause + 125 * MS, over, Telemetry(0.8, -90.0)),
        (pause + 250 * MS, CENTRE, Telemetry(0.75, -90.0)),
    ]
    _, outs = run(frames)
    assert [o.phase for o in outs[2:]] == [Phase.FINAL_DESCENT] * 3
    rates = [-o.flight.vertical_throttle for o in outs[2:]]
    assert rates == pytest.approx(
        [PARAMS.final_descent_mps, PARAMS.final_blind_descent_mps, PARAMS.final_descent_mps]
    )
    assert PARAMS.final_blind_descent_mps > PARAMS.final_descent_mps


def test_a_box_overfilling_along_v_still_measures_the_lateral_offset_from_u():
    tel = Telemetry(1.0, -90.0)
    # A platform drifting ahead and to the right, seen whole for 1 s (a track).
    seen = [
        (k * 125 * MS, BBox(600 + 2 * k, 320 - 3 * k, 680 + 2 * k, 400 - 3 * k), tel)
        for k in range(9)
    ]
    before, _ = run(seen)
    t = 9 * 125 * MS
    overfilled = BBox(650, 0, 950, CAM.height)  # v spans the frame, u holds it
    state, outs = controller_step(
        before, ControllerInput(t, overfilled, tel), PARAMS, CAM, BASELINE.act
    )
    assert outs.phase == Phase.FINAL_DESCENT
    assert len(state.track.sightings) == len(before.track.sightings) + 1
    t_s, x, y = state.track.sightings[-1]
    assert t_s == t
    ox, oy = state.track.odom
    predicted = track_offset(track_advance(before.track, t, (0.0, 0.0)), PARAMS.track_min_span_s)
    assert predicted is not None
    # yaw 0: forward is world +x, right is world -y.
    _, right = relative_position(estimate_linear(overfilled, CAM, -90.0, 1.0))
    assert x - ox == pytest.approx(predicted[0])  # forward: the track's prediction
    assert -(y - oy) == pytest.approx(right)  # right: measured
    assert abs(-(y - oy) - (-predicted[1])) > 0.05  # and not the prediction
    # Only the measured axis feeds the integral.
    assert state.offset_integral_ms[0] == before.offset_integral_ms[0]
    assert state.offset_integral_ms[1] != before.offset_integral_ms[1]
    # Cut along u as well (a corner of the frame): nothing is measured.
    corner = BBox(0, 0, 300, CAM.height)
    cut, _ = controller_step(before, ControllerInput(t, corner, tel), PARAMS, CAM, BASELINE.act)
    assert cut.track.sightings[-1][0] != t
    assert cut.offset_integral_ms == before.offset_integral_ms


@pytest.mark.parametrize("name", ["drift_lag_s", "drift_filter_s"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_impossible_drift_time_constants_are_refused(name, value):
    with pytest.raises(ValueError, match=name):
        ControllerParams(**{name: value})


def test_a_corner_cut_box_in_the_final_stage_is_measured_from_the_last_extent_and_climbs():
    before, outs = run(_into_final_descent(0.9))
    assert outs[-1].phase == Phase.FINAL_DESCENT
    assert before.extent_pxm == pytest.approx(500 * 0.9)
    t = PAUSE_NS + 125 * MS
    tel = Telemetry(0.9, -90.0)
    corner = BBox(0, 0, 350, 350)  # its far edges: the centre lies up and to the left
    state, out = controller_step(before, ControllerInput(t, corner, tel), PARAMS, CAM, BASELINE.act)
    assert state.track.sightings[-1][0] == t  # a sighting, measured
    omega = estimate_linear(corner, CAM, -90.0, 0.9).omega_deg
    done = complete_corner_box(corner, CAM, PARAMS.edge_margin_px, omega, 500.0)
    assert done is not None
    assert done.xmax - done.xmin < 500  # shrunk inside the image
    assert out.estimate is not None
    expected = estimate_linear(done, CAM, -90.0, 0.9)
    assert (out.estimate.d1_m, out.estimate.theta_deg) == (expected.d1_m, expected.theta_deg)
    # The target slides out of the low view: climb back instead of descending.
    assert out.flight.vertical_throttle == pytest.approx(PARAMS.final_descent_mps)
    # In TRACKING (or without an extent) a corner-cut box measures nothing.
    fresh, _ = run([(0, corner, Telemetry(0.9, -90.0))])
    assert fresh.track.sightings == ()


def test_a_corner_cut_box_at_the_land_height_climbs_back_instead_of_committing():
    # The land flag cannot be cancelled and the aircraft flies blind from it: a frame
    # at the land height that sees the platform leave a corner of the view must not
    # be the one that sets it.
    before, outs = run(_into_final_descent(0.7))
    assert outs[-1].phase == Phase.FINAL_DESCENT
    t = PAUSE_NS + 125 * MS
    low = Telemetry(PARAMS.land_height_m - 0.01, -90.0)
    corner = BBox(0, 0, 350, 350)
    state, out = controller_step(before, ControllerInput(t, corner, low), PARAMS, CAM, BASELINE.act)
    assert out.phase == Phase.FINAL_DESCENT
    assert not out.flight.land
    assert out.flight.vertical_throttle == pytest.approx(PARAMS.final_descent_mps)
    assert state.recovering
    assert state.phase_since_ns == before.phase_since_ns
    # The same height with the target centred commits as before (the flag itself
    # waits for the abort height).
    _, centred = controller_step(before, ControllerInput(t, CENTRE, low), PARAMS, CAM, BASELINE.act)
    assert centred.phase == Phase.LANDING
    assert centred.flight.vertical_throttle == pytest.approx(-PARAMS.final_blind_descent_mps)


def test_a_box_overfilling_along_v_is_measured_on_both_axes_at_the_masks_centre_row():
    tel = Telemetry(1.0, -90.0)
    seen = [(k * 125 * MS, CENTRE, tel) for k in range(9)]
    before, _ = run(seen)
    t = 9 * 125 * MS
    over = BBox(650, 0, 950, CAM.height)  # v spans the frame, u holds it
    row = 250.0  # the mask's side corners: ahead of the image centre
    state, out = controller_step(
        before, ControllerInput(t, over, tel, centre_row=row), PARAMS, CAM, BASELINE.act
    )
    raw = estimate_linear(over, CAM, -90.0, 1.0)
    whole = complete_overfilled_box(over, CAM, PARAMS.edge_margin_px, raw.omega_deg, row)
    assert whole is not None
    assert out.estimate == replace(
        estimate_linear(whole, CAM, -90.0, 1.0),
        platform_speed_mps=out.estimate.platform_speed_mps,
    )
    forward, right = relative_position(out.estimate)
    assert forward > 0.05  # measured ahead, where the box alone says nothing
    # Both axes measured: the sighting is the measurement, and the descent is the
    # measured one, not the blind one.
    _, x, y = state.track.sightings[-1]
    ox, oy = state.track.odom
    assert (x - ox, -(y - oy)) == pytest.approx((forward, right))
    blind, _ = controller_step(before, ControllerInput(t, over, tel), PARAMS, CAM, BASELINE.act)
    assert blind.track.sightings[-1][1] != pytest.approx(x)
