"""What a live recording holds: its summary per topic and publisher, and what it missed.

`hil.bus.record.LiveRecorder.summary` gives a `RecordSummary` (the ``hil record``
summary and its ``--json``); `missed_at_end` counts, against the publishers' own
reports, what never reached the recording.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from hil import topics as hil_topics
from hil.bus.lost import PublisherStats

__all__ = [
    "FRAME_NUMBERED",
    "LOG_TIME_CLOCK",
    "RecordSummary",
    "SkippedSummary",
    "TopicSummary",
    "camera_frames_lost",
    "missed_at_end",
]

#: Topics whose samples the virtual camera numbers by frame (``n + 1``, docs/nodes.md
#: "Attachments"), not by publication: a gap there is a frame never received, which
#: the camera may never have rendered (superseded while the runner was busy), so it
#: is not counted as lost. Lost means lost in transport, as in ``hil up``'s summary
#: and ``hil info``.
FRAME_NUMBERED = frozenset(
    {hil_topics.CAMERA_IMAGE, hil_topics.CAMERA_IMAGE_RAW, hil_topics.CAMERA_INFO}
)

#: The camera's image topics (raw or JPEG: a run has one), whose gaps are frames.
CAMERA_IMAGES = (hil_topics.CAMERA_IMAGE_RAW, hil_topics.CAMERA_IMAGE)

#: Which clock ``log_time`` is read from (written in the MCAP metadata and the summary).
LOG_TIME_CLOCK = "realtime"


@dataclass(frozen=True)
class TopicSummary:
    """What was recorded on one topic.

    Attributes:
        topic: The topic.
        typename: Its type.
        messages: Messages written.
        lost: Lost messages over its publishers (sequence gaps), 0 on a
            `FRAME_NUMBERED` topic.
        bad_attachments: Samples with a missing or malformed attachment (written,
            with publish time = receive time, not counted for loss).
        publishers: Per publisher GID: received, lost, duplicates, reordered.
        frames_not_received: On a `FRAME_NUMBERED` topic, the frame numbers never
            received (not rendered by the camera, or lost: the recording cannot tell).
    """

    topic: str
    typename: str
    messages: int
    lost: int
    bad_attachments: int
    publishers: tuple[PublisherStats, ...]
    frames_not_received: int = 0

    def to_json(self) -> dict[str, Any]:
        """Return the summary as JSON-ready data."""
        return {
            "topic": self.topic,
            "type": self.typename,
            "messages": self.messages,
            "lost": self.lost,
            "frames_not_received": self.frames_not_received,
            "bad_attachments": self.bad_attachments,
            "publishers": [_publisher_json(p) for p in self.publishers],
        }


@dataclass(frozen=True)
class SkippedSummary:
    """Samples seen but not written.

    Attributes:
        topic: The topic.
        typename: The type named by the key.
        type_hash: The type hash in the key.
        reason: Why (`UNKNOWN_TYPE`, `OTHER_HASH`, `OTHER_TYPE`).
        count: How many samples.
    """

    topic: str
    typename: str
    type_hash: str
    reason: str
    count: int

    def to_json(self) -> dict[str, Any]:
        """Return the summary as JSON-ready data."""
        return {
            "topic": self.topic,
            "type": self.typename,
            "type_hash": self.type_hash,
            "reason": self.reason,
            "count": self.count,
        }


@dataclass(frozen=True)
class RecordSummary:
    """The result of a recording.

    Attributes:
        path: The MCAP file.
        key_exprs: The key expressions subscribed to.
        duration_s: Seconds between `LiveRecorder.start` and `LiveRecorder.close`
            (monotonic clock).
        messages: Messages written.
        lost: Lost messages over all topics and publishers.
        topics: Per recorded topic, sorted by name.
        skipped: Samples not written, per topic, type and reason.
        not_rmw: Samples whose key is not an rmw_zenoh data key (not written).
        stopped_by: ``duration``, ``signal`` or ``caller`` (None while recording).
    """

    path: str
    key_exprs: tuple[str, ...]
    duration_s: float
    messages: int
    lost: int
    topics: tuple[TopicSummary, ...]
    skipped: tuple[SkippedSummary, ...]
    not_rmw: int
    stopped_by: str | None = None

    @property
    def frames_not_received(self) -> int:
        """Camera frame numbers never received, the most over the camera's topics."""
        return max((t.frames_not_received for t in self.topics), default=0)

    @property
    def skipped_total(self) -> int:
        """Samples skipped over all topics."""
        return sum(s.count for s in self.skipped)

    def topic(self, name: str) -> TopicSummary | None:
        """Return the summary of topic ``name`` (None if nothing was recorded on it)."""
        return next((t for t in self.topics if t.topic == name), None)

    def to_json(self) -> dict[str, Any]:
        """Return the summary as JSON-ready data (what ``hil record --json`` prints)."""
        return {
            "path": self.path,
            "key_exprs": list(self.key_exprs),
            "duration_s": round(self.duration_s, 6),
            "messages": self.messages,
            "lost": self.lost,
            "frames_not_received": self.frames_not_received,
            "log_time_clock": LOG_TIME_CLOCK,
            "stopped_by": self.stopped_by,
            "topics": {t.topic: t.to_json() for t in self.topics},
            "skipped": [s.to_json() for s in self.skipped],
            "skipped_total": self.skipped_total,
            "not_rmw": self.not_rmw,
        }

    def format(self) -> str:
        """Return the summary for people: a headline, then one line per topic and publisher."""
        stop = f", stopped by {self.stopped_by}" if self.stopped_by else ""
        lines = [
            f"recorded {self.messages} messages on {len(self.topics)} "
            f"topic{'' if len(self.topics) == 1 else 's'} into {self.path} "
            f"in {self.duration_s:.2f} s{stop}; lost {self.lost} in transport"
        ]
        if self.frames_not_received:
            lines.append(
                f"  camera frames not received {self.frames_not_received} (not lost: the "
                "camera numbers its frames and skips those it did not render while the runner "
                "was busy; hil up's frames_lost tells a loss apart)"
            )
        width = max((len(t.topic) for t in self.topics), default=0)
        type_width = max((len(t.typename) for t in self.topics), default=0)
        for t in self.topics:
            bad = f"  bad attachments {t.bad_attachments}" if t.bad_attachments else ""
            framed = t.topic in FRAME_NUMBERED
            missing = f"not received {t.frames_not_received}" if framed else f"lost {t.lost}"
            lines.append(
                f"  {t.topic:<{width}}  {t.typename:<{type_width}}  {t.messages:>7} msgs  "
                f"{missing}  publishers {len(t.publishers)}{bad}"
            )
            for p in t.publishers:
                gaps = f"not received {p.lost}" if framed else f"lost {p.lost}"
                lines.append(
                    f"    publisher {p.gid.hex()}  received {p.received}  {gaps}  "
                    f"duplicates {p.duplicates}  reordered {p.reordered}  "
                    f"seq {p.first_seq}..{p.last_seq}"
                )
        for s in self.skipped:
            lines.append(f"  skipped {s.count} on {s.topic} ({s.typename}): {s.reason}")
        if self.not_rmw:
            lines.append(f"  skipped {self.not_rmw} samples on keys that are not rmw_zenoh keys")
        return "\n".join(lines)


def _publisher_json(p: PublisherStats) -> dict[str, Any]:
    return {
        "gid": p.gid.hex(),
        "received": p.received,
        "lost": p.lost,
        "duplicates": p.duplicates,
        "reordered": p.reordered,
        "first_seq": p.first_seq,
        "last_seq": p.last_seq,
    }


def missed_at_end(
    summary: RecordSummary, sent: Iterable[Mapping[str, Any]], *, every_topic: bool = True
) -> dict[str, int]:
    """Messages the publishers sent that never reached the recording, per topic.

    A sequence gap shows a loss only when a later message arrives, so what a
    publisher sent after the last message the recorder heard (lost in flight as
    its session closed, or still queued when the recording stopped) shows only
    against the publisher's own count: its last sequence number against the
    recording's last sequence number from that publisher.

    Args:
        summary: The recording's summary.
        sent: The publishers' reports (`hil.bus.transport.Publisher.sent_report`:
            ``topic``, ``gid`` as hex, ``last_seq``), e.g. from the nodes' reports.
        every_topic: The recording took every topic (no filter), so a topic it never
            heard at all counts whole; else only topics it heard are checked.

    Returns:
        Topic -> messages missed at the end (only topics with some missed).
    """
    heard = {(t.topic, p.gid.hex()): p.last_seq for t in summary.topics for p in t.publishers}
    covered = {t.topic for t in summary.topics}
    missed: dict[str, int] = {}
    for report in sent:
        topic, gid = str(report.get("topic")), str(report.get("gid"))
        last = int(report.get("last_seq") or 0)
        got = heard.get((topic, gid), 0)
        if last > got and (every_topic or topic in covered):
            missed[topic] = missed.get(topic, 0) + last - got
    return missed


def camera_frames_lost(summary: RecordSummary, sent: Iterable[Mapping[str, Any]]) -> int:
    """Camera frames the camera sent that the recording does not hold.

    In a live run the camera's frames drop on a link that cannot take them
    (`hil.node_specs.congestion`): a recorder that falls behind loses frames instead of
    holding the camera back. Counted against the camera's own report of what each of
    its image publishers sent, by GID: frames it never rendered were never sent (in
    lockstep, the frames between decisions), another publisher's frames on the topic
    are not the camera's, and the frames sent after the last one heard count too.

    Args:
        summary: The recording's summary.
        sent: The camera's report's ``published`` entries
            (`hil.bus.transport.Publisher.sent_report`: ``topic``, ``gid``, ``sent``).

    Returns:
        The frames lost (0 without the camera's report: an external camera's).
    """
    got = {
        (t.topic, p.gid.hex()): p.received - p.duplicates
        for t in summary.topics
        for p in t.publishers
    }
    lost = 0
    for report in sent:
        topic, gid = str(report.get("topic")), str(report.get("gid"))
        if topic in CAMERA_IMAGES:
            lost += max(0, int(report.get("sent") or 0) - got.get((topic, gid), 0))
    return lost
