"""What a replay reads from a log: its topics, recorded outputs and received commands.

The topics are resolved through the topic map and checked before anything is read;
the recorded outputs (and, in a field log, the setpoints the aircraft received)
name the frames the recording processed and are what the replay is compared with
(`hil.replay.compare`).
"""

from __future__ import annotations

import bisect
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil import topics
from hil.capture import FrameMessageError, frame_from_message
from hil.core.controller import Telemetry
from hil.log.joy_setpoint import answered_frames, setpoint_stamp
from hil.log.reader import LogMessage, LogReader
from hil.log.telemetry import TelemetryTrack
from hil.log.topic_map import TopicMap, check_topic_map
from hil.msgs.cdr import stamp_ns
from hil.pipeline import Frame
from hil.replay.result import ReplayError

__all__ = [
    "Commands",
    "RecordedOutputs",
    "StateHistory",
    "Streams",
    "first_frame_stamp",
    "frame_from",
    "read_commands",
    "read_outputs",
    "resolve_streams",
]


@dataclass(frozen=True, slots=True)
class Streams:
    """The topics a replay reads, and its window in log time.

    Attributes:
        camera: The camera topic.
        telemetry_topic: The ``UavState`` topic; None with a ``[telemetry]`` section.
        telemetry_topics: Every telemetry topic read (the section's, or the one above).
        outputs: The recorded output topics compared (those in the log and read).
        log_start_ns: The log's start.
        start_ns: Window start (inclusive), or None.
        end_ns: Window end (exclusive), or None.
    """

    camera: str
    telemetry_topic: str | None
    telemetry_topics: list[str]
    outputs: list[str]
    log_start_ns: int
    start_ns: int | None
    end_ns: int | None


def resolve_streams(
    log_path: str | Path,
    tmap: TopicMap,
    reader: LogReader,
    track: TelemetryTrack | None,
    *,
    only_topics: Collection[str] | None,
    start_s: float | None,
    end_s: float | None,
) -> Streams:
    """Resolve and check the topics of a replay against the open log.

    Args:
        log_path: The log (for the error messages).
        tmap: Its topic map.
        reader: The open log.
        track: The map's ``[telemetry]`` track, or None (``UavState``).
        only_topics: ``--topics``, or None for every topic.
        start_s: Window start, seconds from the log start, or None.
        end_s: Window end, seconds from the log start, or None.

    Returns:
        The streams.

    Raises:
        ReplayError: No camera or telemetry topic, or ``--topics`` leaves one out.
    """
    check_topic_map(tmap, reader)
    camera = tmap.camera_topic(reader)
    if camera is None:
        raise ReplayError(tmap.no_camera(log_path, reader))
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
    return Streams(
        camera=camera,
        telemetry_topic=telemetry_topic,
        telemetry_topics=telemetry_topics,
        outputs=[
            t
            for t in (tmap.detection, tmap.estimate, tmap.flight_control, tmap.gimbal)
            if t in reader.topics and (only_topics is None or t in only_topics)
        ],
        log_start_ns=t0,
        start_ns=None if start_s is None else t0 + round(start_s * 1e9),
        end_ns=None if end_s is None else t0 + round(end_s * 1e9),
    )


@dataclass(frozen=True, slots=True)
class RecordedOutputs:
    """The outputs a log recorded, keyed by the capture stamp they descend from.

    Attributes:
        by_stamp: Stamp → our topic name → ``(type, CDR bytes)``.
        seqs: Stamp → the frame's recorded sequence number.
        processed: The stamps of the frames the recording processed (those with a
            flight-control output), or None when it recorded no commands.
    """

    by_stamp: dict[int, dict[str, tuple[str, bytes]]]
    seqs: dict[int, int]
    processed: set[int] | None


def read_outputs(reader: LogReader, tmap: TopicMap, streams: Streams) -> RecordedOutputs:
    """Read the recorded outputs from the window's start to the log's end.

    Args:
        reader: The open log.
        tmap: Its topic map (the log's names of our outputs).
        streams: The replay's streams.

    Returns:
        The recorded outputs.
    """
    names = {
        tmap.detection: topics.DETECTION,
        tmap.estimate: topics.TARGET_ESTIMATE,
        tmap.flight_control: topics.FLIGHT_CONTROL,
        tmap.gimbal: topics.GIMBAL_ROTATION,
    }
    by_stamp: dict[int, dict[str, tuple[str, bytes]]] = {}
    seqs: dict[int, int] = {}
    for msg in reader.messages(topics=streams.outputs, start_ns=streams.start_ns, end_ns=None):
        d = msg.decode()
        s = stamp_ns(d.header)
        by_stamp.setdefault(s, {})[names.get(msg.topic, msg.topic)] = (msg.typename, msg.data)
        seqs[s] = int(d.frame_seq)
    processed = (
        set(by_stamp) if any(topics.FLIGHT_CONTROL in v for v in by_stamp.values()) else None
    )
    return RecordedOutputs(by_stamp, seqs, processed)


@dataclass(frozen=True, slots=True)
class Commands:
    """The setpoints the aircraft received (DJI's generic setpoint), by frame answered.

    Attributes:
        by_frame: Capture stamp of the frame answered → the first five axes.
        unanswered: Send times of setpoints whose frame is not in the log.
    """

    by_frame: dict[int, tuple[float, ...]]
    unanswered: list[int]


def read_commands(
    reader: LogReader, streams: Streams, topic: str | None, stamp_to_log: int
) -> Commands:
    """Read the received setpoints and key each by the frame it answers.

    Args:
        reader: The open log.
        streams: The replay's streams.
        topic: The ``[telemetry.commands]`` topic, or None when not compared.
        stamp_to_log: Log time less capture stamp (`first_frame_stamp`).

    Returns:
        The commands (empty without a topic, or when the log lacks it).
    """
    by_frame: dict[int, tuple[float, ...]] = {}
    unanswered: list[int] = []
    if topic is None or topic not in reader.topics:
        return Commands(by_frame, unanswered)
    sent: dict[int, tuple[float, ...]] = {}
    for msg in reader.messages(topics=[topic], start_ns=streams.start_ns):
        d = msg.decode()
        if len(d.axes) >= 5:
            at = setpoint_stamp(stamp_ns(d.header), msg.log_time_ns, stamp_to_log)
            sent[at] = tuple(float(a) for a in d.axes[:5])
    if sent:
        captured = sorted(
            {stamp_ns(m.decode().header) for m in reader.messages(topics=[streams.camera])}
        )
        order = sorted(sent)
        for at, frame in zip(order, answered_frames(order, captured), strict=True):
            if frame is None:
                unanswered.append(at)
            else:
                by_frame[frame] = sent[at]
    return Commands(by_frame, unanswered)


def first_frame_stamp(reader: Any, camera: str) -> tuple[int, int]:
    """The log's first camera frame: its capture stamp, and its log time less that stamp.

    The stamp anchors the tick grid; the difference is 0 in a log stamped in stream
    time, the recording's start time in one of hil land's.

    Args:
        reader: The open log.
        camera: Its camera topic.

    Returns:
        ``(stamp, log time - stamp)``; the log's start and 0 without frames.
    """
    for msg in reader.messages(topics=[camera]):
        stamp = stamp_ns(msg.decode().header)
        return stamp, msg.log_time_ns - stamp
    return int(reader.start_ns), 0


class StateHistory:
    """The recorded ``UavState`` messages: the newest at or before a frame's stamp."""

    def __init__(self) -> None:
        """Start empty."""
        self._stamps: list[int] = []  # sorted
        self._values: list[Telemetry] = []

    def add(self, decoded: Any) -> int:
        """Take in one decoded ``hil_msgs/msg/UavState``; return its stamp."""
        s = stamp_ns(decoded.header)
        at = bisect.bisect_right(self._stamps, s)
        self._stamps.insert(at, s)
        self._values.insert(at, telemetry_of(decoded))
        return s

    def at(self, stamp: int) -> tuple[Telemetry | None, str]:
        """The newest state at or before a stamp, or None and ``"before"``."""
        at = bisect.bisect_right(self._stamps, stamp)
        return (self._values[at - 1], "") if at else (None, "before")


def telemetry_of(decoded: Any) -> Telemetry:
    """Controller telemetry from a ``hil_msgs/msg/UavState``."""
    return Telemetry(
        height_m=float(decoded.altitude_m),
        gimbal_pitch_deg=float(decoded.gimbal_pitch_deg),
        yaw_deg=float(decoded.yaw_deg),
        velocity_mps=(float(decoded.velocity.x), float(decoded.velocity.y)),
        landed=bool(decoded.landed),
    )


def frame_from(msg: LogMessage, telemetry: Telemetry, seq: int) -> Frame:
    """Build the pipeline's `Frame` from a camera message (`hil.capture`)."""
    decoded = msg.decode()
    try:
        return frame_from_message(
            msg.typename, decoded, seq, stamp_ns(decoded.header), telemetry, msg.topic
        )
    except FrameMessageError as exc:
        raise ReplayError(str(exc)) from None
