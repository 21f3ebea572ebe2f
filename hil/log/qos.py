"""QoS profiles as rosbag2 records them: the ``offered_qos_profiles`` text of a topic.

rosbag2 keeps, for every topic, the QoS its publishers offered, as a YAML sequence
of profiles: in the ``topics`` table of a ``.db3``, in ``metadata.yaml``, and in an
MCAP channel's metadata under ``offered_qos_profiles`` (rosbag2's
``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``create_topic``, which also writes
``topic_type_hash``). ``ros2 bag play`` offers that QoS again when it replays, so a
log without it plays latched topics as volatile. The text `dump_profiles` writes
is the one a version-8 bag folder carries (rosbags' ``dump_qos_v8``, the function
`hil.log.bag_writer.write_rosbag2` writes that folder's QoS with): policies as
rmw's integers, durations as ``sec``/``nsec`` with rmw's infinite duration
(``RMW_DURATION_INFINITE``, 2**63 - 1 ns) as 9223372036 s 854775807 ns. Humble's
``rosbag2_transport`` reads the policies only as integers (it throws on a name),
Jazzy's reads both; Jazzy's version 9 writes names, which is why a hil MCAP no
longer does (docs/decisions.md). Readers take both: a log's text is parsed with
rosbags' ``parse_qos``, which tells names from integers.

Which profile a topic gets when hil writes an MCAP:

* hil's own publishers (`hil.bus`) use rmw_zenoh's default profile: reliable,
  volatile, keep-last 10 (`HIL_PROFILE`);
* a converted log keeps the profiles its input recorded (a ROS 2 bag's, an MCAP
  channel's); a ROS 1 connection has none, and gets `LATCHED_PROFILE` (reliable,
  transient-local, keep-last 1) when it was latched, else `HIL_PROFILE`.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "HIL_PROFILE",
    "LATCHED_PROFILE",
    "QOS_KEY",
    "TYPE_HASH_KEY",
    "QosProfile",
    "dump_profiles",
    "profiles_from_rosbags",
]

#: The MCAP channel metadata keys rosbag2 writes.
QOS_KEY = "offered_qos_profiles"
TYPE_HASH_KEY = "topic_type_hash"

#: rmw's infinite duration, as rosbag2 writes it (s, ns).
INFINITE = (9_223_372_036, 854_775_807)


@dataclass(frozen=True, slots=True)
class QosProfile:
    """One offered QoS profile, policies named as rosbag2 version 9 names them (lower case).

    Attributes:
        history: ``keep_last``, ``keep_all``, ``system_default`` or ``unknown``.
        depth: The history depth.
        reliability: ``reliable``, ``best_effort``, ...
        durability: ``volatile``, ``transient_local``, ...
        deadline: (s, ns).
        lifespan: (s, ns).
        liveliness: ``automatic``, ``manual_by_topic``, ...
        liveliness_lease_duration: (s, ns).
        avoid_ros_namespace_conventions: As in rclcpp.
    """

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = INFINITE
    avoid_ros_namespace_conventions: bool = False

    def to_rosbags(self) -> Any:
        """The profile as rosbags' ``Qos`` (its policies rmw's enums)."""
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        return Qos(
            QosHistory[self.history.upper()],
            self.depth,
            QosReliability[self.reliability.upper()],
            QosDurability[self.durability.upper()],
            QosTime(*self.deadline),
            QosTime(*self.lifespan),
            QosLiveliness[self.liveliness.upper()],
            QosTime(*self.liveliness_lease_duration),
            self.avoid_ros_namespace_conventions,
        )


#: What hil's publishers offer: rmw_zenoh's default profile (`hil.bus.keys`).
HIL_PROFILE = QosProfile()

#: What a latched ROS 1 topic becomes: the last message kept for late joiners.
LATCHED_PROFILE = QosProfile(depth=1, durability="transient_local")


def dump_profiles(profiles: Sequence[QosProfile]) -> str:
    """Return ``offered_qos_profiles`` text: integer policies, as a version-8 bag has.

    The text is rosbags' ``dump_qos_v8`` of the profiles, the one function that
    writes both an MCAP channel's QoS and a version-8 bag folder's (empty: ``""``).
    """
    if not profiles:
        return ""
    return _dump_v8(tuple(profiles))


@functools.cache
def _dump_v8(profiles: tuple[QosProfile, ...]) -> str:
    from rosbags.rosbag2.metadata import dump_qos_v8

    return str(dump_qos_v8([p.to_rosbags() for p in profiles]))


def profiles_from_rosbags(qos: Sequence[Any]) -> list[QosProfile]:
    """Convert rosbags' ``Qos`` tuples (a ROS 2 bag connection's) to profiles."""
    return [
        QosProfile(
            history=q.history.name.lower(),
            depth=int(q.depth),
            reliability=q.reliability.name.lower(),
            durability=q.durability.name.lower(),
            deadline=(int(q.deadline.sec), int(q.deadline.nsec)),
            lifespan=(int(q.lifespan.sec), int(q.lifespan.nsec)),
            liveliness=q.liveliness.name.lower(),
            liveliness_lease_duration=(
                int(q.liveliness_lease_duration.sec),
                int(q.liveliness_lease_duration.nsec),
            ),
            avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions),
        )
        for q in qos
    ]
