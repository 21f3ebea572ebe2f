"""Recording live Zenoh traffic in rmw_zenoh format into MCAP (``hil record``).

`LiveRecorder` subscribes, on one Zenoh session, to one key expression per topic
(`hil.bus.keys.topic_pattern`: ``<domain>/<topic>/*/*``, any type) or, when no topic
is named, to every key of the domain (``<domain>/**``: ``**`` matches any number of
chunks, and Zenoh never lets it match the ``@``-prefixed admin and liveliness spaces).
Each sample's key is split with `parse_topic_key`, its 33-byte attachment decoded,
and its CDR payload written unchanged with `hil.log.writer.McapWriter` (profile
``ros2``, ``ros2msg`` schemas from hil's typestore, ``cdr`` messages, zstd chunks).

Times, as rosbag2 sets them:

* ``log_time`` is the receive time: the host's **real-time clock**
  (``time.time_ns()``, ns since the Unix epoch) when the sample reached the
  recorder — the clock rmw_zenoh puts in the attachment, so the two compare on one
  host (or across hosts with synchronised clocks);
* ``publish_time`` is the attachment's source timestamp, as the publisher put it
  (the receive time where a sample has no valid attachment or a negative stamp).

A sample is *skipped* (counted, named in the summary, not written) when hil's
typestore lacks its type — there is no schema to write for it — or when its key's
type hash differs from the one hil computes for that type name (the bytes follow
another definition). Loss is counted per topic and publisher GID from the attachment
sequence numbers with `LossCounter` (a late joiner: numbers before the first one
received are not counted as lost).

`LiveRecorder.close` undeclares the subscriptions, waits for a callback in flight,
and closes the writer, so the file ends with its summary and indexes. Until then
the writer puts a chunk on the disk at least every second (of receive time, and
of wall time on a quiet bus), so a killed recorder loses at most its last second.

Example:
    >>> from hil.bus import ZenohTransport
    >>> with ZenohTransport() as bus, LiveRecorder("run.mcap", bus) as rec:  # doctest: +SKIP
    ...     time.sleep(5.0)
    >>> print(rec.summary().format())  # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import zenoh

from hil import __version__
from hil.bus.attachment import Attachment, decode_attachment
from hil.bus.errors import AttachmentError, KeyExprError
from hil.bus.keys import TYPE_HASH_NOT_SUPPORTED, parse_topic_key, topic_pattern, validate_topic
from hil.bus.lost import LossCounter, PublisherStats
from hil.bus.zenoh_transport import ZenohTransport
from hil.log.writer import McapWriter
from hil.msgs import UnknownTypeError, rihs01

__all__ = [
    "DRAIN_QUIET_S",
    "LOG_TIME_CLOCK",
    "LiveRecorder",
    "RecordSummary",
    "SkippedSummary",
    "TopicSummary",
    "key_expressions",
    "missed_at_end",
]

_LOG = logging.getLogger(__name__)

#: Which clock ``log_time`` is read from (written in the MCAP metadata and the summary).
LOG_TIME_CLOCK = "realtime"
#: `LiveRecorder.close` with a drain stops once no sample has come for this long.
DRAIN_QUIET_S = 0.25

#: Why a sample was skipped.
UNKNOWN_TYPE = "type not in hil's typestore"
OTHER_HASH = "type hash differs from hil's"
OTHER_TYPE = "topic already recorded with another type"


def key_expressions(topics: Iterable[str] = (), domain_id: int = 0) -> tuple[str, ...]:
    """Return the key expressions that record ``topics`` (all topics when empty).

    Args:
        topics: Topic names; duplicates are dropped, order kept.
        domain_id: The ROS domain id.

    Returns:
        One ``<domain>/<topic>/*/*`` per topic, or ``(<domain>/**,)`` for all.

    Raises:
        TopicNameError: A topic is not a ROS 2 topic name.
        KeyExprError: ``domain_id`` is negative.
    """
    names = list(dict.fromkeys(validate_topic(t) for t in topics))
    if not names:
        topic_pattern("/x", domain_id)  # checks the domain id
        return (f"{domain_id}/**",)
    return tuple(topic_pattern(t, domain_id) for t in names)


@dataclass(frozen=True)
class TopicSummary:
    """What was recorded on one topic.

    Attributes:
        topic: The topic.
        typename: Its type.
        messages: Messages written.
        lost: Lost messages over its publishers (sequence gaps).
        bad_attachments: Samples with a missing or malformed attachment (written,
            with publish time = receive time, not counted for loss).
        publishers: Per publisher GID: received, lost, duplicates, reordered.
    """

    topic: str
    typename: str
    messages: int
    lost: int
    bad_attachments: int
    publishers: tuple[PublisherStats, ...]

    def to_json(self) -> dict[str, Any]:
        """Return the summary as JSON-ready data."""
        return {
            "topic": self.topic,
            "type": self.typename,
            "messages": self.messages,
            "lost": self.lost,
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
            f"in {self.duration_s:.2f} s{stop}; lost {self.lost}"
        ]
        width = max((len(t.topic) for t in self.topics), default=0)
        type_width = max((len(t.typename) for t in self.topics), default=0)
        for t in self.topics:
            bad = f"  bad attachments {t.bad_attachments}" if t.bad_attachments else ""
            lines.append(
                f"  {t.topic:<{width}}  {t.typename:<{type_width}}  {t.messages:>7} msgs  "
                f"lost {t.lost}  publishers {len(t.publishers)}{bad}"
            )
            for p in t.publishers:
                lines.append(
                    f"    publisher {p.gid.hex()}  received {p.received}  lost {p.lost}  "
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


@dataclass
class _TopicState:
    typename: str
    messages: int = 0
    bad_attachments: int = 0


class LiveRecorder:
    """Records rmw_zenoh samples from a Zenoh session into an MCAP file.

    The file is checked (refused if it exists and ``overwrite`` is false) when the
    recorder is made, created by `start`, and closed, complete with its indexes, by
    `close`. Samples can also be fed directly with `handle` (what the Zenoh callback
    calls), which is how it is tested without a network.

    Args:
        path: The MCAP file to write.
        transport: The Zenoh session to subscribe on; None to only use `handle`.
        topics: Topics to record; empty for every topic of the domain.
        domain_id: The ROS domain id (default: the transport's, else 0).
        overwrite: Replace an existing file.
        metadata: Extra entries of the ``hil`` metadata record.
        clock: Receive-time clock, ns (default ``time.time_ns``, the real-time clock).
        chunk_size: Uncompressed bytes per MCAP chunk.
        chunk_wall_s: The longest a chunk stays open before it is written and
            fsynced, s (`McapWriter`; its log-time bound is 1 s too, log time
            being the receive time): what a SIGKILL of the recorder can lose.

    Raises:
        LogExistsError: The file exists and ``overwrite`` is false.
        TopicNameError: A topic is not a ROS 2 topic name.
    """

    def __init__(
        self,
        path: str | Path,
        transport: ZenohTransport | None = None,
        *,
        topics: Iterable[str] = (),
        domain_id: int | None = None,
        overwrite: bool = False,
        metadata: Mapping[str, str] | None = None,
        clock: Callable[[], int] = time.time_ns,
        chunk_size: int = 1024 * 1024,
        chunk_wall_s: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.transport = transport
        domain = domain_id if domain_id is not None else (transport.domain_id if transport else 0)
        self.domain_id = domain
        self.key_exprs = key_expressions(topics, domain)
        self._clock = clock
        meta = {
            "harness": "hil",
            "version": __version__,
            "recorder": "hil record",
            "key_exprs": ",".join(self.key_exprs),
            "log_time_clock": LOG_TIME_CLOCK,
        }
        if transport is not None:
            meta["zenoh"] = transport.config.describe()
        meta.update(metadata or {})
        # Crash-safe: a chunk reaches the disk at least every chunk_wall_s, even
        # on a quiet bus (the writer's timer thread).
        self._writer = McapWriter(
            self.path,
            overwrite=overwrite,
            metadata=meta,
            chunk_size=chunk_size,
            chunk_wall_s=chunk_wall_s,
        )
        self._lock = threading.Lock()
        self._subs: list[zenoh.Subscriber[None]] = []
        self._topics: dict[str, _TopicState] = {}
        self._loss: dict[str, LossCounter] = {}
        self._skipped: dict[tuple[str, str, str, str], int] = {}
        self._verdicts: dict[tuple[str, str, str], str | None] = {}
        self._not_rmw = 0
        self._started: float | None = None
        self._stopped: float | None = None
        self._open = False
        self._closed = False
        self._last_sample_mono = time.monotonic()
        self.stopped_by: str | None = None

    # --- life cycle ----------------------------------------------------------------

    def start(self) -> None:
        """Create the file and subscribe to the key expressions.

        Raises:
            LogWriteError: Already started, or the path is a folder.
            LogExistsError: The file appeared since the recorder was made.
            OSError: The file cannot be created.
        """
        with self._lock:
            self._writer.open()
            self._open = True
            self._started = time.monotonic()
        if self.transport is not None:
            session = self.transport.session
            for key in self.key_exprs:
                self._subs.append(session.declare_subscriber(key, self._on_sample))

    def close(self, stopped_by: str | None = None, drain_s: float = 0.0) -> RecordSummary:
        """Stop recording and finish the file (summary and indexes). Idempotent.

        Args:
            stopped_by: What stopped it (``duration``, ``signal``...), for the summary.
            drain_s: First keep taking samples until none has come for
                `DRAIN_QUIET_S` (a burst already on its way is not cut off by a
                SIGTERM), for at most this long.

        Returns:
            The summary.
        """
        self.drain(drain_s)
        for sub in self._subs:
            # A ZError means the session went first and took the subscriber along.
            with contextlib.suppress(zenoh.ZError):
                sub.undeclare()  # type: ignore[no-untyped-call]  # unannotated in the stub
        self._subs.clear()
        with self._lock:  # waits for a callback in flight
            if not self._closed:
                self._closed = True
                self._stopped = time.monotonic()
                if self.stopped_by is None:
                    self.stopped_by = stopped_by
                if self._open:
                    self._writer.close()
        return self.summary()

    def drain(self, max_s: float) -> None:
        """Keep taking samples until none has come for `DRAIN_QUIET_S`, at most ``max_s``.

        What is already on its way when the publishers stop is written, not cut off.
        """
        deadline = time.monotonic() + max_s
        while max_s > 0 and time.monotonic() < deadline:
            with self._lock:  # a callback in flight finishes first
                quiet = time.monotonic() - self._last_sample_mono
            if quiet >= DRAIN_QUIET_S:
                break
            time.sleep(min(DRAIN_QUIET_S / 4, max(0.0, deadline - time.monotonic())))

    def add_metadata(self, name: str, mapping: Mapping[str, str]) -> None:
        """Write one more metadata record (e.g. what the run refused) before `close`.

        Args:
            name: The record's name.
            mapping: Its entries.
        """
        with self._lock:
            if self._open and not self._closed:
                self._writer.write_metadata(name, dict(mapping))

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close("caller")

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._writer.message_count

    # --- samples -------------------------------------------------------------------

    def _on_sample(self, zsample: zenoh.Sample) -> None:
        """The Zenoh callback (on a Zenoh thread): receive time first, then `handle`."""
        log_time = self._clock()
        self._last_sample_mono = time.monotonic()
        raw = zsample.attachment
        try:
            self.handle(
                str(zsample.key_expr),
                zsample.payload.to_bytes(),
                None if raw is None else raw.to_bytes(),
                log_time,
            )
        except Exception:  # a Zenoh thread has nobody to report to
            _LOG.exception("recording a sample on %s failed", zsample.key_expr)
        finally:  # a slow write counts as activity until it ends
            self._last_sample_mono = time.monotonic()

    def handle(
        self, key: str, data: bytes, attachment: bytes | None, log_time_ns: int | None = None
    ) -> bool:
        """Record one sample.

        Args:
            key: Its Zenoh key expression.
            data: Its payload (CDR with encapsulation header).
            attachment: Its attachment bytes (None when it had none).
            log_time_ns: Its receive time; None reads the recorder's clock now.

        Returns:
            Whether it was written (False: skipped, or the recorder is not open).
        """
        log_time = self._clock() if log_time_ns is None else log_time_ns
        try:
            parts = parse_topic_key(key)
        except KeyExprError:
            with self._lock:
                self._not_rmw += 1
            _LOG.warning("not recorded: %s is not an rmw_zenoh key", key)
            return False
        att: Attachment | None = None
        if attachment is not None:
            try:
                att = decode_attachment(attachment)
            except AttachmentError as exc:
                _LOG.warning("sample on %s: %s", key, exc)
        with self._lock:
            if not self._open or self._closed:
                return False
            reason = self._verdict(parts.topic, parts.typename, parts.type_hash)
            if reason is not None:
                skip = (parts.topic, parts.typename, parts.type_hash, reason)
                if skip not in self._skipped:
                    _LOG.warning("not recording %s (%s): %s", parts.topic, parts.typename, reason)
                self._skipped[skip] = self._skipped.get(skip, 0) + 1
                return False
            state = self._topics.setdefault(parts.topic, _TopicState(parts.typename))
            publish_time = log_time
            if att is None:
                state.bad_attachments += 1
            else:
                self._loss.setdefault(parts.topic, LossCounter()).observe(att)
                if att.timestamp_ns >= 0:
                    publish_time = att.timestamp_ns
            self._writer.write_message(parts.topic, parts.typename, data, log_time, publish_time)
            state.messages += 1
        return True

    def _verdict(self, topic: str, typename: str, type_hash: str) -> str | None:
        """Why a sample of this topic, type and hash is skipped; None to write it."""
        key = (topic, typename, type_hash)
        if key not in self._verdicts:
            reason: str | None = None
            try:
                ours = rihs01(typename)
            except UnknownTypeError:
                reason = UNKNOWN_TYPE
            else:
                if type_hash not in (ours, TYPE_HASH_NOT_SUPPORTED):
                    reason = f"{OTHER_HASH} ({ours})"
            known = self._topics.get(topic)
            if reason is None and known is not None and known.typename != typename:
                reason = f"{OTHER_TYPE} ({known.typename})"
            self._verdicts[key] = reason
        return self._verdicts[key]

    def summary(self) -> RecordSummary:
        """Return what has been recorded so far (final once closed)."""
        with self._lock:
            topics = []
            for name in sorted(self._topics):
                state = self._topics[name]
                counter = self._loss.get(name)
                pubs = counter.publishers() if counter is not None else ()
                topics.append(
                    TopicSummary(
                        topic=name,
                        typename=state.typename,
                        messages=state.messages,
                        lost=sum(p.lost for p in pubs),
                        bad_attachments=state.bad_attachments,
                        publishers=pubs,
                    )
                )
            skipped = tuple(
                SkippedSummary(topic, typename, type_hash, reason, count)
                for (topic, typename, type_hash, reason), count in sorted(self._skipped.items())
            )
            start = self._started
            end = self._stopped if self._stopped is not None else time.monotonic()
            return RecordSummary(
                path=str(self.path),
                key_exprs=self.key_exprs,
                duration_s=0.0 if start is None else end - start,
                messages=sum(t.messages for t in topics),
                lost=sum(t.lost for t in topics),
                topics=tuple(topics),
                skipped=skipped,
                not_rmw=self._not_rmw,
                stopped_by=self.stopped_by,
            )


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
