"""Publish/subscribe of CDR messages behind one API: the base types of every transport.

A `Transport` makes publishers (`Publisher`) and subscriptions (`Subscription`) for
``(topic, typename)`` pairs. `Publisher.publish` takes the CDR bytes of a message
(encapsulation header included, as `hil.msgs.encode` produces them) and the source
timestamp, and fills the rmw_zenoh attachment: the publisher's sequence number
(1, 2, 3, ...), the timestamp and its 16-byte GID. A subscription's callback
receives a `Sample`. Two transports implement it:
`hil.bus.inprocess.InProcessTransport` (synchronous, deterministic) and
`hil.bus.zenoh_transport.ZenohTransport` (rmw_zenoh's wire format over Zenoh).

GIDs are random; pass ``gid_seed`` for reproducible GIDs (then give each process its
own seed: two publishers with one GID confuse loss counting), or ``gid_key`` for GIDs
that whoever holds the key can tell in advance (`derived_gid`: one per topic; `hil
up` gives each node a key, so the bridge knows the runner's command GIDs and the
runner the bridge's state GID).

Each publisher has a `Congestion` policy: ``block`` (the default: a full queue holds
the publisher until the subscriber's link drains, nothing is lost) or ``drop`` (a
link whose queue is full loses that sample, counted by the subscriber as a sequence
gap, `hil.bus.lost`; the publisher and the other links go on). Which topics drop is
the node catalog's (`hil.node_specs.congestion`): the camera's frames in a live run.
"""

from __future__ import annotations

import hashlib
import random
import secrets
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol, Self

from hil.bus.attachment import GID_SIZE, Attachment
from hil.bus.errors import TransportClosedError
from hil.bus.keys import (
    topic_key,
    topic_pattern,
    validate_topic,
)
from hil.closing import Closing
from hil.node_specs import Congestion

__all__ = [
    "Congestion",
    "GidSource",
    "Publisher",
    "Sample",
    "SampleCallback",
    "Subscription",
    "Transport",
    "derived_gid",
    "matches",
    "subscription_key",
]


def subscription_key(
    topic: str, typename: str | None, domain_id: int, any_hash: bool = False
) -> tuple[str, str]:
    """The validated topic and the key expression a subscription listens on.

    With ``any_hash`` the key's last chunk, the type hash, is ``*``: the subscriber
    hears the type under any hash (``TypeHashNotSupported``, another definition's)
    and judges the hash itself (the bridge's command gate, docs/wire.md).
    """
    topic = validate_topic(topic)
    if typename is None:
        return topic, topic_pattern(topic, domain_id)
    key = topic_key(topic, typename, domain_id)
    return topic, (key.rsplit("/", 1)[0] + "/*") if any_hash else key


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


def derived_gid(key: bytes, topic: str) -> bytes:
    """The GID of the publisher of ``topic`` in a transport made with ``gid_key=key``."""
    return hashlib.blake2b(topic.encode(), key=key, digest_size=GID_SIZE).digest()


class GidSource:
    """Hands out 16-byte GIDs: random, reproducible from a seed, or derived from a key.

    With a key, the GID of a topic's publisher is `derived_gid` (one publisher per
    topic, then: a second one on the same topic would share it).
    """

    def __init__(self, seed: int | None, key: bytes | None = None) -> None:
        if key is not None and not 1 <= len(key) <= 64:
            raise ValueError(f"gid key of {len(key)} bytes, expected 1-64")
        self._rng = None if seed is None else random.Random(seed)
        self._key = key
        self._lock = threading.Lock()

    def next(self, topic: str = "") -> bytes:
        """Return a fresh GID (the derived one for ``topic`` when there is a key)."""
        if self._key is not None:
            return derived_gid(self._key, topic)
        with self._lock:
            if self._rng is None:
                return secrets.token_bytes(GID_SIZE)
            return self._rng.randbytes(GID_SIZE)


class Publisher(Closing, ABC):
    """Sends one topic's messages, numbering them for loss detection.

    Made by `Transport.publisher`. Thread-safe.

    Attributes:
        topic: The topic, with its leading ``/``.
        typename: The message type.
        key: The rmw_zenoh key expression.
        gid: The 16-byte publisher GID put in every attachment.
        sent: Messages sent (by `publish` and `put`).
        last_seq: The highest sequence number sent (0: none), so that a receiver's
            count can be checked for what never reached it at the end.
        congestion: What a congested subscriber's link does to its samples
            (`Congestion`).
    """

    def __init__(
        self, topic: str, typename: str, key: str, gid: bytes, congestion: Congestion = "block"
    ) -> None:
        self.topic = topic
        self.typename = typename
        self.key = key
        self.gid = gid
        self.congestion: Congestion = congestion
        self.sent = 0
        self.last_seq = 0
        self._seq = 1
        self._closed = False
        self._lock = threading.Lock()

    @property
    def next_seq(self) -> int:
        """The sequence number the next `publish` will use."""
        return self._seq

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
        self._count(attachment)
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
        self._count(attachment)

    def _count(self, attachment: Attachment) -> None:
        with self._lock:
            self.sent += 1
            self.last_seq = max(self.last_seq, attachment.seq)

    def sent_report(self) -> dict[str, object]:
        """What it sent, for a node's report: topic, GID (hex), count, last sequence."""
        return {
            "topic": self.topic,
            "gid": self.gid.hex(),
            "sent": self.sent,
            "last_seq": self.last_seq,
        }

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

    def _closed_error(self) -> Exception:
        """`TransportClosedError` (`_check_open` is called with the lock held)."""
        return TransportClosedError(f"publisher {self.topic}")

    @abstractmethod
    def _send(self, cdr: bytes, attachment: Attachment) -> None:
        """Put the bytes on the transport."""

    @abstractmethod
    def _close(self) -> None:
        """Release what the transport holds for this publisher."""


class Subscription(Closing, ABC):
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

    def close(self) -> None:
        """Stop receiving. Idempotent."""
        if not self._closed:
            self._closed = True
            self._close()

    @abstractmethod
    def _close(self) -> None:
        """Release what the transport holds for this subscription."""


class Transport(Protocol):
    """What every transport offers: publishers, subscriptions, close."""

    @property
    def domain_id(self) -> int:
        """The ROS domain id of its key expressions."""
        ...

    def publisher(
        self, topic: str, typename: str, *, congestion: Congestion = "block"
    ) -> Publisher:
        """Return a new publisher for ``topic`` carrying ``typename``, with ``congestion``."""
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


def matches(sub: Subscription, topic: str, typename: str) -> bool:
    """Whether ``sub`` receives samples of ``typename`` on ``topic``."""
    return sub.topic == topic and (sub.typename is None or sub.typename == typename)
