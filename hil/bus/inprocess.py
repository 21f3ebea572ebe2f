"""The in-process transport: synchronous, deterministic delivery behind the bus API.

`InProcessTransport` delivers synchronously, in publish order, on the publishing
thread: a message published from inside a callback is queued and delivered after
the current one has reached every subscriber, so every subscriber sees the same
global order. Used by the tests and by anything that wants the bus API without a
network; the attachment and GIDs are filled as over Zenoh.

Example:
    >>> from hil.msgs import DETECTION, encode, header, new
    >>> with InProcessTransport(gid_seed=0) as bus:
    ...     got = []
    ...     _ = bus.subscribe("/hil/detection", DETECTION, got.append)
    ...     pub = bus.publisher("/hil/detection", DETECTION)
    ...     msg = new(DETECTION, header=header(5, "camera"), frame_seq=1)
    ...     _ = pub.publish(encode(msg, DETECTION), 5)
    ...     got[0].attachment.seq, got[0].topic
    (1, '/hil/detection')
"""

from __future__ import annotations

import threading
from collections import deque

from hil.bus.attachment import Attachment
from hil.bus.errors import TransportClosedError
from hil.bus.keys import (
    topic_key,
    validate_topic,
)
from hil.bus.transport import (
    Congestion,
    GidSource,
    Publisher,
    Sample,
    SampleCallback,
    Subscription,
    matches,
    subscription_key,
)
from hil.closing import Closing

__all__ = ["InProcessTransport"]


# --- in process ----------------------------------------------------------------------


class _InProcessPublisher(Publisher):
    def __init__(
        self, bus: InProcessTransport, topic: str, typename: str, key: str, gid: bytes
    ) -> None:
        super().__init__(topic, typename, key, gid)
        self._bus = bus

    def matched(self) -> bool:
        return self._bus._has_subscriber(self.topic, self.typename)

    def _send(self, cdr: bytes, attachment: Attachment) -> None:
        self._bus._deliver(Sample(self.topic, self.typename, cdr, attachment, self.key))

    def _close(self) -> None:
        self._bus._forget(self)


class _InProcessSubscription(Subscription):
    def __init__(
        self,
        bus: InProcessTransport,
        topic: str,
        typename: str | None,
        key: str,
        callback: SampleCallback,
    ) -> None:
        super().__init__(topic, typename, key, callback)
        self._bus = bus

    def _close(self) -> None:
        self._bus._forget(self)


class InProcessTransport(Closing):
    """Deterministic, synchronous delivery within one process.

    `Publisher.publish` returns once the message, and every message published by
    the callbacks it triggered, has reached every matching subscription, in publish
    order and, per message, in subscription order. An exception raised by a callback
    propagates to the publisher (and the messages still queued are dropped with it),
    so a bug is never hidden. Meant for one thread; other threads may publish, and
    their messages are delivered by whichever thread is delivering.

    Args:
        domain_id: The ROS domain id of the key expressions.
        gid_seed: Seed for reproducible publisher GIDs; None for random ones.
        gid_key: Key of derived publisher GIDs (`hil.bus.transport.derived_gid`).
    """

    def __init__(
        self, *, domain_id: int = 0, gid_seed: int | None = None, gid_key: bytes | None = None
    ) -> None:
        self._domain_id = domain_id
        self._gids = GidSource(gid_seed, gid_key)
        self._subs: list[_InProcessSubscription] = []
        self._pubs: list[_InProcessPublisher] = []
        self._queue: deque[Sample] = deque()
        self._delivering = False
        self._lock = threading.RLock()
        self._closed = False

    @property
    def domain_id(self) -> int:
        """The ROS domain id of its key expressions."""
        return self._domain_id

    def publisher(
        self, topic: str, typename: str, *, congestion: Congestion = "block"
    ) -> Publisher:
        """Return a new publisher for ``topic`` carrying ``typename``.

        Args:
            topic: The topic, e.g. ``/hil/detection``.
            typename: A registered type, e.g. ``hil_msgs/msg/Detection``.
            congestion: Kept on the publisher; delivery here is synchronous, so no
                link is ever congested and nothing drops.

        Returns:
            The publisher, with a fresh GID and sequence numbers from 1.

        Raises:
            TransportClosedError: The transport is closed.
            TopicNameError: ``topic`` is not a ROS 2 topic name.
            hil.msgs.UnknownTypeError: ``typename`` is not a registered type.
        """
        topic = validate_topic(topic)
        key = topic_key(topic, typename, self._domain_id)
        with self._lock:
            self._check_open()
            pub = _InProcessPublisher(self, topic, typename, key, self._gids.next(topic))
            pub.congestion = congestion
            self._pubs.append(pub)
        return pub

    def subscribe(self, topic: str, typename: str | None, callback: SampleCallback) -> Subscription:
        """Call ``callback`` for every sample on ``topic`` of ``typename``.

        Args:
            topic: The topic.
            typename: A registered type, or None for any type on the topic.
            callback: Called with each `Sample`, on the publishing thread.

        Returns:
            The subscription.

        Raises:
            TransportClosedError: The transport is closed.
            TopicNameError: ``topic`` is not a ROS 2 topic name.
            hil.msgs.UnknownTypeError: ``typename`` is not a registered type.
        """
        topic, key = subscription_key(topic, typename, self._domain_id)
        with self._lock:
            self._check_open()
            sub = _InProcessSubscription(self, topic, typename, key, callback)
            self._subs.append(sub)
        return sub

    def close(self) -> None:
        """Close every publisher and subscription. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            entities: list[Publisher | Subscription] = [*self._pubs, *self._subs]
        for entity in entities:
            entity.close()
        with self._lock:
            self._queue.clear()

    def _closed_error(self) -> Exception:
        return TransportClosedError("in-process transport")

    def _has_subscriber(self, topic: str, typename: str) -> bool:
        with self._lock:
            return any(matches(sub, topic, typename) for sub in self._subs)

    def _deliver(self, sample: Sample) -> None:
        with self._lock:
            self._check_open()
            self._queue.append(sample)
            if self._delivering:
                return  # the outer delivery loop will get to it, in order
            self._delivering = True
        try:
            while True:
                with self._lock:
                    if not self._queue:
                        return
                    current = self._queue.popleft()
                    targets = [s for s in self._subs if matches(s, current.topic, current.typename)]
                for sub in targets:
                    if not sub.closed:
                        sub.callback(current)
        except BaseException:
            with self._lock:
                self._queue.clear()
            raise
        finally:
            with self._lock:
                self._delivering = False

    def _forget(self, entity: Publisher | Subscription) -> None:
        with self._lock:
            if isinstance(entity, _InProcessSubscription) and entity in self._subs:
                self._subs.remove(entity)
            elif isinstance(entity, _InProcessPublisher) and entity in self._pubs:
                self._pubs.remove(entity)
