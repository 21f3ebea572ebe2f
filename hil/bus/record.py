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

A file that can no longer be written (a full disk, a file made immutable, a lost
mount) stops the recording, never the program: the first ``OSError`` becomes
`LiveRecorder.error`, one line naming the file and the errno; later samples are
counted as ``dropped`` and not written, `close` finishes what it can and raises
nothing, and `LiveRecorder.failed` is set, so the owner (``hil up``, ``hil record``)
can end its run with that line instead of a traceback per sample.

Example:
    >>> from hil.bus import ZenohTransport
    >>> with ZenohTransport() as bus, LiveRecorder("run.mcap", bus) as rec:  # doctest: +SKIP
    ...     time.sleep(5.0)
    >>> print(rec.summary().format())  # doctest: +SKIP
"""

from __future__ import annotations

import contextlib
import errno
import logging
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Self

import zenoh

from hil import __version__
from hil.bus.attachment import Attachment, decode_attachment
from hil.bus.errors import AttachmentError, KeyExprError
from hil.bus.keys import TYPE_HASH_NOT_SUPPORTED, parse_topic_key, topic_pattern, validate_topic
from hil.bus.lost import LossCounter
from hil.bus.record_summary import (
    FRAME_NUMBERED,
    LOG_TIME_CLOCK,
    RecordSummary,
    SkippedSummary,
    TopicSummary,
    missed_at_end,
)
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
        self._error: str | None = None
        #: Set once the file could not be written (`error` says why).
        self.failed = threading.Event()
        #: Samples not written because the file had failed.
        self.dropped = 0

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
                    try:
                        self._writer.close()
                    except OSError as exc:  # what was written stays; the rest is the error
                        self._fail(exc)
        return self.summary()

    def drain(self, max_s: float) -> None:
        """Keep taking samples until none has come for `DRAIN_QUIET_S`, at most ``max_s``.

        What is already on its way when the publishers stop is written, not cut off.
        """
        deadline = time.monotonic() + max_s
        while max_s > 0 and time.monotonic() < deadline and not self.failed.is_set():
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
            if self._open and not self._closed and self._error is None:
                try:
                    self._writer.write_metadata(name, dict(mapping))
                except OSError as exc:
                    self._fail(exc)

    @property
    def error(self) -> str | None:
        """Why the file could not be written (one line: the file, the errno), or None.

        Also an error the writer's chunk timer met (`hil.log.writer.McapWriter.error`).
        """
        if self._error is None and self._writer.error is not None:
            with self._lock:
                if self._error is None:
                    self._fail(self._writer.error)
        return self._error

    def _fail(self, exc: OSError) -> None:
        """Keep the first write error as one line and stop writing. Locked."""
        if self._error is None:
            code = errno.errorcode.get(exc.errno or 0, "")
            name = f" ({code})" if code else ""
            self._error = (
                f"cannot write {self.path}: [Errno {exc.errno}]{name} "
                f"{exc.strerror or exc}; the recording is incomplete"
            )
            self.failed.set()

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
            if self._error is not None:
                self.dropped += 1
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
            try:
                self._writer.write_message(
                    parts.topic, parts.typename, data, log_time, publish_time
                )
            except OSError as exc:  # the file, not the sample: stop writing, say it once
                self._fail(exc)
                self.dropped += 1
                return False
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
                gaps = sum(p.lost for p in pubs)
                framed = name in FRAME_NUMBERED  # a gap there may be a frame never drawn
                topics.append(
                    TopicSummary(
                        topic=name,
                        typename=state.typename,
                        messages=state.messages,
                        lost=0 if framed else gaps,
                        bad_attachments=state.bad_attachments,
                        publishers=pubs,
                        frames_not_received=gaps if framed else 0,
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
