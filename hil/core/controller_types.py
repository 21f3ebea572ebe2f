"""The landing controller's phases, constants, inputs, state and outputs.

The frozen records that `hil.core.controller.controller_step` reads and returns
(the phases themselves are described there); telemetry and phase readers
(logs, the simulator, the bridges) need only these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from hil.core.command import Action, ActionMapping, FlightControl, GimbalCommand
from hil.core.drift import DriftEstimate
from hil.core.geometry import BBox, TargetEstimate
from hil.core.observation import OBSERVATION_KINDS
from hil.core.search import SearchParams, SearchState
from hil.core.tracking import PlatformTrack, world_to_body

__all__ = [
    "ControllerInput",
    "ControllerOutput",
    "ControllerParams",
    "ControllerState",
    "Phase",
    "Telemetry",
    "initial_state",
]


class Phase(IntEnum):
    """Controller phase; the values are ``hil_msgs/msg/FlightControl`` PHASE_* constants."""

    TRACKING = 0
    LOST_HOVER = 1
    LOST_CLIMB = 2
    FINAL_PAUSE = 3
    FINAL_DESCENT = 4
    LANDING = 5
    LANDED = 6
    SEARCH = 7


@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Controller constants (the published code's where it has them).

    Attributes:
        mapping: Fixed velocities of the discrete branches.
        geometry: ``linear`` (the paper's eqs. 3-4) or ``exact`` (pinhole).
        final_height_m: Below this height the network is no longer used (1.1 m).
        land_height_m: The controller commits to touchdown at this height (0.6 m):
            below it the pad overfills the frame and the descent flies the
            track's prediction (`Phase.LANDING`).
        abort_height_m: The land flag is sent only below this height (0.3 m);
            above it a committed descent that sees the platform leave a corner
            of the view (a corner box measured over ``final_recover_m``) is
            aborted and climbs back, as a pilot's climb command aborts a DJI
            landing. At or above ``land_height_m`` the flag is sent at the
            commit, as before.
        final_pause_s: Pause at the start of the final stage.
        final_descent_mps: Descent speed of the final stage.
        final_blind_descent_mps: Its descent speed while the box does not measure
            both axes of the offset (the target overfills the frame): the
            auto-landing's 0.5 m/s.
        final_align_m: Horizontal offset within which the final stage descends.
        final_recover_m: A measured offset beyond this in the final stages climbs
            back towards ``final_height_m`` at ``final_descent_mps``: the target
            is sliding out of the low view.
        final_deadband_m: Dead band of the final stage's centring.
        lost_hover_s: The re-acquire window: hover this long after losing the
            target (or, at the start, without having seen it) before searching.
        search: The acquisition search's sweeps, climb steps and time limit.
        search_climb_m: Most the search climbs above the height of the loss.
        search_ceiling_m: Absolute ceiling of the search climb.
        final_gain_per_s: Proportional gain of the final-stage centring.
        final_integral_per_s2: Integral gain of the same.
        final_integral_limit_mps: Largest velocity the integral may add.
        final_damping_s: Derivative time of the final-stage centring: the offset is
            corrected as if it were ``offset - relative velocity x final_damping_s``
            (0.9 s, chosen on held-out render-free landings; docs/decisions.md).
        final_max_mps: Speed limit of the final stage's correction, relative to the
            platform's velocity (the command itself stays within DJI's limit).
        drift_lag_s: Nominal time constant of DJI's velocity loop, for the drift
            observer (`hil.core.drift`).
        drift_filter_s: Time constant of the drift observer's filter.
        drift_gain: Fraction of the observed drift the final stage subtracts from
            its command (0: none).
        track_window_s: Sightings this recent fit the platform's velocity.
        track_min_span_s: Least time the sightings must span for a velocity.
        edge_margin_px: A box edge within this many pixels of an image border is
            cut by it.
        observation: What the policy reads: ``paper`` (3) or ``extended`` (17, see
            `hil.core.observation`).
        tracking_feed_forward: In TRACKING, add the track's platform velocity to
            the policy's branches (their ±v becomes a correction around it) and
            descend only while the relative velocity is small. Set by what the
            policy declares (its ``feed_forward``; the baseline's is True); off
            for the neural policies, which were trained without it.
        descent_max_relative_mps: With the feed-forward, TRACKING holds height
            while the aircraft's ground velocity differs from the platform's by
            more than this.
        feed_forward_gain_per_s: With the feed-forward, a branch's speed is this
            times the offset along its axis ...
        feed_forward_min_mps: ... at least this, at most the branch's own speed.
        feed_forward_fade_mps: The feed-forward (and the descent gate) is off below
            the first platform speed, whole above the second, linear between.
        square_height_m: Below this height the aircraft yaws square to the
            helipad (`hil.core.final_stage.square_to_pad`), so that its
            axis-aligned box stays measurable lower; 0 (the default) turns it
            off: at 2 m it cost `glare-beside-turns` landings (docs/decisions.md).
        square_min_speed_mps: ... only while the track's platform speed is at
            least this: the pad's heading is the platform's direction of travel.
        square_step_deg: Largest heading change one frame commands (yaw ANGLE).
        landing_measure_m: The committed descent (`Phase.LANDING`) corrects its
            command (not the track) along each body axis that its box still
            places within this of the track's prediction (`hil.core.final_stage.landing_offset`); a
            reading further off is the white H's split or a platform leaving,
            which the abort reads. 0 flies the prediction alone.
        landing_edge_px: ... an axis cut at one border only where its far edge
            lies at least this far from that border (a sliver is no edge).
        landing_whole_frac: ... an uncut axis only where the box spans at least
            this fraction of the extent last measured whole.
    """

    mapping: ActionMapping = ActionMapping()
    geometry: str = "linear"
    final_height_m: float = 1.1
    land_height_m: float = 0.6
    abort_height_m: float = 0.3
    final_pause_s: float = 0.5
    final_descent_mps: float = 0.3
    final_blind_descent_mps: float = 0.5
    final_align_m: float = 0.08
    final_recover_m: float = 0.2
    final_deadband_m: float = 0.03
    lost_hover_s: float = 1.5
    search: SearchParams = SearchParams()
    search_climb_m: float = 6.0
    search_ceiling_m: float = 30.0
    final_gain_per_s: float = 1.0
    final_integral_per_s2: float = 0.4
    final_integral_limit_mps: float = 0.6
    final_damping_s: float = 0.9
    final_max_mps: float = 1.5
    drift_lag_s: float = 0.35
    drift_filter_s: float = 1.0
    drift_gain: float = 1.0
    track_window_s: float = 1.5
    track_min_span_s: float = 0.4
    edge_margin_px: float = 2.0
    observation: str = "paper"
    tracking_feed_forward: bool = False
    descent_max_relative_mps: float = 0.5
    feed_forward_gain_per_s: float = 1.0
    feed_forward_min_mps: float = 0.2
    feed_forward_fade_mps: tuple[float, float] = (0.5, 1.0)
    square_height_m: float = 0.0
    square_min_speed_mps: float = 0.3
    square_step_deg: float = 20.0
    landing_measure_m: float = 0.1
    landing_edge_px: float = 16.0
    landing_whole_frac: float = 0.9

    def __post_init__(self) -> None:
        if self.geometry not in ("linear", "exact"):
            raise ValueError(f"geometry={self.geometry!r}, expected 'linear' or 'exact'")
        for name in ("drift_lag_s", "drift_filter_s", "descent_max_relative_mps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r}, expected a number > 0")
        if not (math.isfinite(self.abort_height_m) and self.abort_height_m >= 0.0):
            raise ValueError(f"abort_height_m={self.abort_height_m!r}, expected a number >= 0")
        for name in ("landing_measure_m", "landing_edge_px", "landing_whole_frac"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}={value!r}, expected a number >= 0")
        if not (math.isfinite(self.square_height_m) and self.square_height_m >= 0.0):
            raise ValueError(f"square_height_m={self.square_height_m!r}, expected a number >= 0")
        if not (math.isfinite(self.square_step_deg) and 0.0 < self.square_step_deg <= 60.0):
            raise ValueError(f"square_step_deg={self.square_step_deg!r}, expected (0, 60]")
        lo, hi = self.feed_forward_fade_mps
        if not (0.0 <= lo < hi):
            raise ValueError(
                f"feed_forward_fade_mps={self.feed_forward_fade_mps!r}, expected 0 <= lo < hi"
            )
        if self.observation not in OBSERVATION_KINDS:
            raise ValueError(
                f"observation={self.observation!r}, expected one of {sorted(OBSERVATION_KINDS)}"
            )


@dataclass(frozen=True, slots=True)
class Telemetry:
    """What the aircraft reports at the frame's capture time.

    Attributes:
        height_m: Height of the camera above the platform surface.
        gimbal_pitch_deg: Gimbal pitch (DJI, -90 down).
        yaw_deg: Aircraft yaw, CCW from world +x.
        velocity_mps: Ground velocity, world (x, y).
        landed: Touchdown happened.
    """

    height_m: float
    gimbal_pitch_deg: float
    yaw_deg: float = 0.0
    velocity_mps: tuple[float, float] = (0.0, 0.0)
    landed: bool = False

    @property
    def forward_speed_mps(self) -> float:
        """Body-forward ground speed (Vd of eq. 8)."""
        return world_to_body(self.velocity_mps, self.yaw_deg)[0]


@dataclass(frozen=True, slots=True)
class ControllerInput:
    """One processed frame.

    Attributes:
        t_ns: Capture stamp of the frame (stream time).
        bbox: The detector's box, or None when nothing was found.
        telemetry: Aircraft state at capture.
        camera: False when there is no frame at all (the camera fell silent): the
            aircraft hovers and the search waits, since it cannot see.
        centre_row: The target centre's image row from the detector's colour
            mask (`hil.detect.protocol.Detection.centre_row`), or None: measures
            v where the box overfills the view along v
            (`hil.core.geometry.complete_overfilled_box`).
    """

    t_ns: int
    bbox: BBox | None
    telemetry: Telemetry
    camera: bool = True
    centre_row: float | None = None


@dataclass(frozen=True, slots=True)
class ControllerState:
    """What the controller remembers between frames."""

    phase: Phase = Phase.TRACKING
    phase_since_ns: int = 0
    lost_since_ns: int | None = None
    last_seen_height_m: float | None = None
    prev_d2_m: float | None = None
    prev_t_ns: int = 0
    track: PlatformTrack = PlatformTrack()
    offset_integral_ms: tuple[float, float] = (0.0, 0.0)
    drift: DriftEstimate = DriftEstimate()
    last_flight: FlightControl = FlightControl()
    last_action: Action | None = None
    last_theta_deg: float | None = None
    search: SearchState | None = None
    #: The target's whole extent along u times the height (pixel-metres), from the
    #: last box with an uncut axis: completes a corner-cut box in the final stages.
    extent_pxm: float | None = None
    #: The final stage climbs back: an offset over ``final_recover_m`` was measured
    #: from a corner-cut box, and it has not come back within it since.
    recovering: bool = False


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """The controller's decision for one frame.

    Attributes:
        flight: Virtual-stick command.
        gimbal: Gimbal command.
        estimate: Target estimate, or None when the target was not seen.
        action: The discrete branches that produced ``flight`` (None in phases
            that do not use them).
        phase: Phase after this frame.
        target_lost: The target was not seen on this frame (outside LANDING).
        bbox_rejected: The detector reported a box the geometry could not use.
    """

    flight: FlightControl
    gimbal: GimbalCommand
    estimate: TargetEstimate | None
    action: Action | None
    phase: Phase
    target_lost: bool
    bbox_rejected: bool = False


def initial_state(t_ns: int = 0) -> ControllerState:
    """The state before the first frame."""
    return ControllerState(
        phase_since_ns=t_ns, prev_t_ns=t_ns, track=PlatformTrack(t_ns), drift=DriftEstimate(t_ns)
    )
