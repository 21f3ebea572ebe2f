"""One replay of one log, in steps: open, frames, step (and compare), result.

`ReplaySession` holds the state of a replay: the open log, the recorded outputs and
commands it is compared with, the pipeline, the digest and the tallies. `replay` is
the driver over it that ``hil replay`` and the tools call.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from collections.abc import Callable, Collection, Iterator
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType
from typing import Self

from hil.core.controller import Telemetry
from hil.detect.errors import FrameDecodeError
from hil.detect.registry import detector_name, load_detector
from hil.log.info import sequence_lost
from hil.log.reader import LogMessage, LogProblem, LogReader, open_log
from hil.log.telemetry import TelemetryTrack
from hil.log.telemetry_spec import FieldSpec
from hil.log.topic_map import TopicMap, load_topic_map
from hil.msgs.cdr import stamp_ns
from hil.outputs import Digest
from hil.pipeline import Pipeline, StepResult
from hil.policy.protocol import Policy
from hil.replay.compare import Comparison
from hil.replay.result import ReplayError, ReplayResult
from hil.replay.schedule import TickSchedule, frame_gaps, inside
from hil.replay.settings import recorded_detector, replay_settings
from hil.replay.sources import (
    StateHistory,
    first_frame_stamp,
    frame_from,
    read_commands,
    read_outputs,
    resolve_streams,
)

__all__ = ["WARM_UP_NOTE", "OnStep", "ReplaySession", "replay"]

#: Starts the note of a windowed replay warmed up on the frames before its start.
WARM_UP_NOTE = "warmed up on"

#: Called with each step, its encoded outputs and the log's message of its frame.
OnStep = Callable[[StepResult, list[tuple[str, str, bytes]], LogMessage], None]

#: A frame to process: (log time, message, index of the frame in the log).
_Pending = tuple[int, LogMessage, int]


class ReplaySession:
    """A replay of one log through the current pipeline, open loop.

    Use as a context manager (it opens the log and reads what the replay is compared
    with), feed every frame of `frames` to `step`, then take the `result`. The
    arguments are `replay`'s.
    """

    def __init__(
        self,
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
        on_step: OnStep | None = None,
        warm_up: bool = True,
    ) -> None:
        """Load the topic map; nothing of the log is read until the session opens."""
        self._wall0 = time.perf_counter()
        self._log_path = log_path
        self._tmap = load_topic_map(topic_map) if topic_map is not None else TopicMap()
        self._start_s, self._end_s = start_s, end_s
        self._rate = rate
        self._only_topics = only_topics
        self._strict = strict
        self._options = (policy, speed_mps, geometry, detector)
        self._on_step = on_step
        # A window's frames depend on the controller's state from the frames before it.
        self._warm = warm_up and bool(start_s)
        self._warmed = 0
        self._stack = ExitStack()
        self.notes: list[str] = []
        # The tallies over the frames.
        self._frames = self._processed = self._no_tel = self._in_gap = 0
        self._out_of_order = 0
        self._frame_stamps: list[int] = []
        self._frame_seqs: list[int] = []  # the log's sequence numbers (ROS 1: header.seq)
        self._not_replayed = dict.fromkeys(
            ("no_frame", "telemetry_gap", "no_telemetry", "nan_telemetry", "bad_image"), 0
        )
        # Frames whose state holds NaN or inf, per telemetry topic: (count, first stamp).
        self._nan: dict[str, tuple[int, int]] = {}
        self._paced_from: tuple[int, float] | None = None
        self._digest = Digest()

    def __enter__(self) -> Self:
        """Open the log and read what the replay needs before its first frame."""
        try:
            self._reader: LogReader = self._stack.enter_context(
                open_log(self._log_path, strict=self._strict)
            )
            self._open()
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        """Close the log."""
        self._stack.close()

    def _open(self) -> None:
        """Resolve the topics, read the recorded outputs and commands, build the pipeline."""
        reader, tmap = self._reader, self._tmap
        section = tmap.telemetry_spec
        self._track = TelemetryTrack(section) if section is not None else None
        self._streams = resolve_streams(
            self._log_path,
            tmap,
            reader,
            self._track,
            only_topics=self._only_topics,
            start_s=self._start_s,
            end_s=self._end_s,
        )
        # Warming up, the outputs and commands before the window are read too: they
        # name the frames the recording processed there (the frames to warm up on).
        self._read_from = (
            dataclasses.replace(self._streams, start_ns=None) if self._warm else self._streams
        )
        self._recorded = read_outputs(reader, tmap, self._read_from)
        self._seqs = dict(self._recorded.seqs)
        self._anchor, self._stamp_to_log = first_frame_stamp(reader, self._streams.camera)
        if self._track is not None:
            # The whole of every stream, whatever the window: a frame at the window's
            # edge interpolates between samples on both sides of it. A message without
            # a header is placed at its log time, moved onto the frames' stamp clock.
            for msg in reader.messages(topics=self._streams.telemetry_topics):
                self._track.add(
                    msg.topic, msg.typename, msg.decode(), msg.log_time_ns - self._stamp_to_log
                )
        self._read_commands(section.fields.get("commands") if section is not None else None)
        self._states = StateHistory()
        policy, speed_mps, geometry, detector = self._options
        meta = reader.metadata.get("hil", {})
        profile, params, chosen_policy = replay_settings(
            self._log_path, tmap, meta, speed_mps, geometry, policy, self.notes
        )
        spec = detector or recorded_detector(reader.metadata, self.notes)
        self._detector = load_detector(spec)
        self._pipeline = Pipeline(self._detector, chosen_policy, params, profile)
        self._comparison = Comparison(
            log_start_ns=reader.start_ns,
            stamp_to_log=self._stamp_to_log,
            commands_topic=self._commands_topic if self._commands.by_frame else None,
            track=self._track,
            tolerance=self._tolerance,
        )

    def _read_commands(self, commands: FieldSpec | None) -> None:
        """The received setpoints (``[telemetry.commands]``), and the frames they name."""
        topic = commands.topic if commands is not None else None
        only = self._only_topics
        if topic is not None and (only is not None and topic not in only):
            topic = None  # --topics left the commands out: not compared
        self._commands_topic: str | None = topic
        self._tolerance = commands.tolerance if commands is not None else 0.0
        if topic is not None and self._tolerance > 0:
            self.notes.append(
                f"received setpoints on {topic} compared within {self._tolerance:g} per axis "
                "(the topic map's telemetry.commands.tolerance)"
            )
        self._commands = read_commands(self._reader, self._read_from, topic, self._stamp_to_log)
        # The stamps of the frames the recording processed: its outputs name them,
        # else the received setpoints do (they name the frames the runner processed).
        self._processed_stamps = self._recorded.processed
        self._unanswered = self._commands.unanswered
        if self._processed_stamps is None and self._commands.by_frame:
            self._processed_stamps = set(self._commands.by_frame)
        else:
            self._unanswered = []  # hil's recorded outputs name the frames

    def frames(self) -> Iterator[tuple[LogMessage, int]]:
        """The frames to process, in order, with each one's index in the log.

        Reading the frames also takes in the recorded ``UavState`` messages between
        them, so step each frame before asking for the next. Warming up, the frames
        before the window come first (`step` runs them without comparing them).
        """
        streams = self._streams
        window_start = streams.start_ns
        telemetry_topic = streams.telemetry_topic
        read = [streams.camera] if telemetry_topic is None else [streams.camera, telemetry_topic]
        pending: deque[_Pending] = deque()
        ticks: TickSchedule[_Pending] = TickSchedule(self._anchor)
        seen = 0  # frames read: a frame's index in the log (in the window when cold)
        for msg in self._reader.messages(
            topics=read, start_ns=self._read_from.start_ns, end_ns=streams.end_ns
        ):
            # A frame waits until every message of its log time is in: its telemetry
            # is stamped at the same capture time and may come right after it.
            while pending and pending[0][0] < msg.log_time_ns:
                _, waiting, index = pending.popleft()
                yield waiting, index
            if msg.topic == telemetry_topic:
                d = msg.decode()
                s = self._states.add(d)
                # Our recorder stamps the state with the frame's sequence number.
                self._seqs.setdefault(s, int(getattr(d, "frame_seq", 0)))
                continue
            seen += 1
            s = stamp_ns(msg.decode().header)
            if not self._warm or inside(msg.log_time_ns, window_start, None):
                self._frames += 1
                self._out_of_order += bool(self._frame_stamps) and s < self._frame_stamps[-1]
                self._frame_stamps.append(s)
                self._frame_seqs.append(msg.sequence)
            frame = (msg.log_time_ns, msg, seen - 1)
            if self._processed_stamps is not None:
                if s in self._processed_stamps:
                    pending.append(frame)
                continue
            # No recorded outputs: the runner's schedule, the newest frame per tick.
            done = ticks.offer(s, frame)
            if done is not None:
                pending.append(done)
        last = ticks.last(streams.end_ns, self._stamp_to_log)
        if last is not None:
            pending.append(last)
        for _, waiting, index in pending:
            yield waiting, index

    def _non_finite_topic(self, tel: Telemetry) -> str | None:
        """The topic of the first NaN or infinite number in a state, or None."""
        values = {
            "height": (tel.height_m,),
            "gimbal": (tel.gimbal_pitch_deg,),
            "attitude": (tel.yaw_deg,),
            "velocity": tel.velocity_mps,
        }
        for name, numbers in values.items():
            if all(math.isfinite(v) for v in numbers):
                continue
            if self._track is not None:
                return self._track.spec.fields[name].topic
            return self._streams.telemetry_topic or "?"
        return None

    def _nan_notes(self) -> list[str]:
        """``N frames skipped: NaN telemetry in <topic> at t=... s`` per topic."""
        origin = self._streams.log_start_ns - self._stamp_to_log
        return [
            f"{count} frames skipped: NaN telemetry in {topic} at t={(first - origin) / 1e9:.3f} s"
            " (the first; the state holds NaN or inf)"
            for topic, (count, first) in sorted(self._nan.items())
        ]

    def _telemetry_at(self, stamp: int) -> tuple[Telemetry | None, str]:
        if self._track is not None:
            return self._track.at(stamp)
        return self._states.at(stamp)

    def step(self, msg: LogMessage, index: int) -> StepResult | None:
        """Run one frame through the pipeline and compare its outputs with the log's.

        Args:
            msg: The frame's camera message.
            index: Its index among the log's frames (its sequence number when the
                log recorded none).

        Returns:
            The step, or None for a frame skipped (no telemetry, unusable image).
        """
        stamp = stamp_ns(msg.decode().header)
        if self._warm and not inside(msg.log_time_ns, self._streams.start_ns, None):
            return self._warm_step(msg, stamp, index)
        recorded = self._recorded.by_stamp
        received = self._commands.by_frame
        tel, why = self._telemetry_at(stamp)
        if tel is None:
            if why == "gap":
                self._in_gap += 1
            else:
                self._no_tel += 1
            if stamp in recorded or stamp in received:
                self._not_replayed["telemetry_gap" if why == "gap" else "no_telemetry"] += 1
            return None
        topic = self._non_finite_topic(tel)
        if topic is not None:  # NaN in, NaN commands out: skipped and noted, never flown
            count, first = self._nan.get(topic, (0, stamp))
            self._nan[topic] = (count + 1, first)
            if stamp in recorded or stamp in received:
                self._not_replayed["nan_telemetry"] += 1
            return None
        self._pace(stamp)
        try:
            result = self._pipeline.step(frame_from(msg, tel, self._seqs.get(stamp, index)))
        except (FrameDecodeError, ReplayError) as exc:
            # A bad image is one bad message: counted, skipped, fatal only if strict.
            self._reader.report_problem(
                LogProblem("bad-payload", str(exc), topic=msg.topic, log_time_ns=msg.log_time_ns)
            )
            if stamp in recorded or stamp in received:
                self._not_replayed["bad_image"] += 1
            return None
        encoded = self._digest.add_step(result)
        self._processed += 1
        if self._on_step is not None:
            self._on_step(result, encoded, msg)
        self._comparison.frame(
            stamp, result.frame_seq, encoded, recorded.get(stamp, {}), received.get(stamp), tel
        )
        return result

    def _warm_step(self, msg: LogMessage, stamp: int, index: int) -> StepResult | None:
        """Run a frame before the window: the controller's state only, nothing tallied."""
        tel, _ = self._telemetry_at(stamp)
        if tel is None:
            return None
        try:
            result = self._pipeline.step(frame_from(msg, tel, self._seqs.get(stamp, index)))
        except (FrameDecodeError, ReplayError):
            return None  # as in the window, a bad image is skipped (counted only there)
        self._warmed += 1
        return result

    def _pace(self, stamp: int) -> None:
        """Under ``rate``, wait until the frame's time on the wall clock."""
        if self._rate is None:
            return
        self._paced_from = self._paced_from or (stamp, time.perf_counter())
        start_stamp, start_wall = self._paced_from
        delay = start_wall + (stamp - start_stamp) / 1e9 / self._rate - time.perf_counter()
        if delay > 0:
            time.sleep(delay)

    def result(self) -> ReplayResult:
        """The replay's result, once every frame is stepped (the log still open).

        Raises:
            ReplayError: A window given holds no camera frame.
        """
        reader, streams, comparison = self._reader, self._streams, self._comparison
        start_s, end_s = self._start_s, self._end_s
        problems = len(reader.problems)
        if self._warmed:
            self.notes.append(
                f"{WARM_UP_NOTE} {self._warmed} frames before the window's start (replayed, "
                "not compared: the controller's state at the window's start)"
            )
        if self._frames == 0 and (start_s is not None or end_s is not None):
            raise ReplayError(
                f"{self._log_path}: no camera frame in the window [{start_s or 0:g} s, "
                f"{'end' if end_s is None else f'{end_s:g} s'})"
            )
        # The window is in log time; a recording's stamps are stream time, its log
        # times the scenario's start time on (hil.record), so move them across.
        named = self._processed_stamps or set()
        in_window = sorted(
            st
            for st in (*named, *self._unanswered)
            if inside(st + self._stamp_to_log, streams.start_ns, streams.end_ns)
        )
        comparison.count_skipped_before(in_window)
        not_replayed = self._not_replayed
        in_log = set(self._frame_stamps)
        not_replayed["no_frame"] = sum(
            1
            for st in named
            if inside(st + self._stamp_to_log, streams.start_ns, streams.end_ns)
            and st not in in_log
        ) + sum(
            1
            for st in self._unanswered
            if inside(st + self._stamp_to_log, streams.start_ns, streams.end_ns)
        )
        frames_lost, lost_source = sequence_lost(self._frame_seqs, reader.format)
        return ReplayResult(
            log=str(self._log_path),
            format=reader.format,
            frames=self._frames,
            frames_processed=self._processed,
            frames_without_telemetry=self._no_tel,
            digest=self._digest.hexdigest(),
            compared_frames=comparison.compared,
            divergent_frames=comparison.divergent,
            divergent_by_topic=comparison.by_topic,
            first_divergence=comparison.first,
            problems=problems,
            recorded_not_replayed=max(0, len(in_window) - comparison.compared),
            wall_s=time.perf_counter() - self._wall0,
            notes=[*self.notes, *self._nan_notes()],
            detector=detector_name(self._detector),
            frames_in_telemetry_gap=self._in_gap,
            frames_with_nan_telemetry=sum(count for count, _ in self._nan.values()),
            telemetry_gaps=self._telemetry_gaps(),
            frame_gaps=frame_gaps(self._frame_stamps, streams.log_start_ns - self._stamp_to_log),
            out_of_order_frames=self._out_of_order,
            divergences=comparison.divergences,
            not_replayed={k: v for k, v in not_replayed.items() if v},
            frames_lost=frames_lost,
            lost_source=lost_source,
            frames_warm_up=self._warmed,
        )

    def _telemetry_gaps(self) -> list[dict[str, object]]:
        """The ``[telemetry]`` streams' gaps up to the last frame, from the log start."""
        if self._track is None:
            return []
        last_frame = max(self._frame_stamps) if self._frame_stamps else None
        return [
            {
                "field": g.field,
                "topic": g.topic,
                "start_s": (g.start_ns + self._stamp_to_log - self._streams.log_start_ns) / 1e9,
                "length_s": g.length_s,
            }
            for g in self._track.gaps(last_frame)
        ]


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
    on_step: OnStep | None = None,
    warm_up: bool = True,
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
            default: the recording's (``hil`` metadata ``detector``), else the default
            (`hil.defaults.DEFAULT_DETECTOR`).
        on_step: Called with each step, its encoded outputs and the log's message of
            its frame (for ``--out`` and ``--foxglove``); not for warm-up frames.
        warm_up: With a window start, first run the frames before it through the
            pipeline, uncompared, so the window starts from the controller's state
            the recording had there (``--cold`` turns it off: the window starts cold).

    Returns:
        The result, with the digest and the comparison against the log.

    Raises:
        ReplayError: The log has no camera or telemetry topic.
        LogError: The file is not a readable log.
    """
    session = ReplaySession(
        log_path,
        topic_map=topic_map,
        start_s=start_s,
        end_s=end_s,
        rate=rate,
        only_topics=only_topics,
        strict=strict,
        policy=policy,
        speed_mps=speed_mps,
        geometry=geometry,
        detector=detector,
        on_step=on_step,
        warm_up=warm_up,
    )
    with session:
        for msg, index in session.frames():
            session.step(msg, index)
        return session.result()
