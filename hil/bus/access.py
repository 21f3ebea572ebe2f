"""Access control in secure mode: who may put on and receive which topic, by certificate.

Zenoh's own ``access_control`` (its ACL interceptor) enforces it; hil only writes
the rules (`access_control`), which every secure session carries unless its Zenoh
configuration file has its own. Each session checks every link by the peer's
certificate common name (`hil.bus.certs.ROLES`), both ways:

* **puts in** (ingress): a put is taken only from the roles that own its topic
  (each node's ``publishes`` in the catalog, `hil.node_specs`):

  =========  ================================================================
  camera     the camera images and camera info
  runner     flight and gimbal commands, detections, target estimates, stage
             timings, annotations
  bridge     the aircraft state, the touchdown report
  launcher   the lockstep clock, its own heartbeat
  =========  ================================================================

  The lockstep acks (`hil.bus.clock.ACK_TOPIC`) may come from the three nodes, and
  the recorder puts nothing.
* **puts out** (egress): a put is sent only to the roles that subscribe its topic
  (each node's ``subscribes`` and ``lockstep_subscribes``, `TOPIC_READERS`): the
  camera gets the aircraft state, the runner the camera images and the state, the
  bridge the flight and gimbal commands, the three of them the lockstep clock and
  acks. The recorder's role and the launcher's receive every topic (the documented
  exceptions: ``hil record`` records the run, and ``hil up`` records it with
  ``--record``, serves it with ``--foxglove`` and watches every node's heartbeat in
  its own session). So a peer with a valid camera certificate that subscribes the
  flight commands gets nothing: no session sends them over its link.

Everything else a session needs (declaring subscribers and queryables, liveliness
tokens and queries, queries and replies) is allowed for every role. Anything not
allowed is denied. Each rule names its topics by `hil.bus.keys.topic_pattern`
(``<domain>/<topic>/*/*``), so ``/camera/image`` does not cover
``/camera/image/compressed``.

A configuration file with its own ``access_control`` replaces these rules; it is
checked before any session opens (`denied_put`, `denied_read`), so rules that would
deny a role a put on a topic it owns, or a topic it subscribes, are a one-line error
instead of a run whose samples vanish. The check follows Zenoh's decision: with
``default_permission`` deny a put is allowed only when an ``allow`` rule matches it;
with allow, only when no ``deny`` rule does. A rule matches when a policy joins it to
a subject whose ``cert_common_names`` hold the role (a subject without any matches
every role), its ``messages`` hold ``put``, its ``flows`` the direction (``ingress``
for the owner's put, ``egress`` for the reader's; no ``flows``: both) and one of its
``key_exprs`` includes the topic's key. Subjects narrowed by interface, username or
link protocol are taken to match, so the check can miss a denial there but never
reports one that Zenoh would not make.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hil import topics
from hil.bus.certs import ROLES
from hil.bus.clock import ACK_TOPIC, ACK_TYPE, CLOCK_TOPIC, CLOCK_TYPE
from hil.bus.keys import LIVELINESS_ADMIN_SPACE, topic_pattern
from hil.derived import derived
from hil.node_specs import NODE_SPECS, topic_owners, topic_readers

__all__ = [
    "TOPIC_OWNERS",
    "TOPIC_READERS",
    "TOUCHDOWN_TOPIC",
    "access_control",
    "denied_put",
    "denied_read",
]

#: The bridge's end-of-run report.
TOUCHDOWN_TOPIC = topics.TOUCHDOWN

#: Per role, the topics it may put on (the catalog's ``publishes``,
#: `hil.node_specs.topic_owners`).
TOPIC_OWNERS: Mapping[str, tuple[str, ...]] = derived(topic_owners)

#: Per role, the topics it may receive (the catalog's ``subscribes``; None: every
#: topic, the recorder and the launcher; `hil.node_specs.topic_readers`).
TOPIC_READERS: Mapping[str, tuple[str, ...] | None] = derived(topic_readers)

_META = [
    "declare_subscriber",
    "declare_queryable",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
    "query",
    "reply",
]


def _put_rule(
    rule: str, flow: str, topics_: Sequence[str] | None, domain_id: int
) -> dict[str, Any]:
    """Allow puts on ``topics_`` (None: every key) in one direction."""
    # rmw_zenoh keys: <domain>/<topic without its slash>/<type>/<hash>; `/camera/image`
    # must not cover `/camera/image/compressed`, hence the two single chunks.
    keys = ["**"] if topics_ is None else [topic_pattern(t, domain_id) for t in topics_]
    return {
        "id": rule,
        "messages": ["put"],
        "flows": [flow],
        "permission": "allow",
        "key_exprs": keys,
    }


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
    ]
    subjects: list[dict[str, Any]] = [{"id": "anyone", "cert_common_names": list(ROLES)}]
    policies: list[dict[str, Any]] = [{"rules": ["session"], "subjects": ["anyone"]}]
    for role in ROLES:
        owned, reads = TOPIC_OWNERS.get(role, ()), TOPIC_READERS.get(role, ())
        mine: list[str] = []
        if owned:
            mine.append(f"{role}-puts")
            rules.append(_put_rule(mine[-1], "ingress", owned, domain_id))
        if reads is None or reads:
            mine.append(f"{role}-reads")
            rules.append(_put_rule(mine[-1], "egress", reads, domain_id))
        if mine:
            subjects.append({"id": role, "cert_common_names": [role]})
            policies.append({"rules": mine, "subjects": [role]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def _matches(rule: Mapping[str, Any], key: str, flow: str = "ingress") -> bool:
    """Whether an ACL rule covers a put on the concrete key ``key`` in ``flow``."""
    import zenoh

    if "put" not in (rule.get("messages") or ()):
        return False
    if flow not in (rule.get("flows") or (flow,)):
        return False
    target = zenoh.KeyExpr(key)
    for expr in rule.get("key_exprs") or ():
        try:
            if zenoh.KeyExpr(str(expr)).includes(target):
                return True
        except zenoh.ZError:
            continue  # Zenoh rejects such a file when it loads it
    return False


def _rules_of(section: Mapping[str, Any], role: str) -> list[Mapping[str, Any]]:
    """The rules that apply to a session whose certificate names ``role``."""
    subjects = {
        str(s.get("id")): s for s in section.get("subjects") or () if isinstance(s, Mapping)
    }
    rules = {str(r.get("id")): r for r in section.get("rules") or () if isinstance(r, Mapping)}
    found: list[Mapping[str, Any]] = []
    for policy in section.get("policies") or ():
        if not isinstance(policy, Mapping):
            continue
        names = [
            subjects[str(i)].get("cert_common_names")
            for i in policy.get("subjects") or ()
            if str(i) in subjects
        ]
        if any(cns is None or role in cns for cns in names):
            found += [rules[str(i)] for i in policy.get("rules") or () if str(i) in rules]
    return found


def denied_put(section: Mapping[str, Any], domain_id: int = 0) -> tuple[str, str] | None:
    """The first (role, topic) whose owner's put the ``access_control`` section denies.

    Args:
        section: A Zenoh ``access_control`` section (a file's, as JSON).
        domain_id: The ROS domain of the run's key expressions.

    Returns:
        None when every role may put on every topic it owns (`TOPIC_OWNERS`), or
        access control is off.
    """
    return _denied(section, domain_id, "ingress", TOPIC_OWNERS)


def denied_read(section: Mapping[str, Any], domain_id: int = 0) -> tuple[str, str] | None:
    """The first (role, topic) that a role subscribes and the section keeps from it.

    The sender's session decides (an egress put towards the role's session), so a
    topic a role reads must be allowed on the way out to it.

    Args:
        section: A Zenoh ``access_control`` section (a file's, as JSON).
        domain_id: The ROS domain of the run's key expressions.

    Returns:
        None when every role may receive every topic it subscribes (`TOPIC_READERS`;
        for a role that reads every topic, every topic of the run), or access control
        is off.
    """
    every = tuple(dict.fromkeys(t for ts in TOPIC_OWNERS.values() for t in ts))
    wanted = {role: every if reads is None else reads for role, reads in TOPIC_READERS.items()}
    return _denied(section, domain_id, "egress", wanted)


def _denied(
    section: Mapping[str, Any],
    domain_id: int,
    flow: str,
    table: Mapping[str, Sequence[str] | None],
) -> tuple[str, str] | None:
    """The first (role, topic) of ``table`` whose put in ``flow`` the section denies."""
    from hil.bus.keys import topic_key

    if not section.get("enabled"):
        return None
    default_allow = section.get("default_permission") == "allow"
    for role, wanted_topics in table.items():
        rules = _rules_of(section, role)
        for topic in wanted_topics or ():
            key = topic_key(topic, _topic_type(topic), domain_id)
            wanted = "deny" if default_allow else "allow"
            hit = any(r.get("permission") == wanted and _matches(r, key, flow) for r in rules)
            if hit == default_allow:
                return role, topic
    return None


#: The type of every topic a role owns (for its concrete key).
_TOPIC_TYPES: dict[str, str] = {
    **topics.TOPIC_TYPES,
    TOUCHDOWN_TOPIC: "std_msgs/msg/String",
    ACK_TOPIC: ACK_TYPE,
    CLOCK_TOPIC: CLOCK_TYPE,
    topics.LAUNCHER_BEAT: "std_msgs/msg/String",  # hil up's own heartbeat
}


def _topic_type(topic: str) -> str:
    """A role's topic's type: the pipeline's and the run's, or a catalog node's heartbeat."""
    if topic in _TOPIC_TYPES:
        return _TOPIC_TYPES[topic]
    for spec in NODE_SPECS.values():
        if spec.heartbeat == topic:
            return spec.heartbeat_msg_type
    raise KeyError(f"topic {topic}: no type in hil.topics or the node catalog")
