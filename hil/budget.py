"""``hil budget``: the 8 FPS latency verdict over a log, from its stage timings or its stamps.

Where the log carries ``hil_msgs/msg/StageTiming`` (one per processed frame: stage
names and wall-clock durations; hil's runner publishes it, and so may any runner,
docs/budget.md) they are judged with `hil.core.budget`. End to end is, per frame, the
sum of its stages; a log whose timings include a ``transport`` or ``apply`` stage (a
run over Zenoh, where the bridge stamps when it applied the command) therefore
measures capture → command applied, and a log from an in-process run measures the
runner's own work.

Where it carries none (a foreign runner's recording), end to end comes from the
stamps every runner must keep (docs/wire.md): each flight command is stamped with its
frame's capture stamp (``header.stamp``) and carries its ``frame_seq``; the frame is
the camera image with that capture stamp (or, failing that, the image stamped like
the ``/uav/state`` of that ``frame_seq``), and its end to end is the command's
publication time minus the image's (the attachments' source timestamps, which a
recording keeps as ``publish_time``: the host's real-time clock). No stage detail
then, only end to end, judged the same way (`stamp_latencies`).
"""

from __future__ import annotations

import bisect
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil import topics
from hil.core.budget import BudgetReport, budget_report
from hil.errors import HilError, UsageError
from hil.log.joy_setpoint import answered_frames, setpoint_stamp
from hil.log.reader import LogReader, open_log
from hil.log.reader_base import LogMessage
from hil.log.topic_map import TopicMap, load_topic_map
from hil.msgs import stamp_ns
from hil.sim.pipeline_params import PIPELINE_BOUNDS, LatencyDist
from hil.tomltable import shown

__all__ = [
    "SOURCE_STAGE_TIMING",
    "SOURCE_STAMPS",
    "LogBudget",
    "budget_from_log",
    "detector_of_log",
    "latency_profile",
    "log_budget",
    "parse_duration_ns",
    "parse_stage_budget",
    "setpoint_latencies",
    "stamp_latencies",
]

#: Where `log_budget` found its samples.
SOURCE_STAGE_TIMING = "stage_timing"
SOURCE_STAMPS = "stamps"
_IMAGES = (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW)

_DURATION = re.compile(r"^\s*([0-9]*\.?[0-9]+)\s*(ns|us|µs|ms|s)\s*$")
#: The longest stage budget: an hour (a longer one is a typo, and 1e400 s overflows).
MAX_DURATION_NS = 3600 * 10**9
_UNIT_NS = {"ns": 1, "us": 1_000, "µs": 1_000, "ms": 1_000_000, "s": 1_000_000_000}


def parse_duration_ns(text: str) -> int:
    """Parse ``50ms``, ``1.5 ms``, ``800us``, ``0.1s`` into nanoseconds."""
    m = _DURATION.match(text)
    if m is None:
        raise UsageError(f"bad duration {text!r}, expected a number with ns, us, ms or s")
    value = float(m.group(1)) * _UNIT_NS[m.group(2)]
    if not value <= MAX_DURATION_NS:  # also inf: 400 nines overflow a float
        raise UsageError(f"bad duration {shown(text)}, expected at most 3600 s")
    return round(value)


def parse_stage_budget(text: str) -> tuple[str, int]:
    """Parse ``--stage-budget detect=50ms``."""
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise UsageError(f"bad --stage-budget {text!r}, expected STAGE=DURATION, e.g. detect=50ms")
    try:
        return name.strip(), parse_duration_ns(value)
    except UsageError as exc:
        raise UsageError(f"--stage-budget {shown(name.strip())}: {exc}") from None


@dataclass(frozen=True)
class LogBudget:
    """The budget of a log and where its samples came from.

    Attributes:
        report: The verdict.
        skipped: Malformed timing messages counted and skipped (`budget_from_log`).
        source: ``stage_timing`` (the stages and their sum) or ``stamps`` (end to end
            only, from the capture and command stamps).
        unmatched: With ``stamps``: flight commands whose frame is not in the log
            (no image with its capture stamp, nor one for its ``frame_seq``), or
            published before it; not judged, counted.
    """

    report: BudgetReport
    skipped: int
    source: str
    unmatched: int = 0


def budget_from_log(
    path: str | Path, fps: float = 8.0, stage_budgets_ns: Mapping[str, int] | None = None
) -> tuple[BudgetReport, int]:
    """Judge the latencies recorded in a log (`log_budget`): the report and the skipped."""
    found = log_budget(path, fps, stage_budgets_ns)
    return found.report, found.skipped


def log_budget(
    path: str | Path,
    fps: float = 8.0,
    stage_budgets_ns: Mapping[str, int] | None = None,
    topic_map: str | Path | None = None,
) -> LogBudget:
    """Judge a log's stage timings, or without any, its capture and command stamps.

    ``topic_map`` (``--topic-map``, `hil.log.topic_map.load_topic_map`) names a
    foreign log's camera and commands as for ``hil replay``: with a
    ``[telemetry.commands]`` topic (DJI's generic setpoint, ``sensor_msgs/Joy``) each
    setpoint's frame is found as the replay finds it (`setpoint_latencies`).

    Returns:
        The report, how many malformed timing messages (stage names and durations of
        different lengths, negative durations, messages the log reader could not use)
        were counted and skipped, the source, and the unmatched commands.

    Raises:
        UsageError: The log has neither usable stage timings nor commands with their
            frames; or ``--stage-budget`` names a stage it does not time.
    """
    tmap = None if topic_map is None else load_topic_map(topic_map)  # bad: one line, first
    stages, e2e, skipped, seen = _stage_timings(path)
    if not seen:  # no runner's stage timing at all: a foreign runner's log
        return _from_stamps(path, fps, stage_budgets_ns, tmap)
    if not e2e:
        raise UsageError(f"{path}: no {topics.STAGE_TIMING} messages to judge")
    unknown = set(stage_budgets_ns or {}) - set(stages)
    if unknown:
        raise UsageError(
            f"--stage-budget names {sorted(unknown)}, but {path} times only {sorted(stages)}"
        )
    report = budget_report(stages, e2e, fps, stage_budgets_ns)
    return LogBudget(report, skipped, SOURCE_STAGE_TIMING)


def _stage_timings(path: str | Path) -> tuple[dict[str, list[int]], list[int], int, int]:
    """A log's stage samples, end-to-end sums, skipped and seen timing messages."""
    stages: dict[str, list[int]] = {}
    e2e: list[int] = []
    skipped = seen = 0
    with open_log(path) as reader:
        for msg in reader.messages(topics=[topics.STAGE_TIMING]):
            seen += 1
            timing = msg.decode()
            durations = [int(d) for d in timing.duration_ns]
            if len(durations) != len(timing.stage) or any(d < 0 for d in durations):
                skipped += 1
                continue
            for name, d in zip(timing.stage, durations, strict=True):
                stages.setdefault(str(name), []).append(d)
            e2e.append(sum(durations))
        # A timing message the reader had to skip (it does not decode) is a frame not
        # judged either: counted, never dropped in silence; so is a damaged part of the
        # file that lost messages (once: how many of them were timings is unknown).
        for problem in reader.problems:
            if problem.topic == topics.STAGE_TIMING:
                skipped += 1 if problem.messages is None else problem.messages
                seen += 1
            elif problem.topic is None and problem.messages != 0:
                skipped += 1
    return stages, e2e, skipped, seen


def _from_stamps(
    path: str | Path,
    fps: float,
    stage_budgets_ns: Mapping[str, int] | None,
    tmap: TopicMap | None,
) -> LogBudget:
    """`log_budget` for a log without stage timings: end to end from the stamps."""
    if stage_budgets_ns:
        raise UsageError(
            f"--stage-budget names {sorted(stage_budgets_ns)}, but {path} has no "
            f"{topics.STAGE_TIMING}: only end to end can be judged (docs/budget.md)"
        )
    spec = None if tmap is None else tmap.telemetry_spec
    joy = None if spec is None or "commands" not in spec.fields else spec.fields["commands"].topic
    commands = joy or topics.FLIGHT_CONTROL
    with open_log(path) as reader:
        if tmap is None:
            wanted = [*_IMAGES, topics.UAV_STATE, topics.FLIGHT_CONTROL]
            e2e, unmatched = stamp_latencies(reader.messages(topics=wanted))
        else:
            camera = tmap.camera_topic(reader)
            if camera is None:
                raise UsageError(tmap.no_camera(path, reader))
            if joy is not None:
                e2e, unmatched = setpoint_latencies(reader, camera, joy)
            else:  # hil's own commands under the map's names
                commands = tmap.flight_control
                wanted = [camera, tmap.telemetry, commands]
                e2e, unmatched = stamp_latencies(
                    reader.messages(topics=wanted), images=(camera,), state=tmap.telemetry
                )
    if not e2e:
        raise UsageError(
            f"{path}: no {topics.STAGE_TIMING} messages, and no {commands} "
            f"command whose camera frame is in the log, to judge"
        )
    return LogBudget(budget_report({}, e2e, fps), 0, SOURCE_STAMPS, unmatched)


def stamp_latencies(
    messages: Iterable[LogMessage],
    images: tuple[str, ...] = _IMAGES,
    state: str = topics.UAV_STATE,
) -> tuple[list[int], int]:
    """End to end per frame: its first flight command's publication minus its image's.

    A later command from the same frame (a runner repeating its last decision while
    no new frame came, as examples/external_runner.py does at each decision tick) is
    a repeat, not that frame's latency again: it is left out, and not counted.

    Args:
        messages: A log's camera images, ``/uav/state`` and flight commands.
        images: The camera topics (a topic map's camera, or hil's).
        state: The ``UavState`` topic.

    Returns:
        The latencies (ns), in command order, and the commands not judged: no image
        of theirs in the log, or one published after them (clocks that disagree).
    """
    captured_at: dict[int, int] = {}  # capture stamp -> the image's publication time
    states: dict[int, int] = {}  # frame_seq -> its capture stamp
    commands: list[tuple[int, int, int]] = []  # (stamp, frame_seq, publication)
    for msg in messages:
        decoded: Any = msg.decode()
        stamp = stamp_ns(decoded.header)
        if msg.topic in images:
            captured_at.setdefault(stamp, msg.publish_time_ns)
        elif msg.topic == state:
            states.setdefault(int(decoded.frame_seq), stamp)
        else:
            commands.append((stamp, int(decoded.frame_seq), msg.publish_time_ns))
    e2e: list[int] = []
    unmatched = 0
    judged: set[int] = set()  # the images whose first command was judged
    for stamp, seq, published in commands:
        image = stamp if stamp in captured_at else states.get(seq)
        captured = None if image is None else captured_at.get(image)
        if image is None or captured is None or published < captured:
            unmatched += 1
            continue
        if image not in judged:
            judged.add(image)
            e2e.append(published - captured)
    return e2e, unmatched


def setpoint_latencies(reader: LogReader, camera: str, topic: str) -> tuple[list[int], int]:
    """End to end per frame of DJI's generic setpoints (``sensor_msgs/Joy``) in a log.

    Each setpoint's frame is the one ``hil replay`` compares it with
    (`hil.log.joy_setpoint`): its send time (`setpoint_stamp`: the header stamp, or
    for an unset one its log time moved onto the frames' clock by the first frame,
    as `hil.replay.sources.first_frame_stamp` moves it) names the newest
    frame captured at or before it (`answered_frames`), exactly its own frame for a
    sender that stamps each setpoint with its frame's capture stamp. The latency is
    the first setpoint's arrival for that frame (its log time: the recorder's clock)
    less the frame's capture stamp moved onto that clock by the frames' least log
    time less stamp (the frame that reached the recorder soonest: the camera's
    clock and the recorder's differ by a constant; docs/decisions.md), never below 0.

    Args:
        reader: The open log.
        camera: Its camera topic (raw or compressed).
        topic: The setpoints' topic (``[telemetry.commands]``).

    Returns:
        The latencies (ns), in sending order, and the setpoints not judged: no frame
        of theirs in the log, or axes short of the flag. A repeat (the frame's
        setpoint again, as a sender between frames keeps its last one) is left out
        and not counted.
    """
    offset: int | None = None  # the recorder's clock less the frames' stamps, least
    first: int | None = None  # the same for the log's first frame: the replay's rule
    stamps: set[int] = set()
    for msg in reader.messages(topics=[camera]):
        stamp = stamp_ns(msg.decode().header)
        stamps.add(stamp)
        first = msg.log_time_ns - stamp if first is None else first
        offset = msg.log_time_ns - stamp if offset is None else min(offset, msg.log_time_ns - stamp)
    frames = sorted(stamps)
    sent: list[tuple[int, int]] = []  # (send time on the frames' clock, log time)
    short = 0
    for msg in reader.messages(topics=[topic]):
        joy: Any = msg.decode()
        if len(joy.axes) < 5:
            short += 1
            continue
        sent.append(
            (setpoint_stamp(stamp_ns(joy.header), msg.log_time_ns, first or 0), msg.log_time_ns)
        )
    sent.sort()
    answers = answered_frames([at for at, _ in sent], frames)
    e2e: list[int] = []
    unmatched, judged = short, set()
    for (at, log_ns), frame in zip(sent, answers, strict=True):
        if frame is None:  # a repeat of the frame just answered, or no frame at all
            i = bisect.bisect_right(frames, at) - 1
            unmatched += 0 if i >= 0 and frames[i] in judged else 1
        else:
            judged.add(frame)
            e2e.append(max(0, log_ns - (frame + (offset or 0))))
    return e2e, unmatched


def detector_of_log(path: str | Path) -> dict[str, str]:
    """Which detector a recording ran, and on what device (its metadata; docs/decisions.md).

    ``hil land --record`` writes ``detector`` and ``detector_device`` into the ``hil``
    record, ``hil up --record`` a ``hil_detector`` record from the runner's report.

    Returns:
        ``detector``, ``device`` (and ``device_note`` when known); empty for a log
        that says neither (older recordings, field logs).
    """
    with open_log(path) as reader:
        live = reader.metadata.get("hil_detector", {})
        own = reader.metadata.get("hil", {})
    if live.get("detector"):
        found = {"detector": live["detector"], "device": live.get("detector_device", "")}
        if live.get("detector_device_note"):
            found["device_note"] = live["detector_device_note"]
        return found
    if own.get("detector"):
        return {"detector": own["detector"], "device": own.get("detector_device", "")}
    return {}


def latency_profile(path: str | Path) -> LatencyDist:
    """A recording's stage timings as an empirical ``process_latency_ms`` (``--latency-profile``).

    Each timed frame's end to end, the sum of its stages as `log_budget` judges it
    (frame → command decided; over Zenoh from the camera's publication), is one
    sample in ms; the loop draws one per camera frame from the run's seed
    (`hil.sim.pipeline_timing`). Malformed timing messages are left out, as
    `log_budget` leaves them.

    Raises:
        UsageError: The log has no usable ``StageTiming`` (a foreign runner's log:
            stamps give no per-frame work), more samples than a profile holds, or a
            sample over a profile's largest latency.
        NotALogError: The path is not a log (and the other errors of `open_log`).
    """
    where = f"--latency-profile {path}"
    try:
        _, e2e, _, _ = _stage_timings(path)
    except HilError as exc:  # not a log, unreadable: the same line, naming the option
        raise UsageError(f"--latency-profile: {exc}") from None
    if not e2e:
        raise UsageError(
            f"{where}: no usable {topics.STAGE_TIMING} messages: a profile is the stage "
            "timings of a recording (hil record, hil up --record, hil land --record)"
        )
    count = PIPELINE_BOUNDS["[pipeline] latency_ms samples count"]
    if not count.contains(len(e2e)):
        raise UsageError(f"{where}: {len(e2e)} timed frames, expected {count.expected}")
    ms = PIPELINE_BOUNDS["[pipeline] latency_ms mean, sd, samples"]
    samples = tuple(d / 1e6 for d in e2e)
    worst = max(samples)
    if not ms.contains(worst):
        raise UsageError(f"{where}: a frame took {worst:.1f} ms, expected {ms.expected}")
    return LatencyDist("empirical", samples_ms=samples)
