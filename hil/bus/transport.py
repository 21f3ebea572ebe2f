"""Publish/subscribe of CDR messages, in process or over Zenoh, behind one API.

A `Transport` makes publishers (`Publisher`) and subscriptions (`Subscription`) for
``(topic, typename)`` pairs. `Publisher.publish` takes the CDR bytes of a message
(encapsulation header included, as `hil.msgs.encode` produces them) and the source
timestamp, and fills the rmw_zenoh attachment: the publisher's sequence number
(1, 2, 3, ...), the timestamp and its 16-byte GID. A subscription's callback receives a `Sample`.

* `InProcessTransport` delivers synchronously, in publish order, on the publishing
  thread: a message published from inside a callback is queued and delivered after
  the current one has reached every subscriber, so every subscriber sees the same
  global order. Deterministic; the default for ``hil land``, suites and tests.
* `ZenohTransport` maps each topic to its rmw_zenoh key (`hil.bus.keys.topic_key`),
  puts the CDR bytes with the 33-byte attachment, and declares rmw_zenoh liveliness
  tokens for its node, publishers and subscriptions, so ROS 2 nodes on rmw_zenoh see
  the harness in their graph and ``hil up`` can wait until every node is up
  (`ZenohTransport.wait_for_nodes`). Callbacks run on a Zenoh thread, one at a time
  per subscription.

GIDs are random; pass ``gid_seed`` for reproducible GIDs (then give each process its
own seed: two publishers with one GID confuse loss counting).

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

import contextlib
import logging
import random
import secrets
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol, Self

import zenoh

from hil.bus.attachment import GID_SIZE, Attachment, decode_attachment
from hil.bus.config import ZenohConfig
from hil.bus.errors import AttachmentError, KeyExprError, SessionError, TransportClosedError
from hil.bus.keys import (
    entity_token,
    liveliness_pattern,
    node_token,
    parse_topic_key,
    topic_key,
    topic_pattern,
    validate_topic,
)

__all__ = [
    "InProcessTransport",
    "Publisher",
    "Sample",
    "SampleCallback",
    "Subscription",
    "Transport",
    "ZenohTransport",
]

_LOG = logging.getLogger(__name__)


def _subscription_key(topic: str, typename: str | None, domain_id: int) -> tuple[str, str]:
    """The validated topic and the key expression a subscription listens on."""
    topic = validate_topic(topic)
    if typename is None:
        return topic, topic_pattern(topic, domain_id)
    return topic, topic_key(topic, typename, domain_id)


@dataclass(frozen=True)
class Sample:
    """One message as a subscriber receives it.

    Attributes:
        topic: The topic, with its leading ``/``.
        typename: The ROS 2 type, e.g. ``hil_msgs/msg/Detection``.
        data: The CDR bytes, encapsulation header included.
        attachment: The rmw_zenoh attachment; None when the sender put none or a
            malformed one (the sample is still delivered: nothing is dropped silently).
        key: The Zenoh key expression it was published on.
    """

    topic: str
    typename: str
    data: bytes
    attachment: Attachment | None
    key: str


#: What a subscription calls for each sample.
SampleCallback = Callable[[Sample], None]


class _GidSource:
    """Hands out 16-byte GIDs: random, or reproducible from a seed."""

    def __init__(self, seed: int | None) -> None:
        self._rng = None if seed is None else random.Random(seed)
        self._lock = threading.Lock()

    def next(self) -> bytes:
        """Return a fresh GID."""
        with self._lock:
            if self._rng is None:
                return secrets.token_bytes(GID_SIZE)
            return self._rng.randbytes(GID_SIZE)


class Publisher(ABC):
    """Sends one topic's messages, numbering them for loss detection.

    Made by `Transport.publisher`. Thread-safe.

    Attributes:
        topic: The topic, with its leading ``/``.
        typename: The message type.
        key: The rmw_zenoh key expression.
        gid: The 16-byte publisher GID put in every attachment.
    """

    def __init__(self, topic: str, typename: str, key: str, gid: bytes) -> None:
        self.topic = topic
        self.typename = typename
        self.key = key
        self.gid = gid
        self._seq = 1
        self._closed = False
        self._lock = threading.Lock()

    @property
    def next_seq(self) -> int:
        """The sequence number the next `publish` will use."""
        return self._seq

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    def publish(self, cdr: bytes, timestamp_ns: int) -> Attachment:
        """Send one message.

        Args:
            cdr: The message's CDR bytes, encapsulation header included.
            timestamp_ns: The source timestamp (hil passes the stream time).

        Returns:
            The attachment sent with it.

        Raises:
            TransportClosedError: The publisher or its transport is closed.
        """
        with self._lock:
            attachment = Attachment(self._seq, timestamp_ns, self.gid)
            self._check_open()
            self._seq += 1
        self._send(bytes(cdr), attachment)
        return attachment

    def put(self, cdr: bytes, attachment: Attachment) -> None:
        """Send one message with a given attachment, leaving the sequence counter alone.

        The lower-level call under `publish`: for re-publishing recorded samples and
        for tests that need a gap or a duplicate on the wire.

        Args:
            cdr: The message's CDR bytes.
            attachment: The attachment to send.

        Raises:
            TransportClosedError: The publisher or its transport is closed.
        """
        with self._lock:
            self._check_open()
        self._send(bytes(cdr), attachment)

    def skip(self, count: int = 1) -> None:
        """Advance the sequence counter without sending, as if ``count`` samples were lost."""
        with self._lock:
            self._seq += count

    @abstractmethod
    def matched(self) -> bool:
        """Return whether a subscription for this topic and type is known to exist."""

    def wait_matched(self, timeout_s: float) -> bool:
        """Wait until `matched`; return whether it happened within ``timeout_s`` seconds."""
        deadline = time.monotonic() + timeout_s
        while not self.matched():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.005)
        return True

    def close(self) -> None:
        """Stop publishing; later calls to `publish` raise. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        """Raise `TransportClosedError` if closed (called with the lock held)."""
        if self._closed:
            raise TransportClosedError(f"publisher {self.topic}")

    @abstractmethod
    def _send(self, cdr: bytes, attachment: Attachment) -> None:
        """Put the bytes on the transport."""

    @abstractmethod
    def _close(self) -> None:
        """Release what the transport holds for this publisher."""


class Subscription(ABC):
    """A callback registered for one topic (and one type, or any).

    Made by `Transport.subscribe`.

    Attributes:
        topic: The topic, with its leading ``/``.
        typename: The message type, or None for any type on the topic.
        key: The key expression subscribed to.
        callback: What each sample is handed to.
        errors: Samples whose callback raised (Zenoh only: in process it propagates).
        bad_attachments: Samples delivered with ``attachment=None`` because theirs
            was missing or malformed.
        skipped: Samples not delivered because their key is not an rmw_zenoh key.
    """

    def __init__(
        self, topic: str, typename: str | None, key: str, callback: SampleCallback
    ) -> None:
        self.topic = topic
        self.typename = typename
        self.key = key
        self.callback = callback
        self.errors = 0
        self.bad_attachments = 0
        self.skipped = 0
        self._closed = False

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    def close(self) -> None:
        """Stop receiving. Idempotent."""
        if not self._closed:
            self._closed = True
            self._close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @abstractmethod
    def _close(self) -> None:
        """Release what the transport holds for this subscription."""


class Transport(Protocol):
    """What every transport offers: publishers, subscriptions, close."""

    @property
    def domain_id(self) -> int:
        """The ROS domain id of its key expressions."""
        ...

    def publisher(self, topic: str, typename: str) -> Publisher:
        """Return a new publisher for ``topic`` carrying ``typename``."""
        ...

    def subscribe(self, topic: str, typename: str | None, callback: SampleCallback) -> Subscription:
        """Call ``callback`` for each sample on ``topic`` of ``typename`` (None: any type)."""
        ...

    def close(self) -> None:
        """Close every publisher and subscription and the transport itself."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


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


class InProcessTransport:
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
    """

    def __init__(self, *, domain_id: int = 0, gid_seed: int | None = None) -> None:
        self._domain_id = domain_id
        self._gids = _GidSource(gid_seed)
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

    def publisher(self, topic: str, typename: str) -> Publisher:
        """Return a new publisher for ``topic`` carrying ``typename``.

        Args:
            topic: The topic, e.g. ``/hil/detection``.
            typename: A registered type, e.g. ``hil_msgs/msg/Detection``.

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
            pub = _InProcessPublisher(self, topic, typename, key, self._gids.next())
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
        topic, key = _subscription_key(topic, typename, self._domain_id)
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

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise TransportClosedError("in-process transport")

    def _has_subscriber(self, topic: str, typename: str) -> bool:
        with self._lock:
            return any(_matches(sub, topic, typename) for sub in self._subs)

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
                    targets = [
                        s for s in self._subs if _matches(s, current.topic, current.typename)
                    ]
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


def _matches(sub: Subscription, topic: str, typename: str) -> bool:
    """Whether ``sub`` receives samples of ``typename`` on ``topic``."""
    return sub.topic == topic and (sub.typename is None or sub.typename == typename)


# --- Zenoh ---------------------------------------------------------------------------


class _ZenohPublisher(Publisher):
    def __init__(
        self,
        owner: ZenohTransport,
        topic: str,
        typename: str,
        key: str,
        gid: bytes,
        publisher: zenoh.Publisher,
        token: zenoh.LivelinessToken | None,
    ) -> None:
        super().__init__(topic, typename, key, gid)
        self._owner = owner
        self._pub = publisher
        self._token = token

    def matched(self) -> bool:
        # The stub says bool; zenoh 1.10 returns a MatchingStatus (always truthy).
        status: object = self._pub.matching_status
        return bool(getattr(status, "matching", status))

    def _send(self, cdr: bytes, attachment: Attachment) -> None:
        try:
            self._pub.put(cdr, attachment=attachment.to_bytes())
        except zenoh.ZError as exc:
            if self._owner.closed:
                raise TransportClosedError(f"publisher {self.topic}") from None
            raise SessionError(self._owner.config.describe(), str(exc)) from None

    def _close(self) -> None:
        self._owner._forget(self)
        _undeclare(self._token)
        _undeclare(self._pub)


class _ZenohSubscription(Subscription):
    def __init__(
        self,
        owner: ZenohTransport,
        topic: str,
        typename: str | None,
        key: str,
        callback: SampleCallback,
    ) -> None:
        super().__init__(topic, typename, key, callback)
        self._owner = owner
        self._lock = threading.Lock()
        self._sub: zenoh.Subscriber[None] | None = None
        self._token: zenoh.LivelinessToken | None = None

    def on_sample(self, zsample: zenoh.Sample) -> None:
        """Convert a Zenoh sample and hand it to the callback (on a Zenoh thread)."""
        key = str(zsample.key_expr)
        with self._lock:
            if self._closed:
                return
            try:
                parts = parse_topic_key(key)
            except KeyExprError:
                self.skipped += 1
                _LOG.warning("skipped a sample on %s: not an rmw_zenoh key", key)
                return
            raw = zsample.attachment
            attachment: Attachment | None = None
            try:
                attachment = None if raw is None else decode_attachment(raw.to_bytes())
            except AttachmentError as exc:
                _LOG.warning("sample on %s: %s", key, exc)
            if attachment is None:
                self.bad_attachments += 1
            sample = Sample(
                parts.topic, parts.typename, zsample.payload.to_bytes(), attachment, key
            )
            try:
                self.callback(sample)
            except Exception:
                self.errors += 1
                _LOG.exception("subscription callback for %s raised", self.topic)

    def _close(self) -> None:
        self._owner._forget(self)
        _undeclare(self._token)
        _undeclare(self._sub)


def _undeclare(
    entity: zenoh.Publisher | zenoh.Subscriber[None] | zenoh.LivelinessToken | None,
) -> None:
    """Undeclare a Zenoh entity, ignoring a session that is already closed."""
    if entity is None:
        return
    # A ZError means the session went first and took its entities with it.
    # zenoh's stub leaves undeclare() unannotated.
    with contextlib.suppress(zenoh.ZError):
        entity.undeclare()  # type: ignore[no-untyped-call]


class ZenohTransport:
    """rmw_zenoh-compatible publish/subscribe over one Zenoh session.

    Args:
        config: How to join Zenoh; by default a peer on loopback, multicast off.
        node: The ROS 2 node name announced in the liveliness tokens.
        namespace: The node's namespace.
        gid_seed: Seed for reproducible publisher GIDs; None for random ones.
        liveliness: Whether to declare rmw_zenoh liveliness tokens.

    Raises:
        SessionError: Zenoh refused to open the session (a port in use, ...).
        TopicNameError: ``node`` is not a ROS 2 name token.
    """

    def __init__(
        self,
        config: ZenohConfig | None = None,
        *,
        node: str = "hil",
        namespace: str = "/",
        gid_seed: int | None = None,
        liveliness: bool = True,
    ) -> None:
        self.config = config if config is not None else ZenohConfig()
        self.node = node
        self.namespace = namespace
        self._liveliness = liveliness
        self._gids = _GidSource(gid_seed)
        self._lock = threading.Lock()
        self._entities: list[Publisher | Subscription] = []
        self._next_eid = 1
        self._closed = False
        try:
            self._session = zenoh.open(self.config.to_zenoh())
        except zenoh.ZError as exc:
            raise SessionError(self.config.describe(), str(exc)) from None
        self._zid = str(self._session.zid())
        self._node_token: zenoh.LivelinessToken | None = None
        if liveliness:
            token = node_token(
                self._zid, node, domain_id=self.config.domain_id, namespace=namespace
            )
            self._node_token = self._session.liveliness().declare_token(token)

    @property
    def domain_id(self) -> int:
        """The ROS domain id of its key expressions."""
        return self.config.domain_id

    @property
    def zid(self) -> str:
        """The Zenoh session id, as it appears in liveliness tokens."""
        return self._zid

    @property
    def closed(self) -> bool:
        """Whether `close` was called."""
        return self._closed

    @property
    def session(self) -> zenoh.Session:
        """The Zenoh session, for what this API does not cover (queries, the lockstep clock)."""
        return self._session

    def publisher(self, topic: str, typename: str) -> Publisher:
        """Declare a publisher on the rmw_zenoh key of ``topic`` and ``typename``.

        Samples go reliably, and a full queue blocks rather than drops, so that
        nothing is lost on the way (lockstep digests depend on it).

        Args:
            topic: The topic, e.g. ``/camera/image/compressed``.
            typename: A registered type.

        Returns:
            The publisher, with a fresh GID and sequence numbers from 1.

        Raises:
            TransportClosedError: The transport is closed.
            TopicNameError: ``topic`` is not a ROS 2 topic name.
            hil.msgs.UnknownTypeError: ``typename`` is not a registered type.
        """
        topic = validate_topic(topic)
        key = topic_key(topic, typename, self.domain_id)
        with self._lock:
            self._check_open()
            eid = self._take_eid()
            zpub = self._session.declare_publisher(
                key,
                reliability=zenoh.Reliability.RELIABLE,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
            token = self._token("MP", topic, typename, eid)
            pub = _ZenohPublisher(self, topic, typename, key, self._gids.next(), zpub, token)
            self._entities.append(pub)
        return pub

    def subscribe(self, topic: str, typename: str | None, callback: SampleCallback) -> Subscription:
        """Declare a subscriber on ``topic`` for ``typename`` (None: any type).

        Args:
            topic: The topic.
            typename: A registered type, or None for any type on the topic (then no
                liveliness token is declared: its token would need a type).
            callback: Called with each `Sample` on a Zenoh thread, never concurrently
                for one subscription. If it raises, the error is logged and counted in
                `Subscription.errors`.

        Returns:
            The subscription.

        Raises:
            TransportClosedError: The transport is closed.
            TopicNameError: ``topic`` is not a ROS 2 topic name.
            hil.msgs.UnknownTypeError: ``typename`` is not a registered type.
        """
        topic, key = _subscription_key(topic, typename, self.domain_id)
        with self._lock:
            self._check_open()
            sub = _ZenohSubscription(self, topic, typename, key, callback)
            sub._sub = self._session.declare_subscriber(key, sub.on_sample)
            if typename is not None:
                sub._token = self._token("MS", topic, typename, self._take_eid())
            self._entities.append(sub)
        return sub

    def alive_nodes(self, timeout_s: float = 1.0) -> set[str]:
        """Return the names of the ROS 2 nodes whose liveliness tokens are visible.

        Args:
            timeout_s: How long to wait for replies.

        Returns:
            Node names (this transport's own included).
        """
        self._check_open()
        pattern = liveliness_pattern(self.domain_id, "NN")
        names: set[str] = set()
        for reply in self._session.liveliness().get(pattern, timeout=timeout_s):
            sample = reply.ok
            if sample is not None:
                names.add(str(sample.key_expr).split("/")[-1])
        return names

    def wait_for_nodes(self, nodes: Iterable[str], timeout_s: float) -> bool:
        """Wait until every node in ``nodes`` has announced itself.

        Args:
            nodes: Node names, e.g. ``("virtual_camera", "jetson_runner")``.
            timeout_s: How long to wait in all.

        Returns:
            Whether all were seen within ``timeout_s`` seconds.
        """
        wanted = set(nodes)
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if wanted <= self.alive_nodes(timeout_s=max(0.05, min(0.5, remaining))):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.02)

    def close(self) -> None:
        """Undeclare every publisher, subscription and token, then close the session.

        Idempotent; after it no Zenoh thread calls back into Python.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            entities = list(self._entities)
        for entity in entities:
            entity.close()
        _undeclare(self._node_token)
        try:
            self._session.close()  # type: ignore[no-untyped-call]  # unannotated in the stub
        except zenoh.ZError as exc:  # pragma: no cover - nothing left to report it to
            _LOG.warning("closing the Zenoh session: %s", exc)

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise TransportClosedError("Zenoh transport")

    def _take_eid(self) -> int:
        eid = self._next_eid
        self._next_eid += 1
        return eid

    def _token(
        self, kind: str, topic: str, typename: str, eid: int
    ) -> zenoh.LivelinessToken | None:
        if not self._liveliness:
            return None
        key = entity_token(
            kind,
            self._zid,
            self.node,
            topic,
            typename,
            domain_id=self.domain_id,
            namespace=self.namespace,
            eid=eid,
        )
        return self._session.liveliness().declare_token(key)

    def _forget(self, entity: Publisher | Subscription) -> None:
        with self._lock:
            if entity in self._entities:
                self._entities.remove(entity)
