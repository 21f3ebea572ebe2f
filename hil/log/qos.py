"""QoS profiles as rosbag2 records them: the ``offered_qos_profiles`` text of a topic.

rosbag2 keeps, for every topic, the QoS its publishers offered, as a YAML sequence
of profiles: in the ``topics`` table of a ``.db3``, in ``metadata.yaml``, and in an
MCAP channel's metadata under ``offered_qos_profiles`` (rosbag2's
``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``create_topic``, which also writes
``topic_type_hash``). ``ros2 bag play`` offers that QoS again when it replays, so a
log without it plays latched topics as volatile. The text is what rosbag2's
``serialize_rclcpp_qos_vector`` writes for metadata version 9 (Jazzy): policy names
in lower case, durations as ``sec``/``nsec`` with rmw's infinite duration
(``RMW_DURATION_INFINITE``, 2**63 - 1 ns) as 9223372036 s 854775807 ns.

Which profile a topic gets when hil writes an MCAP:

* hil's own publishers (`hil.bus`) use rmw_zenoh's default profile: reliable,
  volatile, keep-last 10 (`HIL_PROFILE`);
* a converted log keeps the profiles its input recorded (a ROS 2 bag's, an MCAP
  channel's); a ROS 1 connection has none, and gets `LATCHED_PROFILE` (reliable,
  transient-local, keep-last 1) when it was latched, else `HIL_PROFILE`.
"""

from __future__ import annotations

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
    """One offered QoS profile, policies named as rosbag2 writes them (lower case).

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

    def yaml_lines(self) -> list[str]:
        """The profile as one item of rosbag2's YAML sequence."""
        lines = [f"- history: {self.history}", f"  depth: {self.depth}"]
        lines += [f"  reliability: {self.reliability}", f"  durability: {self.durability}"]
        for name, (sec, nsec) in (("deadline", self.deadline), ("lifespan", self.lifespan)):
            lines += [f"  {name}:", f"    sec: {sec}", f"    nsec: {nsec}"]
        sec, nsec = self.liveliness_lease_duration
        lines += [f"  liveliness: {self.liveliness}", "  liveliness_lease_duration:"]
        lines += [f"    sec: {sec}", f"    nsec: {nsec}"]
        avoid = "true" if self.avoid_ros_namespace_conventions else "false"
        lines.append(f"  avoid_ros_namespace_conventions: {avoid}")
        return lines


#: What hil's publishers offer: rmw_zenoh's default profile (`hil.bus.keys`).
HIL_PROFILE = QosProfile()

#: What a latched ROS 1 topic becomes: the last message kept for late joiners.
LATCHED_PROFILE = QosProfile(depth=1, durability="transient_local")


def dump_profiles(profiles: Sequence[QosProfile]) -> str:
    """Return ``offered_qos_profiles`` text: rosbag2's YAML sequence (empty: ``""``)."""
    return "\n".join(line for p in profiles for line in p.yaml_lines())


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
