"""rmw_zenoh key expressions: data keys for topics and liveliness tokens for the graph.

What was verified, and where (``ros2/rmw_zenoh`` on GitHub):

* **Data key** (``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``, ``TopicInfo::TopicInfo``,
  commit 3411fdec): ``std::to_string(domain_id) + "/" + strip_slashes(topic) + "/" + type
  + "/" + type_hash``. ``strip_slashes`` removes one leading and one trailing ``/`` only;
  the slashes inside the topic name are kept, so ``/camera/image/compressed`` on domain 0
  becomes ``0/camera/image/compressed/<type>/<hash>`` and a subscriber to one topic
  matches any type with ``0/camera/image/compressed/*/*``.
* **Type** (``rmw_publisher_data.cpp``: ``message_type_support->get_name()``): the DDS
  type name, ``sensor_msgs::msg::dds_::CompressedImage_`` (`hil.msgs.dds_type_name`).
* **Type hash** (``rmw_publisher_data.cpp`` calls ``rosidl_stringify_type_hash``;
  ``rosidl_runtime_c/src/type_hash.c`` formats it as ``"RIHS%02d_"`` and then ``%02x``
  per byte): ``RIHS01_`` and 64 *lowercase* hex digits — what `hil.msgs.rihs01` returns.
  Distributions without type hashes (Humble, zenoh-pico ports) put
  ``TypeHashNotSupported`` there; `parse_topic_key` accepts it.
* **Liveliness tokens** (same ``liveliness_utils.cpp``, ``Entity::Entity``):
  ``@ros2_lv/<domain>/<zid>/<nid>/<id>/<NN|MP|MS|SS|SC>/<enclave>/<namespace>/<node>``,
  and for publishers and subscriptions also ``/<topic>/<type>/<type hash>/<qos>``.
  Every part is *mangled*: each ``/`` becomes ``%`` (so the root namespace ``/`` is
  ``%`` and ``/camera/image`` is ``%camera%image``). ``<zid>`` is the session's Zenoh id
  as text, ``<nid>`` the node's number in its context and ``<id>`` the entity's. The QoS
  part lists reliability, durability, ``history,depth``, ``deadline s,ns``, ``lifespan
  s,ns`` and ``liveliness,lease s,ns`` separated by ``:``, each left empty where it
  equals rmw_zenoh's default profile (reliable, volatile, keep-last 10); an all-default
  profile is ``::,:,:,:,,`` (`DEFAULT_QOS`).

Example:
    >>> topic_pattern("/camera/image/compressed")
    '0/camera/image/compressed/*/*'
    >>> mangle("/camera/image")
    '%camera%image'
"""

from __future__ import annotations

import re
from typing import NamedTuple

from hil.bus.errors import KeyExprError, TopicNameError
from hil.msgs import dds_type_name, rihs01

__all__ = [
    "DEFAULT_QOS",
    "LIVELINESS_ADMIN_SPACE",
    "TYPE_HASH_NOT_SUPPORTED",
    "TopicKey",
    "demangle",
    "entity_token",
    "liveliness_pattern",
    "mangle",
    "node_token",
    "parse_topic_key",
    "topic_key",
    "topic_pattern",
    "validate_topic",
]

#: The prefix of every rmw_zenoh liveliness token.
LIVELINESS_ADMIN_SPACE = "@ros2_lv"

#: The QoS part of a liveliness token for rmw_zenoh's default profile.
DEFAULT_QOS = "::,:,:,:,,"

#: The type hash part that rmw_zenoh ports without type hashes publish.
TYPE_HASH_NOT_SUPPORTED = "TypeHashNotSupported"

_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_DOMAIN = re.compile(r"^(0|[1-9][0-9]*)$")
_DDS_NAME = re.compile(
    r"^([A-Za-z][A-Za-z0-9_]*)::(msg|srv|action)::dds_::([A-Za-z][A-Za-z0-9_]*)_$"
)
_HASH = re.compile(r"^RIHS01_[0-9a-f]{64}$")
_ENTITIES = ("NN", "MP", "MS", "SS", "SC")


class TopicKey(NamedTuple):
    """The parts of an rmw_zenoh data key.

    Attributes:
        domain_id: The ROS domain id.
        topic: The fully qualified topic name, with its leading ``/``.
        typename: The ROS 2 type name, e.g. ``sensor_msgs/msg/CompressedImage``.
        type_hash: ``RIHS01_<64 hex>``, or `TYPE_HASH_NOT_SUPPORTED`.
    """

    domain_id: int
    topic: str
    typename: str
    type_hash: str


def validate_topic(topic: str) -> str:
    """Return ``topic`` fully qualified (leading ``/``), or raise if it is not a ROS 2 name.

    A name without a leading ``/`` is taken as relative to the root namespace. ROS 2
    substitutions (``~``, ``{node}``) are not expanded here and are refused.

    Args:
        topic: E.g. ``/camera/image`` or ``camera/image``.

    Returns:
        E.g. ``/camera/image``.

    Raises:
        TopicNameError: The name is empty, has an empty token (``//``, a trailing
            ``/``) or a token that is not letters, digits and ``_`` starting with a
            letter or ``_``.
    """
    if not topic or topic == "/":
        raise TopicNameError(topic, "it is empty")
    body = topic.removeprefix("/")
    for token in body.split("/"):
        if not token:
            raise TopicNameError(topic, "it has an empty token ('//' or a trailing '/')")
        if not _TOKEN.match(token):
            raise TopicNameError(topic, f"token {token!r} is not a ROS 2 name token")
    return "/" + body


def topic_key(topic: str, typename: str, domain_id: int = 0) -> str:
    """Return the rmw_zenoh data key of a topic and type.

    Args:
        topic: The topic, e.g. ``/camera/image/compressed``.
        typename: A registered type, e.g. ``sensor_msgs/msg/CompressedImage``.
        domain_id: The ROS domain id.

    Returns:
        E.g. ``0/camera/image/compressed/sensor_msgs::msg::dds_::CompressedImage_/RIHS01_…``.

    Raises:
        TopicNameError: ``topic`` is not a ROS 2 topic name.
        KeyExprError: ``domain_id`` is negative.
        hil.msgs.UnknownTypeError: The typestore does not know ``typename``.
    """
    _check_domain(domain_id)
    name = validate_topic(topic).removeprefix("/")
    return f"{domain_id}/{name}/{dds_type_name(typename)}/{rihs01(typename)}"


def topic_pattern(topic: str, domain_id: int = 0) -> str:
    """Return the key expression that matches a topic whatever its type.

    Args:
        topic: The topic, e.g. ``/camera/image/compressed``.
        domain_id: The ROS domain id.

    Returns:
        E.g. ``0/camera/image/compressed/*/*``.

    Raises:
        TopicNameError: ``topic`` is not a ROS 2 topic name.
        KeyExprError: ``domain_id`` is negative.
    """
    _check_domain(domain_id)
    return f"{domain_id}/{validate_topic(topic).removeprefix('/')}/*/*"


def parse_topic_key(key: str) -> TopicKey:
    """Split an rmw_zenoh data key into its parts; the inverse of `topic_key`.

    The type need not be registered in hil's typestore: the ROS 2 name is read off
    the DDS name (``pkg::msg::dds_::Name_`` gives ``pkg/msg/Name``).

    Args:
        key: E.g. ``0/camera/image/compressed/sensor_msgs::msg::dds_::CompressedImage_/RIHS01_…``.

    Returns:
        The domain id, the topic (with its leading ``/``), the type and the type hash.

    Raises:
        KeyExprError: ``key`` does not have that shape.
    """
    parts = str(key).split("/")
    if len(parts) < 4:
        raise KeyExprError(key, f"it has {len(parts)} '/'-separated parts, at least 4 needed")
    domain, *topic_parts, dds_name, type_hash = parts
    if not _DOMAIN.match(domain):
        raise KeyExprError(key, f"domain id {domain!r} is not a non-negative integer")
    dds = _DDS_NAME.match(dds_name)
    if dds is None:
        raise KeyExprError(key, f"type {dds_name!r} is not a DDS type name")
    if not (_HASH.match(type_hash) or type_hash == TYPE_HASH_NOT_SUPPORTED):
        raise KeyExprError(key, f"type hash {type_hash!r} is not RIHS01_ and 64 hex digits")
    topic = "/" + "/".join(topic_parts)
    try:
        validate_topic(topic)
    except TopicNameError as exc:
        raise KeyExprError(key, f"topic {topic!r}: {exc.problem}") from None
    package, kind, name = dds.groups()
    return TopicKey(int(domain), topic, f"{package}/{kind}/{name}", type_hash)


def mangle(name: str) -> str:
    """Return ``name`` with every ``/`` replaced by ``%``, as in liveliness tokens."""
    return name.replace("/", "%")


def demangle(name: str) -> str:
    """Return ``name`` with every ``%`` replaced by ``/``; the inverse of `mangle`."""
    return name.replace("%", "/")


def node_token(
    zid: str,
    node: str,
    *,
    domain_id: int = 0,
    namespace: str = "/",
    enclave: str = "/",
    nid: int = 0,
) -> str:
    """Return the liveliness token that announces a ROS 2 node (entity ``NN``).

    Args:
        zid: The Zenoh session id as text.
        node: The node name, e.g. ``jetson_runner``.
        domain_id: The ROS domain id.
        namespace: The node's namespace (``/`` is the root).
        enclave: The security enclave (``/`` when none).
        nid: The node's number in its session.

    Returns:
        E.g. ``@ros2_lv/0/<zid>/0/0/NN/%/%/jetson_runner``.

    Raises:
        KeyExprError: A part is empty or ``domain_id`` is negative.
        TopicNameError: ``node`` is not a ROS 2 name token.
    """
    _check_domain(domain_id)
    _check_node(node)
    parts = [LIVELINESS_ADMIN_SPACE, str(domain_id), zid, str(nid), str(nid), "NN"]
    parts += [mangle(enclave), mangle(namespace), node]
    return _join(parts)


def entity_token(
    kind: str,
    zid: str,
    node: str,
    topic: str,
    typename: str,
    *,
    domain_id: int = 0,
    namespace: str = "/",
    enclave: str = "/",
    nid: int = 0,
    eid: int = 1,
    qos: str = DEFAULT_QOS,
) -> str:
    """Return the liveliness token of a publisher (``MP``) or subscription (``MS``).

    Args:
        kind: ``MP`` or ``MS`` (``SS``/``SC`` for services are accepted too).
        zid: The Zenoh session id as text.
        node: The node the entity belongs to.
        topic: The topic, e.g. ``/camera/image``.
        typename: A registered type.
        domain_id: The ROS domain id.
        namespace: The node's namespace.
        enclave: The security enclave.
        nid: The node's number in its session.
        eid: The entity's number in its session.
        qos: The QoS part (`DEFAULT_QOS` for rmw_zenoh's default profile).

    Returns:
        E.g. ``@ros2_lv/0/<zid>/0/1/MP/%/%/camera/%camera%image/`` then
        ``sensor_msgs::msg::dds_::Image_/RIHS01_<hex>/::,:,:,:,,``.

    Raises:
        KeyExprError: ``kind`` is not an entity kind, a part is empty, or
            ``domain_id`` is negative.
        TopicNameError: ``topic`` or ``node`` is not a ROS 2 name.
        hil.msgs.UnknownTypeError: The typestore does not know ``typename``.
    """
    if kind not in _ENTITIES:
        raise KeyExprError(kind, f"entity kind {kind!r} is not one of {', '.join(_ENTITIES)}")
    _check_domain(domain_id)
    _check_node(node)
    parts = [LIVELINESS_ADMIN_SPACE, str(domain_id), zid, str(nid), str(eid), kind]
    parts += [mangle(enclave), mangle(namespace), node, mangle(validate_topic(topic))]
    parts += [dds_type_name(typename), rihs01(typename), qos]
    return _join(parts)


def liveliness_pattern(domain_id: int = 0, kind: str = "*", node: str = "*") -> str:
    """Return a key expression matching liveliness tokens of one kind and node.

    Args:
        domain_id: The ROS domain id.
        kind: An entity kind (``NN``, ``MP``, ...) or ``*``.
        node: A node name or ``*``.

    Returns:
        E.g. ``@ros2_lv/0/*/*/*/NN/*/*/camera/**`` (``**`` also matches nothing, so
        node tokens match too).
    """
    _check_domain(domain_id)
    return f"{LIVELINESS_ADMIN_SPACE}/{domain_id}/*/*/*/{kind}/*/*/{node}/**"


def _join(parts: list[str]) -> str:
    """Join liveliness token parts with ``/``, refusing an empty part (Zenoh forbids ``//``)."""
    key = "/".join(parts)
    if any(not part for part in parts):
        raise KeyExprError(key, "a part is empty")
    return key


def _check_domain(domain_id: int) -> None:
    """Raise `KeyExprError` unless ``domain_id`` is a non-negative integer."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) or domain_id < 0:
        raise KeyExprError(str(domain_id), "the domain id must be a non-negative integer")


def _check_node(node: str) -> None:
    """Raise `TopicNameError` unless ``node`` is one ROS 2 name token."""
    if not _TOKEN.match(node):
        raise TopicNameError(node, "a node name must be one name token")
