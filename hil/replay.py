"""Open-loop replay: a recorded log's frames and telemetry through the current pipeline.

The log drives a virtual clock; the pipeline sees each frame with the telemetry
that the aircraft reported at its capture, and its outputs are compared, frame by
frame, with the outputs the log recorded (docs/architecture.md §1, §4, §8).

Which frames are processed:

* a log that recorded the pipeline's outputs (``hil land --record``, or a field log
  with the runner's outputs beside the wrapper's) names its processed frames by their
  capture stamps: the outputs' ``header.stamp``. Replay processes exactly those, so a
  replay of a log by the same release reproduces it bit for bit;
* a field log with only the setpoints the aircraft received (``[telemetry.commands]``)
  names them by when each was sent: the newest frame captured by then, a frame not
  answered twice (`hil.log.joy_setpoint.answered_frames`);
* a log without recorded outputs is scheduled as the runner would: every 125 ms
  of stream time (from the first frame) the newest frame captured by then.

Telemetry for a frame is the ``UavState`` stamped at its capture when the log has
one, else the newest earlier one. Frames without any telemetry before them are
counted and skipped, never guessed. A field log whose topic map has a
``[telemetry]`` section (standard messages, one quantity per topic) gets its state
by that section's rule (`hil.log.telemetry`: interpolated to the frame's stamp);
frames inside a gap longer than its ``max_gap_s`` are counted apart and skipped, and
every such gap is listed.

The digest is computed exactly as in the closed loop (`hil.outputs.Digest`): it
depends only on the frames and telemetry processed, never on the replay rate.
"""

from __future__ import annotations

import bisect
import itertools
import math
import time
from collections.abc import Callable, Collection
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil import topics
from hil.capture import FrameMessageError, frame_from_message
from hil.core.camera import PROFILES, profile_by_name
from hil.core.command import ActionMapping
from hil.core.controller import ControllerParams, Telemetry
from hil.core.schedule import decision_period_ns
from hil.detect.errors import FrameDecodeError
from hil.detect.registry import DEFAULT_DETECTOR, detector_name, load_detector
from hil.errors import HilError
from hil.log.joy_setpoint import FLAG_COMPARED, answered_frames, setpoint_axes, setpoint_stamp
from hil.log.reader import LogMessage, LogProblem, open_log
from hil.log.telemetry import TelemetryTrack
from hil.log.topic_map import TopicMap, check_topic_map, load_topic_map
from hil.msgs.cdr import decode, stamp_ns
from hil.outputs import Digest
from hil.pipeline import Frame, Pipeline, StepResult
from hil.policy.protocol import Policy
from hil.policy.registry import load_policy

__all__ = [
    "REPLAY_PREFIX",
    "Divergence",
    "ReplayError",
    "ReplayResult",
    "first_frame_stamp",
    "replay",
    "write_replay",
]

#: The output streams compared with the recorded ones, in digest order.
_COMPARED = topics.DIGEST_TOPICS


class ReplayError(HilError):
    """A log that cannot be replayed (no camera topic, no telemetry...)."""


@dataclass(frozen=True, slots=True)
class Divergence:
    """Where a replayed output first differs from the recorded one.

    Attributes:
        stamp_ns: Capture stamp of the frame.
        frame_seq: Its sequence number.
        topic: The output stream.
        field: The first differing field (dotted path).
        recorded: The recorded value.
        replayed: The replayed value.
    """

    stamp_ns: int
    frame_seq: int
    topic: str
    field: str
    recorded: object
    replayed: object


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """The outcome of a replay (``hil replay --json``).

    Attributes:
        log: Path of the log.
        format: Its format.
        frames: Camera frames in the window.
        frames_processed: Frames run through the pipeline.
        frames_without_telemetry: Frames skipped for lack of telemetry.
        digest: sha256 of the replayed output stream.
        compared_frames: Processed frames that had recorded outputs to compare.
        divergent_frames: Of those, frames where any output differs.
        divergent_by_topic: Count of differing frames per output stream.
        first_divergence: The first difference, or None.
        problems: Bad records counted and skipped (by the reader, or frames whose
            image could not be used).
        recorded_not_replayed: Frames the recording processed that the replay could
            not (no telemetry, unusable image).
        wall_s: Wall-clock duration.
        notes: What the replay assumed (defaults it fell back to).
        detector: The detector replayed (its spec, `hil.detect.registry`).
        frames_in_telemetry_gap: Frames skipped because they fall in a telemetry
            gap longer than the map's ``max_gap_s`` (a ``[telemetry]`` section).
        telemetry_gaps: Those gaps: ``field``, ``topic``, ``start_s`` (from the log
            start) and ``length_s``.
        frame_gaps: Gaps between consecutive camera frames (by stamp) longer than
            three frame periods (dropped frames): ``start_s``, ``length_s``.
        out_of_order_frames: Camera frames stamped before the frame logged before.
        divergences: Every divergent frame's first difference per output stream:
            ``stamp_s`` (from the log start), ``frame_seq``, ``topic``, ``field``,
            ``recorded``, ``replayed``; a replay through a ``[telemetry]`` section
            adds the state it interpolated (``telemetry``) and the widest interval
            it interpolated over (``telemetry_span_s``); every entry says how many
            recorded frames before it were not replayed
            (``recorded_frames_skipped_before``: the controller's state then differs).
        not_replayed: Why recorded frames were not replayed: ``no_frame`` (the
            recorded frame is not in the log: dropped), ``telemetry_gap``,
            ``no_telemetry``, ``bad_image``.
    """

    log: str
    format: str
    frames: int
    frames_processed: int
    frames_without_telemetry: int
    digest: str
    compared_frames: int
    divergent_frames: int
    divergent_by_topic: dict[str, int]
    first_divergence: Divergence | None
    problems: int
    recorded_not_replayed: int = 0
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    detector: str = DEFAULT_DETECTOR
    frames_in_telemetry_gap: int = 0
    telemetry_gaps: list[dict[str, object]] = field(default_factory=list)
    frame_gaps: list[dict[str, float]] = field(default_factory=list)
    out_of_order_frames: int = 0
    divergences: list[dict[str, object]] = field(default_factory=list)
    not_replayed: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict."""
        out = asdict(self)
        if self.first_divergence is not None:
            fd = out["first_divergence"]
            for key in ("recorded", "replayed"):
                fd[key] = _jsonable(fd[key])
        for d in out["divergences"]:
            for key in ("recorded", "replayed"):
                d[key] = _jsonable(d[key])
        return out


def _jsonable(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, int | float | str | bool) or value is None:
        return value
    return repr(value)


def _first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, object, object] | None:
    """The first field (dotted path) where two decoded messages differ."""
    if hasattr(a, "__dataclass_fields__"):
        for name in a.__dataclass_fields__:
            if name == "__msgtype__":
                continue
            found = _first_difference(getattr(a, name), getattr(b, name), f"{prefix}{name}.")
            if found is not None:
                return found
        return None
    if isinstance(a, np.ndarray):
        if a.shape != b.shape or not np.array_equal(a, b):
            return (prefix.rstrip("."), a.tolist(), b.tolist())
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return (prefix.rstrip("."), len(a), len(b))
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            found = _first_difference(x, y, f"{prefix}{i}.")
            if found is not None:
                return found
        return None
    same = a == b or (
        isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    )
    return None if same else (prefix.rstrip("."), a, b)


def _frame_from(msg: LogMessage, telemetry: Telemetry, seq: int) -> Frame:
    """Build the pipeline's `Frame` from a camera message (`hil.capture`)."""
    decoded = msg.decode()
    try:
        return frame_from_message(
            msg.typename, decoded, seq, stamp_ns(decoded.header), telemetry, msg.topic
        )
    except FrameMessageError as exc:
        raise ReplayError(str(exc)) from None


def _telemetry_of(decoded: Any) -> Telemetry:
    """Controller telemetry from a ``hil_msgs/msg/UavState``."""
    return Telemetry(
        height_m=float(decoded.altitude_m),
        gimbal_pitch_deg=float(decoded.gimbal_pitch_deg),
        yaw_deg=float(decoded.yaw_deg),
        velocity_mps=(float(decoded.velocity.x), float(decoded.velocity.y)),
        landed=bool(decoded.landed),
    )


def replay(
    log_path: str | Path,
    *,
    topic_map: str | Path | None = None,
    start_s: float | None = None,
    end_s: float | None = None,
    rate: float | None = None,
    only_topics: Collection[str] | None = None,
    strict: bool = False,
    policy: Policy | None = None,
    speed_mps: float | None = None,
    geometry: str | None = None,
    detector: str | None = None,
    on_step: Callable[[StepResult, list[tuple[str, str, bytes]], LogMessage], None] | None = None,
) -> ReplayResult:
    """Replay a log through the current pipeline, open loop.

    Args:
        log_path: MCAP file, ROS 1 bag or ROS 2 bag folder.
        topic_map: TOML naming the log's camera, telemetry and output topics.
        start_s: Window start, seconds from the log start (inclusive).
        end_s: Window end, seconds from the log start (exclusive).
        rate: Pace against the wall clock at this multiple of real time; None runs
            lockstep, as fast as possible.
        only_topics: Read only these topics (``--topics``): they must include the
            camera and telemetry topics; recorded outputs left out are not compared.
        strict: Make the first bad record fatal.
        policy: The policy (default: the baseline controller).
        speed_mps: Speed of the forward/side branches; default: the recording's
            (``hil`` metadata ``speed_mps``), else the paper's 0.4 m/s.
        geometry: ``linear`` or ``exact``; default: the recording's, else linear.
        detector: A detector spec (`hil.detect.registry.load_detector`, on the CPU);
            default: the recording's (``hil`` metadata ``detector``), else ``hsv``.
        on_step: Called with each step, its encoded outputs and the log's message of
            its frame (for ``--out`` and ``--foxglove``).

    Returns:
        The result, with the digest and the comparison against the log.

    Raises:
        ReplayError: The log has no camera or telemetry topic.
        LogError: The file is not a readable log.
    """
    wall0 = time.perf_counter()
    tmap = load_topic_map(topic_map) if topic_map is not None else TopicMap()
    with open_log(log_path, strict=strict) as reader:
        check_topic_map(tmap, reader)
        camera = tmap.camera_topic(reader)
        if camera is None:
            raise ReplayError(tmap.no_camera(log_path, reader))
        section = tmap.telemetry_spec
        track = TelemetryTrack(section) if section is not None else None
        telemetry_topics = track.topics() if track is not None else [tmap.telemetry]
        telemetry_topic = tmap.telemetry if track is None else None
        if telemetry_topic is not None and telemetry_topic not in reader.topics:
            raise ReplayError(
                f"{log_path}: no telemetry topic {telemetry_topic!r}; "
                f"the log has {sorted(reader.topics)}"
            )
        if only_topics is not None:
            missing = [t for t in (camera, *telemetry_topics) if t not in only_topics]
            if missing:
                raise ReplayError(
                    f"--topics {','.join(sorted(only_topics))} leaves out {', '.join(missing)}, "
                    "which the replay needs (camera and telemetry)"
                )
        t0 = reader.start_ns
        start_ns = None if start_s is None else t0 + round(start_s * 1e9)
        end_ns = None if end_s is None else t0 + round(end_s * 1e9)
        output_topics = [
            t
            for t in (tmap.detection, tmap.estimate, tmap.flight_control, tmap.gimbal)
            if t in reader.topics and (only_topics is None or t in only_topics)
        ]

        # Pass 1: the recorded outputs, keyed by the capture stamp they descend from.
        recorded: dict[int, dict[str, tuple[str, bytes]]] = {}
        seqs: dict[int, int] = {}
        for msg in reader.messages(topics=output_topics, start_ns=start_ns, end_ns=None):
            d = msg.decode()
            s = stamp_ns(d.header)
            recorded.setdefault(s, {})[_ours(tmap, msg.topic)] = (msg.typename, msg.data)
            seqs[s] = int(d.frame_seq)
        processed_stamps = (
            set(recorded) if any(topics.FLIGHT_CONTROL in v for v in recorded.values()) else None
        )

        anchor, stamp_to_log = first_frame_stamp(reader, camera)
        if track is not None:
            # The whole of every stream, whatever the window: a frame at the window's
            # edge interpolates between samples on both sides of it. A message without
            # a header is placed at its log time, moved onto the frames' stamp clock.
            for msg in reader.messages(topics=telemetry_topics):
                track.add(msg.topic, msg.typename, msg.decode(), msg.log_time_ns - stamp_to_log)
        # The commands the aircraft received (DJI's generic setpoint), stamped when
        # sent: each is keyed by the frame it answers (`answered_frames`).
        commands = section.fields.get("commands") if section is not None else None
        joy_topic = commands.topic if commands is not None else None
        joy: dict[int, tuple[float, ...]] = {}
        unanswered: list[int] = []  # send times of setpoints whose frame is not in the log
        if joy_topic is not None and (only_topics is not None and joy_topic not in only_topics):
            joy_topic = None  # --topics left the commands out: not compared
        if joy_topic is not None and joy_topic in reader.topics:
            sent: dict[int, tuple[float, ...]] = {}
            for msg in reader.messages(topics=[joy_topic], start_ns=start_ns):
                d = msg.decode()
                if len(d.axes) >= 5:
                    at = setpoint_stamp(stamp_ns(d.header), msg.log_time_ns, stamp_to_log)
                    sent[at] = tuple(float(a) for a in d.axes[:5])
            if sent:
                captured = sorted(
                    {stamp_ns(m.decode().header) for m in reader.messages(topics=[camera])}
                )
                order = sorted(sent)
                for at, frame in zip(order, answered_frames(order, captured), strict=True):
                    if frame is None:
                        unanswered.append(at)
                    else:
                        joy[frame] = sent[at]
        if processed_stamps is None and joy:
            processed_stamps = set(joy)  # they name the frames the runner processed
        else:
            unanswered = []  # hil's recorded outputs name the frames

        meta = reader.metadata.get("hil", {})
        notes: list[str] = []
        settings = _settings(log_path, tmap, meta, speed_mps, geometry, policy, notes)
        profile, params, chosen_policy = settings
        spec = detector or _recorded_detector(reader.metadata, notes)
        chosen_detector = load_detector(spec)
        pipeline = Pipeline(chosen_detector, chosen_policy, params, profile)
        digest = Digest()
        frames = processed = no_tel = in_gap = compared = divergent = 0
        frame_stamps: list[int] = []
        out_of_order = 0
        by_topic = dict.fromkeys(_COMPARED, 0)
        if joy and joy_topic is not None:
            by_topic[joy_topic] = 0
        first: Divergence | None = None
        tel_stamps: list[int] = []  # sorted, for the newest state at or before a frame
        tel_values: list[Telemetry] = []
        period = decision_period_ns(8)
        # Frames to process as (log time, message, index of the frame in the log).
        pending: list[tuple[int, LogMessage, int]] = []
        candidate: tuple[int, LogMessage, int] | None = None  # newest frame for the tick
        next_tick: int | None = None
        paced_from: tuple[int, float] | None = None
        bad_frames = 0

        def telemetry_at(stamp: int) -> tuple[Telemetry | None, str]:
            if track is not None:
                return track.at(stamp)
            at = bisect.bisect_right(tel_stamps, stamp)
            return (tel_values[at - 1], "") if at else (None, "before")

        divergences: list[dict[str, object]] = []
        replayed_stamps: list[int] = []  # recorded frames replayed, in order
        not_replayed = dict.fromkeys(("no_frame", "telemetry_gap", "no_telemetry", "bad_image"), 0)

        def process(msg: LogMessage, index: int) -> None:
            nonlocal processed, no_tel, in_gap, compared, divergent, first, paced_from
            nonlocal bad_frames
            stamp = stamp_ns(msg.decode().header)
            tel, why = telemetry_at(stamp)
            if tel is None:
                if why == "gap":
                    in_gap += 1
                else:
                    no_tel += 1
                if stamp in recorded or stamp in joy:
                    not_replayed["telemetry_gap" if why == "gap" else "no_telemetry"] += 1
                return
            if rate is not None:
                paced_from = paced_from or (stamp, time.perf_counter())
                delay = paced_from[1] + (stamp - paced_from[0]) / 1e9 / rate - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
            try:
                result = pipeline.step(_frame_from(msg, tel, seqs.get(stamp, index)))
            except (FrameDecodeError, ReplayError) as exc:
                # A bad image is one bad message: counted, skipped, fatal only if strict.
                reader.report_problem(
                    LogProblem(
                        "bad-payload", str(exc), topic=msg.topic, log_time_ns=msg.log_time_ns
                    )
                )
                bad_frames += 1
                if stamp in recorded or stamp in joy:
                    not_replayed["bad_image"] += 1
                return
            encoded = digest.add_step(result)
            processed += 1
            if on_step is not None:
                on_step(result, encoded, msg)
            rec = recorded.get(stamp, {})
            received = joy.get(stamp)
            if not rec and received is None:
                return
            compared += 1
            replayed_stamps.append(stamp)
            differs = False
            if received is not None and joy_topic is not None:
                diff = _setpoint_difference(encoded, received)
                if diff is not None:
                    differs = True
                    by_topic[joy_topic] += 1
                    entry: dict[str, object] = {
                        "stamp_ns": stamp,
                        "stamp_s": (stamp + stamp_to_log - reader.start_ns) / 1e9,
                        "frame_seq": result.frame_seq,
                        "topic": joy_topic,
                        "field": diff[0],
                        "recorded": diff[1],
                        "replayed": diff[2],
                    }
                    if track is not None:
                        entry["telemetry"] = asdict(tel)
                        entry["telemetry_span_s"] = track.span_at(stamp)
                    divergences.append(entry)
            for topic, typename, data in encoded:
                got = rec.get(topic)
                if got is None or got[1] == data:
                    continue
                differs = True
                by_topic[topic] += 1
                diff = _first_difference(decode(got[1], typename), decode(data, typename))
                name, old, new = diff if diff else ("(bytes)", None, None)
                if first is None:
                    first = Divergence(stamp, result.frame_seq, topic, name, old, new)
                entry = {
                    "stamp_ns": stamp,
                    "stamp_s": (stamp - reader.start_ns) / 1e9,
                    "frame_seq": result.frame_seq,
                    "topic": topic,
                    "field": name,
                    "recorded": old,
                    "replayed": new,
                }
                if track is not None:
                    entry["telemetry"] = asdict(tel)
                    entry["telemetry_span_s"] = track.span_at(stamp)
                divergences.append(entry)
            divergent += differs

        read = [camera] if telemetry_topic is None else [camera, telemetry_topic]
        for msg in reader.messages(topics=read, start_ns=start_ns, end_ns=end_ns):
            # A frame waits until every message of its log time is in: its telemetry
            # is stamped at the same capture time and may come right after it.
            while pending and pending[0][0] < msg.log_time_ns:
                _, waiting, index = pending.pop(0)
                process(waiting, index)
            if msg.topic == telemetry_topic:
                d = msg.decode()
                s = stamp_ns(d.header)
                at = bisect.bisect_right(tel_stamps, s)
                tel_stamps.insert(at, s)
                tel_values.insert(at, _telemetry_of(d))
                # Our recorder stamps the state with the frame's sequence number.
                seqs.setdefault(s, int(getattr(d, "frame_seq", 0)))
                continue
            frames += 1
            s = stamp_ns(msg.decode().header)
            out_of_order += bool(frame_stamps) and s < frame_stamps[-1]
            frame_stamps.append(s)
            if processed_stamps is not None:
                if s in processed_stamps:
                    pending.append((msg.log_time_ns, msg, frames - 1))
                continue
            # No recorded outputs: the runner's schedule, the newest frame per tick,
            # on the log's own tick grid (from its first camera frame), whatever the
            # window: a frame belongs to the first tick at or after its capture.
            tick = anchor + max(0, -(-(s - anchor) // period)) * period
            if next_tick is not None and tick > next_tick and candidate is not None:
                pending.append(candidate)
            next_tick = tick
            candidate = (msg.log_time_ns, msg, frames - 1)
        # The last waiting frame counts only if its tick falls inside the window.
        if candidate is not None and (end_ns is None or (next_tick or 0) + stamp_to_log < end_ns):
            pending.append(candidate)
        for _, waiting, index in pending:
            process(waiting, index)
        problems = len(reader.problems)
        fmt = reader.format
        if frames == 0 and (start_s is not None or end_s is not None):
            raise ReplayError(
                f"{log_path}: no camera frame in the window [{start_s or 0:g} s, "
                f"{'end' if end_s is None else f'{end_s:g} s'})"
            )
        replayed = compared
        # The window is in log time; a recording's stamps are stream time, its log
        # times the scenario's start time on (hil.record), so move them across.
        expected = sum(
            1
            for st in (*(processed_stamps or ()), *unanswered)
            if _inside(st + stamp_to_log, start_ns, end_ns)
        )
        last_frame = max(frame_stamps) if frame_stamps else None
        in_log = set(frame_stamps)
        # A frame's decisions depend on the frames before it (the controller's state):
        # each divergence says how many recorded frames before it were not replayed.
        before = sorted(
            st
            for st in (*(processed_stamps or ()), *unanswered)
            if _inside(st + stamp_to_log, start_ns, end_ns)
        )
        done = sorted(replayed_stamps)
        for entry in divergences:
            at = int(str(entry.pop("stamp_ns")))
            missed = bisect.bisect_left(before, at) - bisect.bisect_left(done, at)
            entry["recorded_frames_skipped_before"] = missed
        not_replayed["no_frame"] = sum(
            1
            for st in processed_stamps or ()
            if _inside(st + stamp_to_log, start_ns, end_ns) and st not in in_log
        ) + sum(1 for st in unanswered if _inside(st + stamp_to_log, start_ns, end_ns))
        gaps = [
            {
                "field": g.field,
                "topic": g.topic,
                "start_s": (g.start_ns + stamp_to_log - t0) / 1e9,
                "length_s": g.length_s,
            }
            for g in (track.gaps(last_frame) if track is not None else [])
        ]
    return ReplayResult(
        log=str(log_path),
        format=fmt,
        frames=frames,
        frames_processed=processed,
        frames_without_telemetry=no_tel,
        digest=digest.hexdigest(),
        compared_frames=compared,
        divergent_frames=divergent,
        divergent_by_topic=by_topic,
        first_divergence=first,
        problems=problems,
        recorded_not_replayed=max(0, expected - replayed),
        wall_s=time.perf_counter() - wall0,
        notes=notes,
        detector=detector_name(chosen_detector),
        frames_in_telemetry_gap=in_gap,
        telemetry_gaps=gaps,
        frame_gaps=_frame_gaps(frame_stamps, t0 - stamp_to_log),
        out_of_order_frames=out_of_order,
        divergences=divergences,
        not_replayed={k: v for k, v in not_replayed.items() if v},
    )


def _frame_gaps(stamps: list[int], t0: int) -> list[dict[str, float]]:
    """Gaps between consecutive frames (by stamp) over three median periods."""
    ordered = sorted(set(stamps))
    steps = [b - a for a, b in itertools.pairwise(ordered)]
    if len(steps) < 2:
        return []
    period = sorted(steps)[len(steps) // 2]
    return [
        {"start_s": (a - t0) / 1e9, "length_s": (b - a) / 1e9}
        for a, b in itertools.pairwise(ordered)
        if b - a > 3 * period
    ]


def _setpoint_difference(
    encoded: list[tuple[str, str, bytes]], received: tuple[float, ...]
) -> tuple[str, object, object] | None:
    """Where the replayed command, as DJI's generic setpoint, differs from the received one.

    Axes are compared as float32, as ``sensor_msgs/Joy`` carries them.
    """
    fc = next((decode(d, t) for topic, t, d in encoded if topic == topics.FLIGHT_CONTROL), None)
    if fc is None:
        return None
    mine = setpoint_axes(fc)
    if mine is None:
        return None  # a yaw ANGLE command: not compared (docs/field-logs.md)
    flag = int(received[4]) & FLAG_COMPARED
    if flag != mine[4] & FLAG_COMPARED:
        return ("axes.4 (flag)", int(received[4]), mine[4])
    for i in range(4):
        if float(np.float32(mine[i])) != received[i]:
            return (f"axes.{i}", received[i], float(np.float32(mine[i])))
    return None


def _inside(stamp: int, start_ns: int | None, end_ns: int | None) -> bool:
    """Whether a stamp lies in the half-open window [start, end)."""
    return (start_ns is None or stamp >= start_ns) and (end_ns is None or stamp < end_ns)


def first_frame_stamp(reader: Any, camera: str) -> tuple[int, int]:
    """The log's first camera frame: its capture stamp, and its log time less that stamp.

    The stamp anchors the tick grid; the difference is 0 in a log stamped in stream
    time, the recording's start time in one of hil land's.
    """
    for msg in reader.messages(topics=[camera]):
        stamp = stamp_ns(msg.decode().header)
        return stamp, msg.log_time_ns - stamp
    return int(reader.start_ns), 0


def _settings(
    log_path: str | Path,
    tmap: TopicMap,
    meta: dict[str, str],
    speed_mps: float | None,
    geometry: str | None,
    policy: Policy | None,
    notes: list[str],
) -> tuple[Any, ControllerParams, Policy]:
    """Camera profile, controller constants and policy for a replay.

    Each comes from the options, else the recording's ``hil`` metadata, else the
    defaults; each fallback is noted.
    """

    def bad(key: str, value: str, expected: str) -> ReplayError:
        return ReplayError(f"{log_path}: metadata hil.{key}={value!r}, expected {expected}")

    name = tmap.camera_profile or meta.get("camera_profile")
    if name is None:
        name = tmap.profile
        notes.append(f"camera profile: none recorded, using {name}")
    elif name not in PROFILES:
        raise bad("camera_profile", name, "one of " + ", ".join(sorted(PROFILES)))
    if speed_mps is None:
        text = meta.get("speed_mps")
        if text is None:
            speed_mps = ActionMapping().horizontal_mps
            notes.append(f"speed: none recorded, using the paper's {speed_mps} m/s (--speed)")
        else:
            try:
                speed_mps = float(text)
            except ValueError:
                speed_mps = math.nan
            if not (math.isfinite(speed_mps) and speed_mps > 0):
                raise bad("speed_mps", text, "a speed > 0 in m/s")
    chosen = geometry or meta.get("geometry", "linear")
    if chosen not in ("linear", "exact"):
        raise bad("geometry", chosen, "linear or exact")
    if policy is None:
        spec = meta.get("policy", "baseline")
        policy = load_policy(spec)
    params = ControllerParams(mapping=ActionMapping(speed_mps), geometry=chosen)
    return profile_by_name(name), params, policy


def _recorded_detector(metadata: dict[str, dict[str, str]], notes: list[str]) -> str:
    """The detector a recording names: ``hil`` (in process), else ``hil_detector`` (hil up)."""
    spec = metadata.get("hil", {}).get("detector") or metadata.get("hil_detector", {}).get(
        "detector"
    )
    if spec:
        return spec
    notes.append(f"detector: none recorded, using {DEFAULT_DETECTOR} (--detector)")
    return DEFAULT_DETECTOR


def _ours(tmap: TopicMap, topic: str) -> str:
    """Our name of a recorded output topic."""
    names = {
        tmap.detection: topics.DETECTION,
        tmap.estimate: topics.TARGET_ESTIMATE,
        tmap.flight_control: topics.FLIGHT_CONTROL,
        tmap.gimbal: topics.GIMBAL_ROTATION,
    }
    return names.get(topic, topic)


#: Prefix of the replayed outputs in a ``--out`` file, beside the recorded ones.
REPLAY_PREFIX = "/replay"


def write_replay(
    log_path: str | Path, out_path: str | Path, *, overwrite: bool = False, **kwargs: Any
) -> ReplayResult:
    """Replay a log and write its messages plus the replayed outputs to an MCAP file.

    The recorded streams keep their topics; the replayed outputs go under
    `REPLAY_PREFIX` (``/replay/dji/flight_control`` beside ``/dji/flight_control``),
    so Foxglove shows both side by side.

    Args:
        log_path: The log to replay.
        out_path: The MCAP file to write.
        overwrite: Replace an existing file.
        **kwargs: Passed to `replay`.

    Returns:
        The replay's result.
    """
    from hil.log.writer import McapWriter

    if Path(out_path).exists() and Path(out_path).resolve() == Path(log_path).resolve():
        raise ReplayError(f"--out {out_path} is the log being replayed; choose another path")
    meta = {"replay_of": str(log_path)}
    # Written from a log as fast as it reads: chunks by size alone, no fsync.
    with McapWriter(
        out_path,
        overwrite=overwrite,
        metadata=meta,
        chunk_log_s=None,
        chunk_wall_s=None,
        fsync=False,
    ) as writer:
        with open_log(log_path, strict=bool(kwargs.get("strict", False))) as reader:
            for msg in reader.messages():
                writer.write_message(
                    msg.topic, msg.typename, msg.data, msg.log_time_ns, msg.publish_time_ns
                )

        also = kwargs.pop("on_step", None)

        def sink(
            result: StepResult, encoded: list[tuple[str, str, bytes]], frame: LogMessage
        ) -> None:
            # At the frame's log time, beside the recorded outputs on the same timeline.
            log_ns = frame.log_time_ns
            for topic, typename, data in encoded:
                writer.write_message(REPLAY_PREFIX + topic, typename, data, log_ns, log_ns)
            if also is not None:
                also(result, encoded, frame)

        return replay(log_path, on_step=sink, **kwargs)
