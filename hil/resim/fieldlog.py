"""What ``hil resim --topic-map MAP`` reads of a field log.

A field log carries the aircraft's state as its flight controller's wrapper
publishes it, one quantity per topic (a topic map's ``[telemetry]`` section,
`hil.log.telemetry`), and usually no detections of hil's. From it:

* **the frames** the runner processed: those the log's recorded outputs or
  received commands name, else one per 125 ms tick (the replay's rule, `hil.replay`);
* **the aircraft at each frame**: yaw, height, gimbal pitch, velocity and landed by
  the section's rule at the frame's stamp; a frame without them (before the
  streams, in a gap) is left out and counted. Its place, by the first that the log
  has:

  1. ``[telemetry.position]`` (``PointStamped``, ``PoseStamped``,
     ``PoseWithCovarianceStamped``, ``Odometry``; ``enu`` or ``ned``): x, y by the
     rule at the stamp (a frame in a gap of it is left out);
  2. else the velocity stream integrated (trapezoids between its samples, gaps
     bridged by the straight line and noted) from the first processed frame, at
     (0, 0): dead reckoning, whose error grows with time (docs/field-logs.md);

  the height above the deck is z either way (what the controller used);
* **the detections**: the log's own (``[topics] detection``, ``/hil/detection``)
  when it recorded any, else those of ``--detector`` run over the processed frames
  by `hil.replay.replay` (the same frames, telemetry and pipeline a replay uses);
* **the commands** (for the wind): the recorded ``FlightControl`` when there (hil's
  own, stamped with their frame's capture: in force from the next 125 ms tick, as in
  a hil log), else the DJI generic setpoints of ``[telemetry.commands]``
  (``sensor_msgs/Joy``, `hil.log.joy_setpoint`'s convention read back), each in
  force from when it was sent, its header stamp as it is (a real sender is on no
  tick grid; a zero stamp: its log time on the stamp clock, noted), else none (no
  wind estimate: still air, noted by `hil.resim.run`);
* **the stamps' jitter** (the wind's noise floor, `hil.resim.wind`): read from the
  log's own periodic streams (`_jitter`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from hil.core.camera import PROFILES
from hil.core.geometry import BBox
from hil.core.schedule import PROCESSED_FPS, decision_period_ns
from hil.log.joy_setpoint import setpoint_stamp
from hil.log.reader import LogReader, open_log
from hil.log.telemetry import TelemetryTrack
from hil.log.telemetry_spec import TelemetrySpec
from hil.log.topic_map import TopicMap, check_topic_map, load_topic_map
from hil.msgs.cdr import stamp_ns
from hil.record import PLATFORM_TRUTH
from hil.resim.errors import ResimError
from hil.resim.logdata import (
    LogData,
    UavSample,
    check_platform_topic,
    command_of,
    detection_box,
    finish,
    pose_xy,
    profile_of_info,
)
from hil.resim.track import Sighting
from hil.resim.wind import CommandSample, stamp_jitter_s

__all__ = ["NOTHING_TO_PLACE", "integrate_velocity", "read_field_log"]

#: The start of the error for a log and map that cannot place the aircraft.
NOTHING_TO_PLACE = "nothing to place the aircraft with"


def integrate_velocity(
    samples: list[tuple[int, float, float, float]], t0_ns: int, max_gap_ns: int
) -> tuple[list[int], list[tuple[float, float]], list[tuple[int, int]]]:
    """Dead reckoning: the horizontal path from velocity samples, (0, 0) at ``t0_ns``.

    Args:
        samples: ``(stamp, east, north, up)`` sorted by stamp.
        t0_ns: Where the path is zero (inside the samples' span, or before it).
        max_gap_ns: A longer step between samples is bridged and listed.

    Returns:
        ``(stamps, positions, bridged)``: the path at each sample's stamp from the
        last sample at or before ``t0_ns`` on (the first at ``t0_ns`` itself), and
        the gaps bridged as ``(start, end)`` stamps.
    """
    if not samples:
        return [], [], []
    stamps = [s[0] for s in samples]
    i = max(0, bisect.bisect_right(stamps, t0_ns) - 1)
    out_t = [t0_ns]
    out_p = [(0.0, 0.0)]
    bridged = []
    # From t0 to the next sample: the velocity held from the sample at or before t0.
    t_prev, vx_prev, vy_prev = t0_ns, samples[i][1], samples[i][2]
    if len(samples) > i + 1 and stamps[i] <= t0_ns:
        t1 = stamps[i + 1]
        f = (t0_ns - stamps[i]) / (t1 - stamps[i])
        vx_prev = samples[i][1] + (samples[i + 1][1] - samples[i][1]) * f
        vy_prev = samples[i][2] + (samples[i + 1][2] - samples[i][2]) * f
    x = y = 0.0
    for t, vx, vy, _ in samples[i:]:
        if t <= t_prev:
            continue
        dt = (t - t_prev) / 1e9
        if t - t_prev > max_gap_ns:
            bridged.append((t_prev, t))
        x += 0.5 * (vx_prev + vx) * dt
        y += 0.5 * (vy_prev + vy) * dt
        out_t.append(t)
        out_p.append((x, y))
        t_prev, vx_prev, vy_prev = t, vx, vy
    return out_t, out_p, bridged


def _path_at(
    stamps: list[int], path: list[tuple[float, float]], t: int
) -> tuple[float, float] | None:
    """The integrated path at ``t``, linear between its points (None outside them)."""
    if not stamps or t < stamps[0] or t > stamps[-1]:
        return None
    i = bisect.bisect_left(stamps, t)
    if stamps[i] == t:
        return path[i]
    f = (t - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
    (x0, y0), (x1, y1) = path[i - 1], path[i]
    return x0 + (x1 - x0) * f, y0 + (y1 - y0) * f


def _vertical_at(samples: list[tuple[int, float, float, float]], t: int) -> float:
    """The up velocity at ``t``, linear between samples, held outside them."""
    stamps = [s[0] for s in samples]
    i = bisect.bisect_left(stamps, t)
    if i < len(stamps) and stamps[i] == t:
        return samples[i][3]
    if i == 0 or i == len(stamps):
        return samples[min(i, len(stamps) - 1)][3]
    f = (t - stamps[i - 1]) / (stamps[i] - stamps[i - 1])
    return samples[i - 1][3] + (samples[i][3] - samples[i - 1][3]) * f


def _joy_command(axes: Any, t_ns: int) -> CommandSample | None:
    """A DJI generic setpoint (``axes = [x, y, z, yaw, flag]``, REP 103) as hil's command."""
    if len(axes) < 5:
        return None
    x, y, flag = float(axes[0]), float(axes[1]), int(axes[4])
    body = flag & 0x06 == 0x02
    velocity = flag & 0xC0 == 0x40
    # hil's roll is forward (BODY) or north (GROUND), its pitch right or east.
    roll, pitch = (x, -y) if body else (y, x)
    return CommandSample(t_ns, roll, pitch, velocity=velocity, body=body)


def read_field_log(
    path: str | Path,
    topic_map: str | Path,
    *,
    detector: str,
    platform_topic: str | None = None,
) -> LogData:
    """Read what a re-simulation needs of a field log, through a topic map.

    Args:
        path: An MCAP file, ROS 1 bag or ROS 2 bag folder.
        topic_map: A map file or a preset name (`hil.log.topic_map.PRESETS`).
        detector: The detector spec run over the frames when the log recorded no
            detections.
        platform_topic: A platform pose topic to reconstruct from instead.

    Returns:
        The data; its ``sources`` say where the aircraft and the detections came from.

    Raises:
        ResimError: Nothing to place the aircraft with, no camera, a bad platform topic.
        TopicMapError: The map does not fit the log (`hil.log.topic_map`).
        LogError: Not a readable log.
    """
    from hil.replay import first_frame_stamp, replay

    if not Path(path).exists():
        raise ResimError(f"{path}: no such log")
    tmap: TopicMap = load_topic_map(topic_map)
    section = tmap.telemetry_spec
    data = LogData(path=str(path))
    with open_log(path) as reader:
        have = reader.topics
        if section is None:
            raise ResimError(
                f"{path}: {NOTHING_TO_PLACE}: topic map {tmap.source} has no [telemetry] "
                "section (position or velocity); a hil log needs no --topic-map"
            )
        check_topic_map(tmap, reader)
        camera = tmap.camera_topic(reader)
        if camera is None:
            raise ResimError(tmap.no_camera(path, reader))
        if platform_topic is not None:
            check_platform_topic(path, have, platform_topic)
        _, stamp_to_log = first_frame_stamp(reader, camera)
        track = TelemetryTrack(section)
        for msg in reader.messages(topics=[t for t in track.topics() if t in have]):
            track.add(msg.topic, msg.typename, msg.decode(), msg.log_time_ns - stamp_to_log)
        position = section.fields.get("position")
        if position is not None and track.count("position") > 0:
            data.sources = replace(data.sources, aircraft="position", aircraft_topic=position.topic)
        elif track.count("velocity") > 0:
            velocity = section.fields["velocity"].topic
            data.sources = replace(data.sources, aircraft="velocity", aircraft_topic=velocity)
        else:
            named = [f.topic for n, f in section.fields.items() if n in ("position", "velocity")]
            raise ResimError(
                f"{path}: {NOTHING_TO_PLACE}: no sample on {' or '.join(named)} "
                f"(topic map {tmap.source})"
            )
        recorded = _read_recorded(reader, tmap, section, platform_topic, stamp_to_log, data)
    boxes, lands, info = recorded.boxes, recorded.lands, recorded.info
    if not data.commands and recorded.joy:
        _use_setpoints(data, recorded, section)
    if data.commands:  # without them resim writes still air, and says so
        _jitter(data, track, recorded)
    if not boxes:
        # The log's frames through the pipeline, as hil replay runs them.
        def keep(step: Any, encoded: Any, msg: Any) -> None:
            boxes[step.stamp_ns] = detection_box(step.detection)
            lands[step.stamp_ns] = bool(step.output.flight.land)

        replayed = replay(path, topic_map=topic_map, detector=detector, on_step=keep)
        data.sources = replace(data.sources, detections="detected", detector=replayed.detector)
    if info is not None:
        where = f"{path}: {tmap.camera_info}"
        data.profile, data.profile_source = profile_of_info(info, where), "camera_info"
    else:
        data.profile, data.profile_source = PROFILES[tmap.profile], "topic_map"
        if tmap.camera_profile is None:
            data.notes.append(f"camera: no CameraInfo, using {tmap.profile} ([camera] profile)")
    _place(data, track, boxes, lands)
    data.detections = sum(b is not None for b in boxes.values())
    finish(data)
    return data


@dataclass
class _Recorded:
    """What a field log recorded besides the aircraft's state.

    Attributes:
        boxes: Detections by frame stamp (None: nothing found).
        lands: The land flag of each recorded output, by frame stamp.
        info: The first CameraInfo, or None.
        joy: The DJI setpoints of ``[telemetry.commands]``, as hil's commands.
        unstamped: How many of them had no header stamp.
    """

    boxes: dict[int, BBox | None] = field(default_factory=dict)
    lands: dict[int, bool] = field(default_factory=dict)
    info: Any = None
    joy: list[CommandSample] = field(default_factory=list)
    unstamped: int = 0


def _read_recorded(
    reader: LogReader,
    tmap: TopicMap,
    section: TelemetrySpec,
    platform_topic: str | None,
    stamp_to_log: int,
    data: LogData,
) -> _Recorded:
    """Read the recorded detections, commands, camera calibration, platform and truth.

    The recorded ``FlightControl`` commands, the truth and the platform poses go
    into ``data``; the rest comes back.
    """
    out = _Recorded()
    period = decision_period_ns(PROCESSED_FPS)
    have = reader.topics
    commands = section.fields.get("commands")
    wanted = [tmap.detection, tmap.flight_control, tmap.camera_info, PLATFORM_TRUTH]
    wanted += [commands.topic] if commands is not None else []
    wanted += [platform_topic] if platform_topic else []
    for msg in reader.messages(topics=sorted({t for t in wanted if t in have})):
        d = msg.decode()
        if msg.topic == tmap.detection:
            out.boxes[stamp_ns(d.header)] = detection_box(d)
        elif msg.topic == tmap.flight_control:
            out.lands[stamp_ns(d.header)] = bool(d.land)
            data.commands.append(command_of(d, period))
        elif msg.topic == tmap.camera_info and out.info is None:
            out.info = d
        elif commands is not None and msg.topic == commands.topic:
            stamp = stamp_ns(d.header)
            got = _joy_command(d.axes, setpoint_stamp(stamp, msg.log_time_ns, stamp_to_log))
            if got is not None:
                out.joy.append(got)
                out.unstamped += stamp == 0
        if msg.topic == PLATFORM_TRUTH and msg.topic != platform_topic:
            data.truth.append((stamp_ns(d.header), float(d.point.x), float(d.point.y)))
        if platform_topic is not None and msg.topic == platform_topic:
            data.platform_poses.append((stamp_ns(d.header), *pose_xy(d, msg.typename)))
    return out


def _jitter(data: LogData, track: TelemetryTrack, recorded: _Recorded) -> None:
    """The stamps' jitter, from the log's own periodic streams (the wind's noise floor).

    The states' times jitter as the wrapper's streams do, the frame's stamp and the
    interpolated samples' each (the widest of the stamped telemetry streams, both
    counted); the received setpoints' as their own stream does. hil's own commands
    (``FlightControl`` on stream time) have none.
    """
    stamped = [
        stamp_jitter_s(track.stamps(name))
        for name in ("attitude", "velocity", "gimbal", "position")
        if track.has(name)
    ]
    telemetry = max(stamped, default=0.0)
    data.state_jitter_s = math.sqrt(2.0) * telemetry
    if data.commands is recorded.joy:
        data.command_jitter_s = stamp_jitter_s([c.t_ns for c in recorded.joy])
    if data.state_jitter_s or data.command_jitter_s:
        data.notes.append(
            f"wind: stamp jitter {telemetry * 1e3:.1f} ms (telemetry), "
            f"{data.command_jitter_s * 1e3:.1f} ms (commands): its share of the scatter "
            "is the noise floor, not gusts"
        )


def _use_setpoints(data: LogData, recorded: _Recorded, section: TelemetrySpec) -> None:
    """Take the received setpoints as the commands (no FlightControl was recorded)."""
    data.commands = recorded.joy
    commands = section.fields.get("commands")
    topic = commands.topic if commands is not None else ""
    data.notes.append(
        f"commands: the setpoints the aircraft received on {topic}, each from its stamp"
    )
    if recorded.unstamped:
        data.notes.append(
            f"commands: {recorded.unstamped} setpoints on {topic} without a stamp, placed at "
            "their log time (moved onto the stamp clock)"
        )


def _place(
    data: LogData, track: TelemetryTrack, boxes: dict[int, BBox | None], lands: dict[int, bool]
) -> None:
    """The aircraft at each processed frame, and its sighting (module docstring)."""
    stamps = sorted(boxes)
    velocity = track.world_velocity()
    gap_ns = round(track.spec.max_gap_s * 1e9)
    path_t: list[int] = []
    path_p: list[tuple[float, float]] = []
    if data.sources.aircraft == "velocity":
        placed = [s for s in stamps if track.at(s)[0] is not None]
        if placed:
            path_t, path_p, bridged = integrate_velocity(velocity, placed[0], gap_ns)
            data.notes.append(
                "aircraft: no position stream, velocity integrated from the first frame: "
                "its error grows with time"
            )
            for a, b in bridged:
                data.notes.append(
                    f"aircraft: velocity gap of {(b - a) / 1e9:.2f} s bridged by the straight line"
                )
    skipped = 0
    for s in stamps:
        tel, _ = track.at(s)
        xy: tuple[float, ...] | None = None
        if tel is not None and data.sources.aircraft == "position":
            pos, _ = track.position_at(s)
            xy = None if pos is None else pos[:2]
        elif tel is not None:
            xy = _path_at(path_t, path_p, s)
        if tel is None or xy is None:
            skipped += 1
            continue
        vz = _vertical_at(velocity, s) if velocity else 0.0
        sample = UavSample(
            s,
            (float(xy[0]), float(xy[1]), tel.height_m),
            (tel.velocity_mps[0], tel.velocity_mps[1], vz),
            tel.yaw_deg,
            tel.gimbal_pitch_deg,
            tel.landed,
            lands.get(s, False),
        )
        data.states.append(sample)
        data.sightings.append(
            Sighting(s, sample.position, sample.yaw_deg, sample.gimbal_pitch_deg, boxes[s])
        )
    # A landing latches: the flag holds from the first frame that raised it.
    latched = False
    for i, st in enumerate(data.states):
        latched = latched or st.land_requested
        if latched and not st.land_requested:
            data.states[i] = UavSample(
                st.t_ns, st.position, st.velocity, st.yaw_deg, st.gimbal_pitch_deg, st.landed, True
            )
    if skipped:
        data.notes.append(
            f"aircraft: {skipped} processed frames without telemetry or position left out"
        )
