"""Transports: in-process and Zenoh publish/subscribe with rmw_zenoh's wire format.

docs/architecture.md §7: over Zenoh, every topic lives on its rmw_zenoh key expression
(`topic_key`: ``<domain>/<topic>/<dds type>/RIHS01_<hash>``), every payload is CDR
with its encapsulation header, and every sample carries the 33-byte attachment
(`encode_attachment`: sequence number, source timestamp, publisher GID), so ROS 2
nodes on rmw_zenoh can talk to the harness. `LossCounter` turns the sequence numbers
into lost-message counts. `InProcessTransport` offers the same API with synchronous,
deterministic delivery. `ZenohConfig` holds the session settings: peer mode on
loopback, multicast scouting off, ``--listen`` / ``--connect`` to span hosts.

Example:
    >>> from hil.msgs import DETECTION
    >>> topic_key("/hil/detection", DETECTION).split("/")[:4]
    ['0', 'hil', 'detection', 'hil_msgs::msg::dds_::Detection_']
"""

from __future__ import annotations

from hil.bus.attachment import (
    ATTACHMENT_SIZE,
    GID_SIZE,
    Attachment,
    decode_attachment,
    encode_attachment,
)
from hil.bus.config import LOOPBACK, ZenohConfig, free_loopback_port, validate_endpoint
from hil.bus.errors import (
    AttachmentError,
    BusConfigError,
    BusError,
    EndpointError,
    KeyExprError,
    SessionError,
    TopicNameError,
    TransportClosedError,
)
from hil.bus.inprocess import InProcessTransport
from hil.bus.keys import (
    DEFAULT_QOS,
    LIVELINESS_ADMIN_SPACE,
    TYPE_HASH_NOT_SUPPORTED,
    TopicKey,
    demangle,
    entity_token,
    liveliness_pattern,
    mangle,
    node_token,
    parse_topic_key,
    topic_key,
    topic_pattern,
    validate_topic,
)
from hil.bus.lost import LossCounter, PublisherStats
from hil.bus.transport import (
    Publisher,
    Sample,
    SampleCallback,
    Subscription,
    Transport,
)
from hil.bus.zenoh_transport import ZenohTransport

__all__ = [
    "ATTACHMENT_SIZE",
    "DEFAULT_QOS",
    "GID_SIZE",
    "LIVELINESS_ADMIN_SPACE",
    "LOOPBACK",
    "TYPE_HASH_NOT_SUPPORTED",
    "Attachment",
    "AttachmentError",
    "BusConfigError",
    "BusError",
    "EndpointError",
    "InProcessTransport",
    "KeyExprError",
    "LossCounter",
    "Publisher",
    "PublisherStats",
    "Sample",
    "SampleCallback",
    "SessionError",
    "Subscription",
    "TopicKey",
    "TopicNameError",
    "Transport",
    "TransportClosedError",
    "ZenohConfig",
    "ZenohTransport",
    "decode_attachment",
    "demangle",
    "encode_attachment",
    "entity_token",
    "free_loopback_port",
    "liveliness_pattern",
    "mangle",
    "node_token",
    "parse_topic_key",
    "topic_key",
    "topic_pattern",
    "validate_endpoint",
    "validate_topic",
]
