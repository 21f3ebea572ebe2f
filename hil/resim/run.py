"""Re-fly a log closed loop: reconstruct its day, write it as a scenario, fly it.

``hil resim LOG`` (docs/field-logs.md, "Re-simulation"):

1. read the log: a hil log (`hil.resim.logdata`), or a field log through a topic
   map (``--topic-map``, `hil.resim.fieldlog`: the aircraft from its position or
   integrated velocity, the detections recorded or run over its frames);
2. reconstruct the platform's track (`hil.resim.track`) from the detections, or from
   ``--platform-topic``; estimate the wind (`hil.resim.wind`);
3. write the scenario: time 0 is the log's first aircraft state; the frame is the
   log's world frame shifted so the platform is at the origin at time 0 (as in every
   scenario); ``[platform] motion = "path"`` with the track (every processed frame of
   the tracked span; before and after it the platform goes straight on at the end
   velocity); the aircraft at the first state's position (relative to the
   platform), altitude, yaw, gimbal pitch and velocity (``[uav]
   start_velocity_mps``: a log that starts mid-flight keeps its speed), without
   jitter; the
   estimated wind; the log's camera profile; the default scene (the log's images
   are not re-used); a timeout of twice the log's span, at least 60 s;
4. fly it with the current release (`hil.land.run_landing`) and report it beside the
   logged landing.

The logged landing's touchdown is the last logged state carried down to the ground
at its vertical speed (at most 1 s on, and only when the land flag has latched or the
aircraft is within 1 m of the ground); the platform there is the simulator's truth
when the log has it, else the reconstructed track; the result says which.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil import topics
from hil.core.camera import MAVIC_AIR_LIVE, PROFILES
from hil.detect.protocol import Detector
from hil.policy.protocol import Policy
from hil.record import PLATFORM_TRUTH
from hil.resim.errors import ResimError
from hil.resim.logdata import LogData, Sources, read_log
from hil.resim.track import Track, TrackParams, reconstruct, sightings_to_points
from hil.resim.wind import WindEstimate, estimate_wind
from hil.results import LandingResult
from hil.sim.platform import TARGET_SIZE_M, PlatformParams
from hil.sim.scenario import SCENARIO_BOUNDS, Scenario, UavStart, scenario_toml
from hil.sim.wind import WindParams

__all__ = ["MIN_POINTS", "LoggedLanding", "ResimResult", "resim"]

#: The fewest ground points (or pose samples) a track is made from.
MIN_POINTS = 10
#: The most points a written path holds (`SCENARIO_BOUNDS`): longer tracks are thinned.
_MAX_PATH = int(SCENARIO_BOUNDS["[platform] path_m count"].hi)


@dataclass(frozen=True, slots=True)
class LoggedLanding:
    """The landing the log recorded.

    Attributes:
        landed: The log reaches the ground (or ends within 1 s of it).
        inside_target: Within the 60x60 cm target.
        deviation_m: Distance from the platform centre at touchdown, m.
        dx_m: Along the platform's heading, m.
        dy_m: To its left, m.
        time_s: Touchdown, s after the first state.
        platform_from: ``truth`` (the simulator's `PLATFORM_TRUTH`) or ``track``.
    """

    landed: bool
    inside_target: bool
    deviation_m: float
    dx_m: float
    dy_m: float
    time_s: float
    platform_from: str


@dataclass(slots=True)
class ResimResult:
    """What ``hil resim`` reports (``--json``: docs/json.md, ``hil-resim``).

    Attributes:
        log: The log.
        source: ``detections`` or ``platform_topic``.
        track: The reconstructed track.
        rms_m: Its RMS error against the truth over the tracked span (None: no truth).
        max_m: Its largest error there.
        wind: The wind estimate (None: no usable interval; no wind written).
        logged: The logged landing.
        reflown: The re-flight.
        scenario: The scenario flown.
        scenario_path: Where it was written (``-o``), or None.
        notes: What was assumed.
        sources: Where the aircraft's place and the detections came from.
    """

    log: str
    source: str
    track: Track
    rms_m: float | None
    max_m: float | None
    wind: WindEstimate | None
    logged: LoggedLanding
    reflown: LandingResult
    scenario: Scenario
    scenario_path: str | None = None
    notes: list[str] = field(default_factory=list)
    sources: Sources = field(default_factory=Sources)

    @property
    def verdict(self) -> str:
        """One line: would this release have landed on that day's path?"""
        r = self.reflown
        if not r.landed:
            now = f"no: did not land within {r.time_s:.1f} s"
        elif r.inside_target:
            now = f"yes: inside the target, {100 * r.deviation_m:.1f} cm off"
        else:
            now = f"no: landed {100 * r.deviation_m:.1f} cm off, outside the target"
        g = self.logged
        if not g.landed:
            then = "the log did not land"
        else:
            where = "inside" if g.inside_target else "outside"
            then = f"the log landed {where}, {100 * g.deviation_m:.1f} cm off"
        return f"{now} ({then})"

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (the ``hil-resim`` format's body)."""
        t = self.track
        w = self.wind
        return {
            "log": self.log,
            "reconstruction": {
                "source": self.source,
                "points": t.points,
                "outliers": t.outliers,
                "cut": t.cut,
                "unseen": t.unseen,
                "tracked_span_s": t.span_s,
                "rms_m": self.rms_m,
                "max_m": self.max_m,
                "truth": self.rms_m is not None,
                **self.sources.to_json(),
            },
            "wind": None
            if w is None
            else {
                "mean_mps": list(w.mean_mps),
                "gust_mps": w.gust_mps,
                "gust_tau_s": w.gust_tau_s,
                "scatter_mps": w.scatter_mps,
                "noise_mps": w.noise_mps,
                "intervals": w.intervals,
                "skipped": w.skipped,
            },
            "logged": _finite(dataclasses.asdict(self.logged)),
            "reflown": _finite(
                {
                    k: v
                    for k, v in self.reflown.to_json().items()
                    if k not in ("format", "format_version", "version", "scenario", "seed")
                }
            ),
            "policy": self.reflown.policy,
            "detector": self.reflown.detector,
            "geometry": self.reflown.geometry,
            "seed": self.reflown.seed,
            "scenario": self.scenario_path,
            "start_velocity_mps": list(self.scenario.uav.start_velocity_mps),
            "verdict": self.verdict,
            "notes": self.notes,
        }


def _finite(d: dict[str, Any]) -> dict[str, Any]:
    """NaN (no touchdown) as null."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _track_of(data: LogData, platform_topic: str | None, params: TrackParams) -> Track:
    if platform_topic is not None:
        points = {t: (x, y) for t, x, y in data.platform_poses}
        stds = dict.fromkeys(points, params.pose_std_m)
        if len(points) < MIN_POINTS:
            raise ResimError(
                f"{data.path}: too few tracked points: {len(points)} samples on "
                f"{platform_topic!r}, at least {MIN_POINTS} needed"
            )
        return reconstruct(sorted(points), points, stds, params)
    if data.detections == 0:
        where = (
            f"by {data.sources.detector} over the log's frames"
            if data.sources.detections == "detected"
            else f"on {topics.DETECTION!r}"
        )
        raise ResimError(
            f"{data.path}: nothing to reconstruct the platform from: no detection {where} "
            "and no --platform-topic"
        )
    points, stds, cut, unseen = sightings_to_points(data.sightings, data.profile, params)
    if len(points) < MIN_POINTS:
        raise ResimError(
            f"{data.path}: too few tracked points: {len(points)} ground points from "
            f"{data.detections} detections ({cut} cut by the image border), "
            f"at least {MIN_POINTS} needed"
        )
    stamps = [s.stamp_ns for s in data.sightings]
    return reconstruct(stamps, points, stds, params, cut=cut, unseen=unseen)


def _truth_error(track: Track, truth: list[tuple[int, float, float]]) -> tuple[float, float] | None:
    """RMS and largest error of the track at the truth's stamps inside the span."""
    at = {t: (x, y) for t, x, y in truth}
    errors = [
        math.hypot(x - at[t][0], y - at[t][1])
        for t, x, y in zip(track.t_ns, track.x, track.y, strict=True)
        if t in at
    ]
    if not errors:
        return None
    return math.sqrt(sum(e * e for e in errors) / len(errors)), max(errors)


def _truth_at(
    truth: list[tuple[int, float, float]], t_ns: int
) -> tuple[float, float, float, float]:
    """The truth at a time: linear between samples, straight on past the last two."""
    i = max(
        1,
        min(len(truth) - 1, next((k for k, s in enumerate(truth) if s[0] > t_ns), len(truth) - 1)),
    )
    (t0, x0, y0), (t1, x1, y1) = truth[i - 1], truth[i]
    vx, vy = (x1 - x0) / ((t1 - t0) / 1e9), (y1 - y0) / ((t1 - t0) / 1e9)
    dt = (t_ns - t0) / 1e9
    return x0 + vx * dt, y0 + vy * dt, vx, vy


def _logged_landing(data: LogData, track: Track) -> LoggedLanding:
    first, last = data.states[0], data.states[-1]
    x, y, z = last.position
    vx, vy, vz = last.velocity
    nan = math.nan
    platform_from = "truth" if len(data.truth) >= 2 else "track"
    if last.landed or z <= 0.0:
        dt = 0.0
    elif (last.land_requested or z <= 1.0) and vz < -1e-3 and z / -vz <= 1.0:
        dt = z / -vz
    else:
        return LoggedLanding(False, False, nan, nan, nan, nan, platform_from)
    t_ns = last.t_ns + round(dt * 1e9)
    ux, uy = x + vx * dt, y + vy * dt
    if platform_from == "truth":
        px, py, pvx, pvy = _truth_at(data.truth, t_ns)
    else:
        px, py, pvx, pvy = track.at(t_ns)
    h = math.atan2(pvy, pvx) if math.hypot(pvx, pvy) > 1e-3 else 0.0
    rx, ry = ux - px, uy - py
    dx = math.cos(h) * rx + math.sin(h) * ry
    dy = -math.sin(h) * rx + math.cos(h) * ry
    half = TARGET_SIZE_M / 2
    return LoggedLanding(
        True,
        abs(dx) <= half and abs(dy) <= half,
        math.hypot(dx, dy),
        dx,
        dy,
        (t_ns - first.t_ns) / 1e9,
        platform_from,
    )


def _clip(key: str, value: float) -> float:
    bound = SCENARIO_BOUNDS[key]
    return min(max(value, bound.lo), bound.hi)


def build_scenario(
    data: LogData, track: Track, wind: WindEstimate | None, name: str, seed: int, notes: list[str]
) -> Scenario:
    """The scenario of a log's day (module docstring, step 3).

    Args:
        data: The log's data.
        track: The reconstructed platform track.
        wind: The wind estimate (None: still air).
        name: The scenario's name.
        seed: Its seed (the gusts').
        notes: Where assumptions are noted.

    Returns:
        The scenario (it round-trips through `scenario_toml`).
    """
    first = data.states[0]
    t0 = first.t_ns
    px, py, pvx, pvy = track.at(t0)
    path = _platform_path(data, track, notes)
    heading = math.degrees(math.atan2(pvy, pvx)) if math.hypot(pvx, pvy) > 1e-3 else 0.0
    ux, uy, uz = first.position
    start = (
        round(_clip("[uav] start_m x, y", ux - px), 4),
        round(_clip("[uav] start_m x, y", uy - py), 4),
        round(_clip("[uav] start_m z", uz), 4),
    )
    vx, vy, vz = first.velocity
    hv = "[uav] start_velocity_mps east, north"
    velocity = (
        round(_clip(hv, vx), 4),
        round(_clip(hv, vy), 4),
        round(_clip("[uav] start_velocity_mps up", vz), 4),
    )
    speed = data.speed_mps
    if speed is None:
        speed = UavStart().speed_mps
        notes.append(f"speed: none recorded, flying at {speed:g} m/s")
    wind_params = _wind_params(wind, notes)
    profile = data.profile.name
    if profile not in PROFILES:
        notes.append(
            f"camera: CameraInfo matches no built-in profile, flying {MAVIC_AIR_LIVE.name}"
        )
        profile = MAVIC_AIR_LIVE.name
    span_s = (data.states[-1].t_ns - t0) / 1e9
    return Scenario(
        name=name,
        description=f"re-simulation of {Path(data.path).name} (hil resim)",
        uav=UavStart(
            start_m=start,
            yaw_deg=round((first.yaw_deg + 180.0) % 360.0 - 180.0, 4),
            speed_mps=_clip("[uav] speed_mps", speed),
            gimbal_pitch_deg=round(_clip("[uav] gimbal_pitch_deg", first.gimbal_pitch_deg), 4),
            start_jitter_m=0.0,
            yaw_jitter_deg=0.0,
            start_velocity_mps=velocity,
        ),
        platform=PlatformParams(motion="path", heading_deg=round(heading, 6), path_m=path),
        wind=wind_params,
        camera_profile=profile,
        seed=seed,
        timeout_s=_clip("[run] timeout_s", max(60.0, 2.0 * span_s)),
    )


def _platform_path(
    data: LogData, track: Track, notes: list[str]
) -> tuple[tuple[float, float, float], ...]:
    """The platform's path: the track from the first aircraft state, thinned, from 0.

    Args:
        data: The log's data.
        track: The reconstructed platform track.
        notes: Where assumptions are noted.

    Returns:
        ``(t s, x m, y m)`` points relative to the track at the first state.

    Raises:
        ResimError: Fewer than two usable points.
    """
    t0 = data.states[0].t_ns
    px, py, _, _ = track.at(t0)
    # A scenario's times run from 0 to an hour: a pose topic may start before the
    # aircraft's first state, or run on past the hour.
    inside = [
        i
        for i, t in enumerate(track.t_ns)
        if 0 <= t - t0 <= SCENARIO_BOUNDS["[platform] path_m t"].hi * 1e9
    ]
    if len(inside) < 2:
        raise ResimError(
            f"{data.path}: too few tracked points: {len(inside)} from the first aircraft "
            "state on, at least 2 needed for a path"
        )
    if len(inside) < len(track.t_ns):
        notes.append(
            f"path: {len(track.t_ns) - len(inside)} track points outside the flight left out"
        )
    # Every step-th point and the last: at most _MAX_PATH points.
    step = max(1, -(-(len(inside) - 1) // (_MAX_PATH - 1)))
    if step > 1:
        notes.append(f"path: {len(inside)} track points thinned to every {step}th")
    keep = inside[::step]
    if keep[-1] != inside[-1]:
        keep.append(inside[-1])
    xy = "[platform] path_m x, y"
    path = tuple(
        (
            round((track.t_ns[i] - t0) / 1e9, 6),
            round(_clip(xy, track.x[i] - px), 4),
            round(_clip(xy, track.y[i] - py), 4),
        )
        for i in keep
    )
    # Times are written to the microsecond: stamps closer than that (a frame logged
    # twice) would round to one time, which a path refuses. The first of them is kept.
    path = tuple(p for k, p in enumerate(path) if k == 0 or p[0] > path[k - 1][0])
    if len(path) < 2:
        raise ResimError(
            f"{data.path}: too few tracked points: the track spans {path[0][0]} s, "
            "at least two distinct microseconds needed for a path"
        )
    if path[0][0] > 0.0:
        # The track starts after the first state (the target seen later): the path
        # motion would reach time 0 back along its first chord, not along the track's
        # end velocity the aircraft's start is measured from, and the re-flight would
        # start off the platform by the difference. Time 0 is the origin, exactly.
        path = ((0.0, 0.0, 0.0), *path)
        if len(path) > _MAX_PATH:
            path = path[:-2] + path[-1:]
    return path


def _wind_params(wind: WindEstimate | None, notes: list[str]) -> WindParams:
    """The scenario's wind from the estimate (None: still air, noted)."""
    if wind is None:
        if not any(n.startswith("wind:") for n in notes):  # said once, with its reason
            notes.append("wind: no usable interval of velocity and commands, still air written")
        return WindParams()
    mean = "[wind] mean_mps east, north"
    return WindParams(
        # Millimetres per second: the estimate is no finer (docs/field-logs.md).
        mean_mps=(
            round(_clip(mean, wind.mean_mps[0]), 3),
            round(_clip(mean, wind.mean_mps[1]), 3),
        ),
        gust_mps=round(_clip("[wind] gust_mps", wind.gust_mps), 3),
        gust_tau_s=round(_clip("[wind] gust_tau_s", wind.gust_tau_s), 2),
    )


def resim(
    log_path: str | Path,
    *,
    topic_map: str | Path | None = None,
    platform_topic: str | None = None,
    policy: Policy | None = None,
    detector: Detector | None = None,
    detector_spec: str | None = None,
    geometry: str = "linear",
    seed: int = 0,
    out: str | Path | None = None,
    overwrite: bool = False,
    params: TrackParams | None = None,
) -> ResimResult:
    """Re-fly a log closed loop (module docstring).

    Args:
        log_path: The log.
        topic_map: A topic map file or preset: the log is a field log
            (`hil.resim.fieldlog`).
        platform_topic: A platform pose topic to use instead of the detections.
        policy: The policy (default: the baseline, as ``hil land``).
        detector: The detector (default: `hil.defaults.DEFAULT_DETECTOR`, fused).
        detector_spec: Its spec, to run over a field log's frames when it recorded
            no detections (default: ``detector``'s name).
        geometry: ``linear`` or ``exact``.
        seed: The re-flight's seed (its gusts).
        out: Write the scenario here.
        overwrite: Let ``out`` replace a file.
        params: The reconstruction's constants.

    Returns:
        The result.

    Raises:
        ResimError: The log cannot be re-simulated (one line naming why).
    """
    from hil.land import run_landing

    params = params or TrackParams()
    if out is not None:
        # Before the log is read: a bad -o should not cost the reconstruction.
        target = Path(out)
        if target.is_dir():
            raise ResimError(f"-o {out}: is a folder, expected a scenario file path")
        if not target.parent.is_dir():
            raise ResimError(f"-o {out}: no folder {str(target.parent)!r} to write it in")
        if target.exists() and not overwrite:
            raise ResimError(f"-o {out}: the file exists (--force replaces it)")
    if topic_map is None:
        data = read_log(log_path, platform_topic)
    else:
        from hil.detect.registry import DEFAULT_DETECTOR, detector_name
        from hil.resim.fieldlog import read_field_log

        spec = detector_spec or (detector_name(detector) if detector else DEFAULT_DETECTOR)
        data = read_field_log(log_path, topic_map, detector=spec, platform_topic=platform_topic)
    if len(data.states) < 2:
        dropped = "".join(f" ({n})" for n in data.notes if "not finite" in n)
        raise ResimError(
            f"{log_path}: {len(data.states)} aircraft states{dropped}, at least 2 needed"
        )
    notes = list(data.notes)
    track = _track_of(data, platform_topic, params)
    truth = [] if platform_topic == PLATFORM_TRUTH else data.truth
    error = _truth_error(track, truth) if truth else None
    if error is None:
        notes.append("no truth in this log: the reconstruction's error is not measured")
    wind = None
    if not data.commands:
        # Without commands the logged motion is the commanded one, not the wind's.
        notes.append("wind: no commands in the log, still air written")
    else:
        wind = estimate_wind(
            data.state_samples(),
            data.commands,
            state_jitter_s=data.state_jitter_s,
            command_jitter_s=data.command_jitter_s,
        )
    name = f"resim-{Path(log_path).stem}"
    scenario = build_scenario(data, track, wind, name, seed, notes)
    text = scenario_toml(scenario)
    if out is not None:
        Path(out).write_text(text, encoding="utf-8")
    result = run_landing(scenario, policy=policy, geometry=geometry, detector=detector)
    return ResimResult(
        log=str(log_path),
        source="platform_topic" if platform_topic else "detections",
        track=track,
        rms_m=error[0] if error else None,
        max_m=error[1] if error else None,
        wind=wind,
        logged=_logged_landing(data if truth else dataclasses.replace(data, truth=[]), track),
        reflown=result,
        scenario=scenario,
        scenario_path=None if out is None else str(out),
        notes=notes,
        sources=data.sources,
    )
