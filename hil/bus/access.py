"""Access control in secure mode: who may put on which topic, keyed on the certificate.

Zenoh's own ``access_control`` (its ACL interceptor) enforces it; hil only writes
the rules (`access_control`), which every secure session carries unless its Zenoh
configuration file has its own. A put is allowed on the way in only from the roles
that own its topic, as the certificate's common name says (`hil.bus.certs.ROLES`):

=========  ===================================================================
camera     the camera images and camera info
runner     flight and gimbal commands, detections, target estimates, stage
           timings, annotations
bridge     the aircraft state, the touchdown report
launcher   the lockstep clock
=========  ===================================================================

The lockstep acks (`hil.bus.clock.ACK_TOPIC`) may come from the three nodes, and the
recorder puts nothing. Everything else a session needs (declaring subscribers and
queryables, liveliness tokens and queries, queries and replies) is allowed for every
role, and puts are allowed on the way out to anyone: the receiving session decides.
Anything not allowed is denied: a peer with a valid certificate of another role can
connect, but its puts on a topic it does not own never reach the subscriber.
"""

from __future__ import annotations

from typing import Any

from hil import topics
from hil.bus.certs import ROLES
from hil.bus.clock import ACK_TOPIC, CLOCK_TOPIC
from hil.bus.keys import LIVELINESS_ADMIN_SPACE

__all__ = ["TOPIC_OWNERS", "TOUCHDOWN_TOPIC", "access_control"]

#: The bridge's end-of-run report.
TOUCHDOWN_TOPIC = "/hil/touchdown"

#: Per role, the topics it may put on.
TOPIC_OWNERS: dict[str, tuple[str, ...]] = {
    "camera": (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW, topics.CAMERA_INFO, ACK_TOPIC),
    "runner": (
        topics.FLIGHT_CONTROL,
        topics.GIMBAL_ROTATION,
        topics.DETECTION,
        topics.TARGET_ESTIMATE,
        topics.STAGE_TIMING,
        topics.IMAGE_ANNOTATIONS,
        ACK_TOPIC,
    ),
    "bridge": (topics.UAV_STATE, TOUCHDOWN_TOPIC, ACK_TOPIC),
    "launcher": (CLOCK_TOPIC,),
    "recorder": (),
}

_META = [
    "declare_subscriber",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
    "query",
    "reply",
]


def _keys(topic: str, domain_id: int) -> list[str]:
    # rmw_zenoh keys: <domain>/<topic without its slash>/<type>/<hash>.
    return [f"{domain_id}/{topic.lstrip('/')}/**"]


def access_control(domain_id: int = 0) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for a secure run (module docstring).

    Args:
        domain_id: The ROS domain of the run's key expressions.

    Returns:
        The section, ready for ``zenoh.Config.insert_json5("access_control", ...)``.
    """
    rules: list[dict[str, Any]] = [
        {
            "id": "session",
            "messages": _META,
            "flows": ["egress", "ingress"],
            "permission": "allow",
            # `**` never matches a verbatim `@` chunk: the liveliness space needs its own.
            "key_exprs": ["**", f"{LIVELINESS_ADMIN_SPACE}/**"],
        },
        {
            "id": "send",
            "messages": ["put"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        },
    ]
    subjects: list[dict[str, Any]] = [{"id": "anyone", "cert_common_names": list(ROLES)}]
    policies: list[dict[str, Any]] = [{"rules": ["session", "send"], "subjects": ["anyone"]}]
    for role, owned in TOPIC_OWNERS.items():
        if not owned:
            continue
        keys = [k for topic in owned for k in _keys(topic, domain_id)]
        rule = f"{role}-puts"
        rules.append(
            {
                "id": rule,
                "messages": ["put"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": keys,
            }
        )
        subjects.append({"id": role, "cert_common_names": [role]})
        policies.append({"rules": [rule], "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
