"""`log_info`: what a log holds, per topic, and what is wrong with it.

Per topic (all counts over the messages that read; skipped ones are in
``problems``):

* ``count``; ``rate_hz`` = (count − 1) / (last − first log time), 0 for fewer than
  two messages or no time span;
* ``largest_gap_s``: the largest step between consecutive log times (sorted);
* ``out_of_order``: for types with a ``std_msgs/Header header``, the messages
  whose ``header.stamp`` is earlier than the previous message's, in log-time
  order; for types without one, the messages stored with a log time earlier than
  the previous message's of the topic (record order in the file; bags are stored
  sorted, so 0);
* ``duplicate_stamps``: messages whose stamp (header stamp, else log time) equals
  the previous one's, in log-time order;
* ``lost`` (sequence gaps): from the MCAP ``sequence`` (a ROS 1 bag's
  ``header.seq``, for types that start with a Header) when the topic has a
  non-zero one: the numbers missing between the first and last seen,
  ``max − min + 1 − distinct``. Otherwise from ``frame_seq`` when the type has
  that field: hil's outputs carry the processed camera frame's number, which
  skips frames by design (30 FPS camera, 8 FPS processing), so a step counts as
  ``round(step / typical) − 1`` lost messages when it is over 1.5 typical steps,
  the typical step being the median step between distinct sorted numbers (1 for a
  plain counter, where this is exact). ``lost_source`` says which was used;
  otherwise ``lost`` is None (unknown).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil.log.reader import LogProblem, open_log
from hil.msgs.cdr import stamp_ns

__all__ = ["LogInfo", "TopicStats", "log_info", "sequence_lost"]

_NS = 1e9


@dataclass(frozen=True)
class TopicStats:
    """One topic of a log.

    Attributes:
        topic: The topic.
        type: Its ROS 2 type.
        count: Messages that read.
        rate_hz: Mean rate over the topic's span.
        largest_gap_s: Largest step between consecutive log times.
        out_of_order: Stamps going backwards (see the module docs).
        duplicate_stamps: Stamps equal to the previous one.
        lost: Messages missing by their sequence numbers, None when unknown.
        lost_source: ``mcap-sequence``, ``header-seq`` (ROS 1), ``frame_seq`` or None.
        first_ns: First log time (None without messages).
        last_ns: Last log time (None without messages).
    """

    topic: str
    type: str
    count: int
    rate_hz: float
    largest_gap_s: float
    out_of_order: int
    duplicate_stamps: int
    lost: int | None
    lost_source: str | None
    first_ns: int | None
    last_ns: int | None

    def to_json(self) -> dict[str, Any]:
        """Return the topic as a JSON-ready dict."""
        return {
            "topic": self.topic,
            "type": self.type,
            "count": self.count,
            "rate_hz": self.rate_hz,
            "largest_gap_s": self.largest_gap_s,
            "out_of_order": self.out_of_order,
            "duplicate_stamps": self.duplicate_stamps,
            "lost": self.lost,
            "lost_source": self.lost_source,
            "first_ns": self.first_ns,
            "last_ns": self.last_ns,
        }


@dataclass(frozen=True)
class LogInfo:
    """A log's summary.

    Attributes:
        path: The log.
        format: One of `hil.log.FORMATS`.
        truncated: The file ends early (what is readable is reported).
        start_ns: First log time (0 when empty).
        end_ns: Last log time (0 when empty).
        duration_s: ``(end_ns − start_ns) / 1e9``.
        message_count: Messages that read.
        problems: What is wrong, one `LogProblem` each.
        metadata: Metadata records by name.
        topics: Per topic, sorted by name.
    """

    path: str
    format: str
    truncated: bool
    start_ns: int
    end_ns: int
    duration_s: float
    message_count: int
    problems: tuple[LogProblem, ...]
    metadata: dict[str, dict[str, str]]
    topics: tuple[TopicStats, ...]

    @property
    def problem_count(self) -> int:
        """How many problems."""
        return len(self.problems)

    def to_json(self) -> dict[str, Any]:
        """Return the summary as a JSON-ready dict."""
        return {
            "path": self.path,
            "format": self.format,
            "truncated": self.truncated,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "duration_s": self.duration_s,
            "message_count": self.message_count,
            "problem_count": self.problem_count,
            "problems": [p.to_json() for p in self.problems],
            "metadata": self.metadata,
            "topics": [t.to_json() for t in self.topics],
        }


class _Acc:
    """Per-topic values collected in storage order."""

    def __init__(self) -> None:
        self.log: list[int] = []
        self.stamp: list[int] = []
        self.seq: list[int] = []
        self.frame_seq: list[int] = []
        self.has_header = True
        self.has_frame_seq = True


def _header_stamp(msg: Any) -> int | None:
    head = getattr(msg, "header", None)
    if head is None or getattr(head, "__msgtype__", "") != "std_msgs/msg/Header":
        return None
    return stamp_ns(head)


def _typical_step(values: np.ndarray[Any, Any]) -> tuple[np.ndarray[Any, Any], float]:
    steps = np.diff(np.unique(values))
    return steps, float(np.median(steps)) if steps.size else 1.0


def _sequence_source(fmt: str) -> str:
    """What a log's message sequence numbers are: ROS 1's ``header.seq`` or MCAP's."""
    return "header-seq" if fmt == "rosbag1" else "mcap-sequence"


def sequence_lost(seqs: Sequence[int], fmt: str) -> tuple[int | None, str | None]:
    """Messages missing from a topic's sequence numbers, and what those numbers are.

    The numbers missing between the first and last seen (``max − min + 1 −
    distinct``), from the MCAP ``sequence`` or, in a ROS 1 bag, ``header.seq``
    (``lost_source`` ``mcap-sequence`` or ``header-seq``); ``(None, None)`` when
    every number is 0 (the recorder numbered nothing). `hil replay` counts its
    camera frames with it too.

    Args:
        seqs: The topic's sequence numbers (`hil.log.reader.LogMessage.sequence`).
        fmt: The log's format (`hil.log.reader.LogReader.format`).
    """
    seq = np.asarray(seqs, dtype=np.int64)
    if not np.any(seq != 0):
        return None, None
    distinct = np.unique(seq)
    return int(distinct[-1] - distinct[0] + 1 - distinct.size), _sequence_source(fmt)


def _stats(topic: str, typename: str, acc: _Acc, fmt: str) -> TopicStats:
    log = np.asarray(acc.log, dtype=np.int64)
    count = int(log.size)
    if count == 0:
        return TopicStats(topic, typename, 0, 0.0, 0.0, 0, 0, None, None, None, None)
    order = np.argsort(log, kind="stable")
    sorted_log = log[order]
    span = int(sorted_log[-1] - sorted_log[0])
    rate = (count - 1) / (span / _NS) if count > 1 and span > 0 else 0.0
    gap = float(np.max(np.diff(sorted_log))) / _NS if count > 1 else 0.0
    if acc.has_header:
        stamps = np.asarray(acc.stamp, dtype=np.int64)[order]
        out_of_order = int(np.sum(np.diff(stamps) < 0))
        duplicates = int(np.sum(np.diff(stamps) == 0))
    else:
        out_of_order = int(np.sum(np.diff(log) < 0))
        duplicates = int(np.sum(np.diff(sorted_log) == 0))
    lost, source = sequence_lost(acc.seq, fmt)
    if source is None and acc.has_frame_seq:
        steps, typical = _typical_step(np.asarray(acc.frame_seq, dtype=np.int64))
        big = steps[steps > 1.5 * typical] if typical > 0 else steps[:0]
        lost = int(np.sum(np.rint(big / typical) - 1)) if big.size else 0
        source = "frame_seq"
    return TopicStats(
        topic,
        typename,
        count,
        rate,
        gap,
        out_of_order,
        duplicates,
        lost,
        source,
        int(sorted_log[0]),
        int(sorted_log[-1]),
    )


def log_info(path: str | Path, *, strict: bool = False) -> LogInfo:
    """Summarise a log: format, span, problems, and per-topic statistics.

    A truncated or damaged MCAP is summarised from what reads, with
    ``truncated`` set and the damage in ``problems``.

    Args:
        path: Any log `open_log` reads.
        strict: Raise at the first problem.

    Returns:
        The summary.

    Raises:
        NotALogError: The path is not a log.
        LogReadError: A bag whose container cannot be read.
        LogProblemError: Under ``strict``, the first problem.
    """
    with open_log(path, strict=strict) as reader:
        accs: dict[str, _Acc] = {t: _Acc() for t in reader.topics}
        # Storage order: MCAP shows log times written backwards; bags read sorted.
        for message in reader.messages_stored():
            acc = accs[message.topic]
            acc.log.append(message.log_time_ns)
            acc.seq.append(message.sequence)
            msg = message.decode()
            if acc.has_header:
                stamp = _header_stamp(msg)
                if stamp is None:
                    acc.has_header = False
                else:
                    acc.stamp.append(stamp)
            if acc.has_frame_seq:
                frame_seq = getattr(msg, "frame_seq", None)
                if isinstance(frame_seq, int):
                    acc.frame_seq.append(frame_seq)
                else:
                    acc.has_frame_seq = False
        topics = tuple(
            _stats(topic, reader.topics[topic], accs[topic], reader.format)
            for topic in sorted(reader.topics)
        )
        firsts = [t.first_ns for t in topics if t.first_ns is not None]
        lasts = [t.last_ns for t in topics if t.last_ns is not None]
        start = min(firsts) if firsts else 0
        end = max(lasts) if lasts else 0
        return LogInfo(
            path=str(path),
            format=reader.format,
            truncated=reader.truncated,
            start_ns=start,
            end_ns=end,
            duration_s=(end - start) / _NS,
            message_count=sum(t.count for t in topics),
            problems=tuple(reader.problems),
            metadata={k: dict(v) for k, v in reader.metadata.items()},
            topics=topics,
        )
