"""The divergence comparison: replayed outputs against the ones a log recorded.

A frame is compared when the log recorded outputs for it (``hil land --record``, or
the runner's outputs in a field log), or the setpoint the aircraft received in
answer to it (``[telemetry.commands]``, DJI's generic setpoint). Each output stream
that differs gives one entry, naming the first differing field.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from hil import topics
from hil.core.controller import Telemetry
from hil.log.joy_setpoint import FLAG_COMPARED, setpoint_axes
from hil.log.telemetry import TelemetryTrack
from hil.msgs.cdr import decode
from hil.replay.result import Divergence

__all__ = ["Comparison", "axes_difference", "first_difference", "setpoint_difference"]


def first_difference(a: Any, b: Any, prefix: str = "") -> tuple[str, object, object] | None:
    """The first field (dotted path) where two decoded messages differ."""
    if hasattr(a, "__dataclass_fields__"):
        for name in a.__dataclass_fields__:
            if name == "__msgtype__":
                continue
            found = first_difference(getattr(a, name), getattr(b, name), f"{prefix}{name}.")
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
            found = first_difference(x, y, f"{prefix}{i}.")
            if found is not None:
                return found
        return None
    same = a == b or (
        isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
    )
    return None if same else (prefix.rstrip("."), a, b)


def setpoint_difference(
    encoded: list[tuple[str, str, bytes]], received: tuple[float, ...], tolerance: float = 0.0
) -> tuple[str, object, object] | None:
    """Where the replayed command, as DJI's generic setpoint, differs from the received one.

    Axes are compared as float32, as ``sensor_msgs/Joy`` carries them; an axis differs
    when it is more than ``tolerance`` (the topic map's ``telemetry.commands.tolerance``,
    in the axis's units) from the received one. The control flag must be equal.
    """
    fc = next((decode(d, t) for topic, t, d in encoded if topic == topics.FLIGHT_CONTROL), None)
    if fc is None:
        return None
    mine = setpoint_axes(fc)
    if mine is None:
        return None  # a yaw ANGLE command: not compared (docs/field-logs.md)
    return axes_difference(mine, received, tolerance)


def axes_difference(
    mine: Sequence[float], received: Sequence[float], tolerance: float = 0.0
) -> tuple[str, object, object] | None:
    """Where one generic setpoint's Joy axes differ from the received ones.

    Axes are compared as float32, as ``sensor_msgs/Joy`` carries them; an axis differs
    when it is more than ``tolerance`` from the received one. The control flag (axis
    4) must be equal in the bits compared (`FLAG_COMPARED`).
    """
    flag = int(received[4]) & FLAG_COMPARED
    if flag != int(mine[4]) & FLAG_COMPARED:
        return ("axes.4 (flag)", int(received[4]), int(mine[4]))
    for i in range(4):
        if not abs(float(np.float32(mine[i])) - received[i]) <= tolerance:
            return (f"axes.{i}", received[i], float(np.float32(mine[i])))
    return None


class Comparison:
    """The comparison's tally over a replay: counts, every divergence, the first.

    Attributes:
        compared: Frames that had something recorded to compare.
        divergent: Of those, frames where any output differs.
        by_topic: Differing frames per output stream, in digest order (then the
            commands topic, when the log has received setpoints).
        first: The first output divergence, or None.
        divergences: One entry per divergent frame and stream (`ReplayResult`).
        replayed_stamps: Capture stamps of the compared frames, in replay order.
    """

    def __init__(
        self,
        *,
        log_start_ns: int,
        stamp_to_log: int,
        commands_topic: str | None,
        track: TelemetryTrack | None,
        tolerance: float = 0.0,
    ) -> None:
        """Start an empty tally.

        Args:
            log_start_ns: The log's start (log time), for each entry's ``stamp_s``.
            stamp_to_log: Log time less capture stamp (`first_frame_stamp`).
            commands_topic: The received setpoints' topic, None if none are compared.
            track: The ``[telemetry]`` track, whose interpolated state each entry
                carries; None for recorded ``UavState``.
            tolerance: Per axis, the received setpoints' tolerance (`setpoint_difference`).
        """
        self._t0 = log_start_ns
        self._stamp_to_log = stamp_to_log
        self._commands = commands_topic
        self._track = track
        self._tolerance = tolerance
        self.compared = 0
        self.divergent = 0
        self.by_topic = dict.fromkeys(topics.DIGEST_TOPICS, 0)
        if commands_topic is not None:
            self.by_topic[commands_topic] = 0
        self.first: Divergence | None = None
        self.divergences: list[dict[str, object]] = []
        self.replayed_stamps: list[int] = []

    def frame(
        self,
        stamp: int,
        frame_seq: int,
        encoded: list[tuple[str, str, bytes]],
        recorded: dict[str, tuple[str, bytes]],
        received: tuple[float, ...] | None,
        telemetry: Telemetry,
    ) -> None:
        """Compare one replayed frame's outputs with what the log recorded for it.

        Args:
            stamp: The frame's capture stamp.
            frame_seq: Its sequence number.
            encoded: The replayed outputs: ``(topic, type, CDR bytes)``.
            recorded: The recorded outputs by our topic name: ``(type, CDR bytes)``.
            received: The setpoint the aircraft received in answer, or None.
            telemetry: The state the frame was replayed with.
        """
        if not recorded and received is None:
            return
        self.compared += 1
        self.replayed_stamps.append(stamp)
        differs = False
        # Seconds from the log's start: the capture stamp moved onto the log's clock.
        stamp_s = (stamp + self._stamp_to_log - self._t0) / 1e9
        if received is not None and self._commands is not None:
            diff = setpoint_difference(encoded, received, self._tolerance)
            if diff is not None:
                differs = True
                self.by_topic[self._commands] += 1
                self._add(stamp, stamp_s, frame_seq, self._commands, diff, telemetry)
        for topic, typename, data in encoded:
            got = recorded.get(topic)
            if got is None or got[1] == data:
                continue
            differs = True
            self.by_topic[topic] += 1
            diff = first_difference(decode(got[1], typename), decode(data, typename))
            name, old, new = diff if diff else ("(bytes)", None, None)
            if self.first is None:
                self.first = Divergence(stamp, frame_seq, topic, name, old, new)
            self._add(stamp, stamp_s, frame_seq, topic, (name, old, new), telemetry)
        self.divergent += differs

    def _add(
        self,
        stamp: int,
        stamp_s: float,
        frame_seq: int,
        topic: str,
        diff: tuple[str, object, object],
        telemetry: Telemetry,
    ) -> None:
        entry: dict[str, object] = {
            "stamp_ns": stamp,
            "stamp_s": stamp_s,
            "frame_seq": frame_seq,
            "topic": topic,
            "field": diff[0],
            "recorded": diff[1],
            "replayed": diff[2],
        }
        if self._track is not None:
            entry["telemetry"] = asdict(telemetry)
            entry["telemetry_span_s"] = self._track.span_at(stamp)
        self.divergences.append(entry)

    def count_skipped_before(self, recorded_stamps: list[int]) -> None:
        """Say in every divergence how many recorded frames before it were not replayed.

        A frame's decisions depend on the frames before it (the controller's state),
        so a divergence after a skipped frame may be the skip's, not the pipeline's.

        Args:
            recorded_stamps: Capture stamps of the frames the recording processed
                inside the window, sorted.
        """
        done = sorted(self.replayed_stamps)
        for entry in self.divergences:
            at = int(str(entry.pop("stamp_ns")))
            missed = bisect.bisect_left(recorded_stamps, at) - bisect.bisect_left(done, at)
            entry["recorded_frames_skipped_before"] = missed
