"""rosbag2's ``metadata.yaml`` parse rules for Humble and Jazzy, as their C++ is written.

Debian ships no rosbag2 and no ROS 2 reader installs from PyPI, so these functions
follow, field by field, what each distribution's reader does with a bag folder's
metadata and with each topic's ``offered_qos_profiles`` text:

* Humble: github.com/ros2/rosbag2, branch ``humble``,
  ``rosbag2_storage/src/rosbag2_storage/metadata_io.cpp`` (``convert<BagMetadata>``,
  ``convert<TopicMetadata>``: ``offered_qos_profiles`` read ``as<std::string>()`` for
  version >= 4) and ``rosbag2_transport/src/rosbag2_transport/qos.cpp``
  (``convert<Rosbag2QoS>::decode``: every policy ``as<int>()``), which
  ``rosbag2_transport/src/rosbag2_transport/player.cpp`` applies to that string.
* Jazzy: branch ``jazzy``, ``rosbag2_storage/include/rosbag2_storage/yaml.hpp``
  (version >= 9: the QoS a YAML sequence; 4-8: a string given to
  ``to_rclcpp_qos_vector``; ``type_description_hash`` from 7, ``custom_data`` from 6,
  ``ros_distro`` from 8) and ``rosbag2_storage/src/rosbag2_storage/qos.cpp``
  (``convert<rclcpp::QoS>::decode`` tells integer policies from named ones).

yaml-cpp's conversions are modelled on the composed YAML nodes: ``as<std::string>``
takes a scalar only (a sequence or a map throws), a missing key throws, integers
must be integer scalars in range. A reader's refusal raises `RefusedError`, as the C++
throws (``YAML::TypedBadConversion``, ``YAML::InvalidNode``).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["RefusedError", "read_humble", "read_jazzy"]

_INT = re.compile(r"^[-+]?[0-9]+$")
_TRUE = {"y", "Y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"}
_FALSE = {"n", "N", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"}

# rmw's policy names (rmw/qos_string_conversions.h), by the enum value rmw gives them.
_HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2}
_RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "best_available": 4}
_DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "best_available": 4}
_LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_topic": 3, "best_available": 5}
_HISTORY_UNKNOWN, _RELIABILITY_UNKNOWN, _DURABILITY_UNKNOWN, _LIVELINESS_UNKNOWN = 3, 3, 3, 4


class RefusedError(Exception):
    """The reader throws: the bag does not open."""


def _get(node: yaml.Node | None, key: str) -> yaml.Node:
    """``node[key]`` on a const yaml-cpp node: a missing key is an invalid node."""
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            if isinstance(k, yaml.ScalarNode) and k.value == key:
                return v
    raise RefusedError(f"invalid node: no {key!r}")


def _is_null(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == "tag:yaml.org,2002:null"


def _str(node: yaml.Node) -> str:
    """``as<std::string>()``: a scalar's text ("null" for a null); else it throws."""
    if _is_null(node):
        return "null"
    if not isinstance(node, yaml.ScalarNode):
        raise RefusedError(f"bad conversion to string of a {type(node).__name__}")
    return str(node.value)


def _int(node: yaml.Node, lo: int, hi: int) -> int:
    """``as<int>()`` / ``as<uint64_t>()``: an integer scalar in range."""
    text = _str(node)
    if not _INT.match(text) or not lo <= int(text) <= hi:
        raise RefusedError(f"bad conversion to integer of {text!r}")
    return int(text)


def _i32(node: yaml.Node) -> int:
    return _int(node, -(2**31), 2**31 - 1)


def _u64(node: yaml.Node) -> int:
    return _int(node, 0, 2**64 - 1)


def _bool(node: yaml.Node) -> bool:
    text = _str(node)
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    raise RefusedError(f"bad conversion to bool of {text!r}")


def _seq(node: yaml.Node) -> list[yaml.Node]:
    if not isinstance(node, yaml.SequenceNode):
        raise RefusedError(f"bad conversion to a sequence of a {type(node).__name__}")
    return list(node.value)


def _time(node: yaml.Node) -> tuple[int, int]:
    return _u64(_get(node, "sec")), _u64(_get(node, "nsec"))


def _qos_tail(node: yaml.Node) -> dict[str, Any]:
    return {
        "depth": _i32(_get(node, "depth")),
        "deadline": _time(_get(node, "deadline")),
        "lifespan": _time(_get(node, "lifespan")),
        "liveliness_lease_duration": _time(_get(node, "liveliness_lease_duration")),
        "avoid_ros_namespace_conventions": _bool(_get(node, "avoid_ros_namespace_conventions")),
    }


def _humble_qos(text: str) -> list[dict[str, Any]]:
    """Humble's player: ``YAML::Load(text).as<std::vector<Rosbag2QoS>>()``, policies as ints."""
    if text == "":
        return []  # player.cpp: an empty string is the default profile, not parsed
    root = yaml.compose(text)
    profiles = []
    for node in _seq(root) if root is not None else []:
        profile = {k: _i32(_get(node, k)) for k in _POLICIES}
        profiles.append(profile | _qos_tail(node))
    return profiles


_POLICIES = ("history", "reliability", "durability", "liveliness")
_NAMES = dict(zip(_POLICIES, (_HISTORY, _RELIABILITY, _DURABILITY, _LIVELINESS), strict=True))
_UNKNOWN = dict(
    zip(
        _POLICIES,
        (_HISTORY_UNKNOWN, _RELIABILITY_UNKNOWN, _DURABILITY_UNKNOWN, _LIVELINESS_UNKNOWN),
        strict=True,
    )
)


def _jazzy_profile(node: yaml.Node) -> dict[str, Any]:
    """Jazzy's ``convert<rclcpp::QoS>::decode``: integer policies (<= 8) or names (9)."""
    history = _get(node, "history")
    text = _str(history)
    if _INT.match(text) and 0 <= int(text) <= _HISTORY_UNKNOWN:
        profile = {k: _i32(_get(node, k)) for k in _POLICIES}
    else:  # rmw_qos_*_policy_from_str: an unknown name is the UNKNOWN policy
        profile = {k: _NAMES[k].get(_str(_get(node, k)), _UNKNOWN[k]) for k in _POLICIES}
    return profile | _qos_tail(node)


def _jazzy_qos(node: yaml.Node, version: int) -> list[dict[str, Any]]:
    if version >= 9:
        return [_jazzy_profile(n) for n in _seq(node)]
    text = _str(node)  # to_rclcpp_qos_vector(node.as<std::string>(), version)
    if text == "":
        return []
    root = yaml.compose(text)
    return [_jazzy_profile(n) for n in _seq(root)] if root is not None else []


def _common(info: yaml.Node) -> tuple[int, dict[str, Any]]:
    """The fields both readers read alike (``convert<BagMetadata>::decode``)."""
    version = _i32(_get(info, "version"))
    out: dict[str, Any] = {
        "version": version,
        "storage_identifier": _str(_get(info, "storage_identifier")),
        "duration_ns": _u64(_get(_get(info, "duration"), "nanoseconds")),
        "starting_time_ns": _u64(_get(_get(info, "starting_time"), "nanoseconds_since_epoch")),
        "message_count": _u64(_get(info, "message_count")),
    }
    out["relative_file_paths"] = [_str(n) for n in _seq(_get(info, "relative_file_paths"))]
    if version >= 3:
        out["compression_format"] = _str(_get(info, "compression_format"))
        out["compression_mode"] = _str(_get(info, "compression_mode"))
    if version >= 5:
        out["files"] = [
            (
                _str(_get(f, "path")),
                _u64(_get(_get(f, "starting_time"), "nanoseconds_since_epoch")),
                _u64(_get(_get(f, "duration"), "nanoseconds")),
                _u64(_get(f, "message_count")),
            )
            for f in _seq(_get(info, "files"))
        ]
    return version, out


def _root(text: str) -> yaml.Node:
    return _get(yaml.compose(text), "rosbag2_bagfile_information")


def read_humble(text: str) -> dict[str, Any]:
    """What Humble's ``MetadataIo::read_metadata`` and player make of a ``metadata.yaml``.

    Returns:
        The fields read; ``topics`` maps each name to (type, serialization format,
        QoS profiles as the player decodes them, message count).

    Raises:
        RefusedError: Humble's reader (or its player, on the QoS text) throws.
    """
    info = _root(text)
    version, out = _common(info)
    topics = {}
    for item in _seq(_get(info, "topics_with_message_count")):
        meta = _get(item, "topic_metadata")
        qos = _humble_qos(_str(_get(meta, "offered_qos_profiles"))) if version >= 4 else []
        topics[_str(_get(meta, "name"))] = (
            _str(_get(meta, "type")),
            _str(_get(meta, "serialization_format")),
            qos,
            _u64(_get(item, "message_count")),
        )
    out["topics"] = topics
    return out


def read_humble_qos(text: str) -> list[dict[str, Any]]:
    """Humble's player on one QoS text (a ``.db3`` topics row, an MCAP channel's)."""
    return _humble_qos(text)


def read_jazzy(text: str) -> dict[str, Any]:
    """What Jazzy's ``MetadataIo::read_metadata`` makes of a ``metadata.yaml``.

    Returns:
        As `read_humble`, with ``custom_data`` (version >= 6) and ``ros_distro`` (>= 8).

    Raises:
        RefusedError: Jazzy's reader throws.
    """
    info = _root(text)
    version, out = _common(info)
    topics = {}
    for item in _seq(_get(info, "topics_with_message_count")):
        meta = _get(item, "topic_metadata")
        qos = _jazzy_qos(_get(meta, "offered_qos_profiles"), version) if version >= 4 else []
        if version >= 7:
            _str(_get(meta, "type_description_hash"))
        topics[_str(_get(meta, "name"))] = (
            _str(_get(meta, "type")),
            _str(_get(meta, "serialization_format")),
            qos,
            _u64(_get(item, "message_count")),
        )
    out["topics"] = topics
    if version >= 6:
        custom = _get(info, "custom_data")
        pairs = custom.value if isinstance(custom, yaml.MappingNode) else []
        out["custom_data"] = {_str(k): _str(v) for k, v in pairs}
    if version >= 8:
        out["ros_distro"] = _str(_get(info, "ros_distro"))
    return out


def read_jazzy_qos(text: str) -> list[dict[str, Any]]:
    """Jazzy's ``to_rclcpp_qos_vector`` on one QoS text (a ``.db3`` row, an MCAP channel)."""
    return _jazzy_qos(yaml.ScalarNode("tag:yaml.org,2002:str", text), 8)
