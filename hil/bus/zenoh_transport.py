"""The Zenoh transport: the bus API over Zenoh sessions, in rmw_zenoh's wire format.

`ZenohTransport` maps each topic to its rmw_zenoh key (`hil.bus.keys.topic_key`),
puts the CDR bytes with the 33-byte attachment, and declares rmw_zenoh liveliness
tokens for its node, publishers and subscriptions, so ROS 2 nodes on rmw_zenoh see
the harness in their graph and ``hil up`` can wait until every node is up
(`ZenohTransport.wait_for_nodes`). Callbacks run on a Zenoh thread, one at a time
per subscription.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Iterable

import zenoh

from hil.bus.attachment import Attachment, decode_attachment
from hil.bus.certs import SecureFiles
from hil.bus.config import ZenohConfig
from hil.bus.errors import AttachmentError, KeyExprError, SessionError, TransportClosedError
from hil.bus.keys import (
    entity_token,
    liveliness_pattern,
    node_token,
    parse_topic_key,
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
    subscription_key,
)
from hil.closing import Closing

__all__ = ["ZenohTransport", "unreachable"]

#: Zenoh's congestion control for each `hil.bus.transport.Congestion`. Zenoh's queues
#: are per link (one per peer session): with DROP a full link loses that sample only,
#: after Zenoh's ``wait_before_drop`` (1 ms; a fragmented sample's later fragments
#: wait up to ``max_wait_before_drop_fragments``, 50 ms). Both stay RELIABLE: what a
#: link does take arrives in order, retransmitted where TCP must.
_CONGESTION = {
    "block": zenoh.CongestionControl.BLOCK,
    "drop": zenoh.CongestionControl.DROP,
}

_LOG = logging.getLogger(__name__)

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


class ZenohTransport(Closing):
    """rmw_zenoh-compatible publish/subscribe over one Zenoh session.

    Args:
        config: How to join Zenoh; by default a peer on loopback, multicast off.
        node: The ROS 2 node name announced in the liveliness tokens.
        namespace: The node's namespace.
        gid_seed: Seed for reproducible publisher GIDs; None for random ones.
        gid_key: Key of derived publisher GIDs (`hil.bus.transport.derived_gid`);
            it overrides ``gid_seed``.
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
        gid_key: bytes | None = None,
        liveliness: bool = True,
    ) -> None:
        self.config = config if config is not None else ZenohConfig()
        self.node = node
        self.namespace = namespace
        self._liveliness = liveliness
        self._gids = GidSource(gid_seed, gid_key)
        self._lock = threading.Lock()
        self._entities: list[Publisher | Subscription] = []
        self._made: list[Publisher] = []  # every publisher, for `sent`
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
    def session(self) -> zenoh.Session:
        """The Zenoh session, for what this API does not cover (queries, the lockstep clock)."""
        return self._session

    def publisher(
        self, topic: str, typename: str, *, congestion: Congestion = "block"
    ) -> Publisher:
        """Declare a publisher on the rmw_zenoh key of ``topic`` and ``typename``.

        Samples go reliably. With ``block`` (the default) a full queue blocks rather
        than drops, so that nothing is lost on the way (lockstep digests depend on
        it); with ``drop`` a subscriber whose link is full loses the sample and the
        others still get it (`hil.node_specs.congestion`: a live run's camera).

        Args:
            topic: The topic, e.g. ``/camera/image/compressed``.
            typename: A registered type.
            congestion: What a congested subscriber's link does (`Congestion`).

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
                congestion_control=_CONGESTION[congestion],
            )
            token = self._token("MP", topic, typename, eid)
            pub = _ZenohPublisher(self, topic, typename, key, self._gids.next(topic), zpub, token)
            pub.congestion = congestion
            self._entities.append(pub)
            self._made.append(pub)
        return pub

    def sent(self) -> list[dict[str, object]]:
        """Every publisher this transport made, open or closed, with what it sent.

        For a node's report: a recorder's count per publisher GID can then be checked
        against it, so that messages that never reached the recorder at the end of a
        run (no later sequence number shows a gap) are counted too.
        """
        with self._lock:
            return [pub.sent_report() for pub in self._made]

    def subscribe(
        self,
        topic: str,
        typename: str | None,
        callback: SampleCallback,
        *,
        any_hash: bool = False,
    ) -> Subscription:
        """Declare a subscriber on ``topic`` for ``typename`` (None: any type).

        Args:
            topic: The topic.
            typename: A registered type, or None for any type on the topic (then no
                liveliness token is declared: its token would need a type).
            callback: Called with each `Sample` on a Zenoh thread, never concurrently
                for one subscription. If it raises, the error is logged and counted in
                `Subscription.errors`.
            any_hash: Hear ``typename`` under any type hash (`subscription_key`); the
                callback reads the hash off `Sample.key`.

        Returns:
            The subscription.

        Raises:
            TransportClosedError: The transport is closed.
            TopicNameError: ``topic`` is not a ROS 2 topic name.
            hil.msgs.UnknownTypeError: ``typename`` is not a registered type.
        """
        topic, key = subscription_key(topic, typename, self.domain_id, any_hash)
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

    def _closed_error(self) -> Exception:
        return TransportClosedError("Zenoh transport")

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


def unreachable(
    endpoint: str,
    *,
    secure: SecureFiles | None = None,
    file: str | None = None,
    timeout_s: float = 3.0,
) -> str | None:
    """Why nothing Zenoh answers at ``endpoint`` (a router or a listening peer), or None.

    A client session that must join the endpoint is opened and closed at once: a
    peer session would open whatever the endpoint, and retry it unseen. The probe
    is bounded: an address that never answers (a filtered port) is unreachable
    after ``timeout_s``.

    Args:
        endpoint: The endpoint, e.g. ``tcp/localhost:7447``.
        secure: Mutual TLS with these files (``tcp/`` becomes ``tls/``).
        file: A Zenoh configuration file under the probe (``--zenoh-config``).
        timeout_s: How long to wait for an answer.

    Returns:
        None when a session joined it, else one line saying why not.
    """
    config = ZenohConfig.from_options(connect=(endpoint,), mode="client", secure=secure, file=file)
    outcome: list[str | None] = []

    def probe() -> None:
        try:
            session = zenoh.open(config.to_zenoh())
            session.close()  # type: ignore[no-untyped-call]  # unannotated in the stub
            outcome.append(None)
        except zenoh.ZError as exc:
            outcome.append(str(exc).split("  at ", 1)[0].strip())

    worker = threading.Thread(target=probe, name="hil-zenoh-probe", daemon=True)
    worker.start()
    worker.join(timeout_s)
    if not outcome:
        return f"no answer within {timeout_s:g} s"
    return outcome[0]
