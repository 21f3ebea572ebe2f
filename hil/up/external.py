"""External nodes of ``hil up``: nodes the user starts, joined, and judged by what they did.

``hil up --external jetson-runner`` (or ``external = true`` in a node's launch table)
starts every other node as usual and leaves that one to the user: a third party's
runner on the bench, a camera driver, a DJI bridge of their own. The launcher picks
the external node's identity as it does for its own nodes (a GID key, so the
publisher GIDs of its topics are known in advance: `hil.bus.transport.derived_gid`)
and writes it, with the endpoints to join and the peers' GIDs, to the **join file**
(`join_document`; docs/external.md shows it). The external node publishes under
those GIDs (the rmw_zenoh attachment's, `hil.bus.attachment`), announces itself
with a liveliness token under its catalog name, and the run waits up to the join
timeout for that token (`wait_joined`). The peers then trust it exactly as they
trust hil's own node: the bridge obeys only those GIDs; a command under any other
GID is refused, counted by the GID that sent it and named in the verdict
(`foreign_publishers`), and the run fails. docs/decisions.md says why the launcher
hands the identity out rather than learning it.

In secure mode the launcher also reads, from its own Zenoh admin space, the role
that each joined session's certificate names (the common name of its link's peer
certificate, Zenoh's ``auth_identifier``: `certificate_roles`). A session announcing
an external node under a certificate of another role (a runner with a camera's
certificate) is a **denied peer** (`denied_peers`): access control drops what it puts
as that node, so the run fails at once (`hil.up.faults.FaultLog.denied`) naming the
session and both roles, instead of hovering in silence. A peer whose certificate is
not from the run's CA, or out of its validity, never opens a link: the TLS handshake
fails, Zenoh logs it only in the listening process, and the run fails at the join
timeout, whose message says what a secure join needs.

An external node cannot follow the lockstep clock unless it implements its
protocol (`hil.bus.clock`): a run with one is live (``hil up`` refuses
``--lockstep`` with it), except a ROS 1 controller behind ``--ros1``, for which the
ROS bridge follows the clock (`hil_adapters.ros1_lockstep`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from hil.node_specs import NODE_SPECS, launched_nodes, node_spec
from hil.up.errors import UpError

__all__ = [
    "JOIN_FORMAT",
    "JOIN_FORMAT_VERSION",
    "SessionWatch",
    "certificate_roles",
    "denied_peers",
    "external_names",
    "foreign_publishers",
    "join_document",
    "judge",
    "node_sessions",
    "refused_by_publisher",
    "wait_joined",
    "write_join",
]

#: The join file's ``format`` and ``format_version``.
JOIN_FORMAT = "hil-up-join"
JOIN_FORMAT_VERSION = 1


def external_names(values: Iterable[str]) -> tuple[str, ...]:
    """The nodes ``--external`` names (repeatable, or a comma list), as ROS 2 node names.

    Each is a node of the catalog that ``hil up`` starts, by its ``hil node`` name
    (``jetson-runner``) or its ROS 2 node name (``jetson_runner``).

    Raises:
        UsageError: A name is not such a node, or every node would be external.
    """
    from hil.errors import UsageError

    started = launched_nodes()
    by_name = {n: spec.name for spec in started for n in (spec.name, spec.cli_name)}
    names: list[str] = []
    for value in values:
        for part in (p.strip() for p in value.split(",")):
            if part not in by_name:
                known = ", ".join(str(spec.cli_name) for spec in started)
                raise UsageError(f"--external: expected one of {known}, found {part!r}")
            if by_name[part] not in names:
                names.append(by_name[part])
    if names and len(names) == len(started):
        raise UsageError("--external: every node is external; hil up would start none")
    order = [spec.name for spec in started]
    return tuple(sorted(names, key=order.index))


def _gids(key: bytes, topics: Iterable[str]) -> dict[str, str]:
    from hil.bus.transport import derived_gid

    return {topic: derived_gid(key, topic).hex() for topic in topics}


def join_document(
    externals: Sequence[str],
    keys: Mapping[str, bytes],
    listen: Mapping[str, tuple[str, ...]],
    launcher_ep: str,
    settings: Mapping[str, Any],
) -> dict[str, Any]:
    """What an external node needs to join the run: the join file's content.

    Args:
        externals: The external nodes (ROS 2 node names).
        keys: Per node (and ``hil_up``), its GID key.
        listen: Per node, its listen endpoints.
        launcher_ep: The launcher's own endpoint.
        settings: ``scenario``, ``seed``, ``secure`` (the run's).

    Returns:
        ``format``, ``format_version``, the run's settings and, per external node
        (``nodes``): ``listen`` (where its peers look for it), ``connect`` (the
        others and the launcher), ``gid_key`` (hex), ``publisher_gids`` (topic -> the
        GID its publisher of that topic must use) and ``peer_gids`` (per peer it
        takes messages from, topic -> that peer's GID); ``topic_keys``: each
        pipeline topic's exact rmw_zenoh data key (`hil.bus.keys.topic_key`).
    """
    nodes: dict[str, Any] = {}
    for name in externals:
        spec = node_spec(name)
        others = [ep for other, eps in listen.items() if other != name for ep in eps]
        nodes[name] = {
            "listen": list(listen[name]),
            "connect": [*others, launcher_ep],
            "gid_key": keys[name].hex(),
            "publisher_gids": _gids(keys[name], spec.publishes),
            "peer_gids": {
                peer: _gids(keys[peer], NODE_SPECS[peer].publishes or _launcher_topics())
                for peer in spec.trusts
            },
        }
    from hil import topics
    from hil.bus.keys import topic_key

    return {
        "format": JOIN_FORMAT,
        "format_version": JOIN_FORMAT_VERSION,
        **settings,
        "topic_keys": {t: topic_key(t, typename) for t, typename in topics.TOPIC_TYPES.items()},
        "nodes": nodes,
    }


def _launcher_topics() -> tuple[str, ...]:
    from hil import topics

    return (topics.CLOCK, topics.CLOCK_ACK)


def write_join(path: Path, document: Mapping[str, Any]) -> None:
    """Write the join file whole (a reader never sees half of it): mode 0600, it holds keys."""
    tmp = path.with_name(path.name + ".part")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as out:
        json.dump(document, out, indent=2, sort_keys=True)
    os.replace(tmp, path)


class SessionWatch:
    """Every Zenoh session whose liveliness token announced node ``name`` while it ran.

    A liveliness subscriber with history, declared before the run: a session that
    announced the name and left before the end (a second runner stopped early, or slow
    to answer a query on a loaded machine) is still named, which a query at the end
    would miss.
    """

    def __init__(self, launcher: Any, name: str) -> None:
        from hil.bus.keys import liveliness_pattern

        self.name = name
        self.zids: set[str] = set()
        pattern = liveliness_pattern(launcher.domain_id, "NN", name)
        self._sub = launcher.session.liveliness().declare_subscriber(
            pattern, self._on_token, history=True
        )

    def _on_token(self, sample: Any) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) >= 9 and parts[-1] == self.name:
            self.zids.add(parts[2])

    def sessions(self) -> list[str]:
        """The sessions seen so far, sorted."""
        return sorted(self.zids)


def node_sessions(launcher: Any, name: str, timeout_s: float = 0.5) -> list[str]:
    """The Zenoh session ids whose liveliness token announces node ``name`` (sorted)."""
    from hil.bus.keys import liveliness_pattern

    pattern = liveliness_pattern(launcher.domain_id, "NN", name)
    zids: set[str] = set()
    for reply in launcher.session.liveliness().get(pattern, timeout=timeout_s):
        sample = reply.ok
        if sample is not None:
            parts = str(sample.key_expr).split("/")
            if len(parts) >= 9 and parts[-1] == name:
                zids.add(parts[2])
    return sorted(zids)


def certificate_roles(launcher: Any, timeout_s: float = 1.0) -> dict[str, str]:
    """Per session linked to the launcher, the role its TLS certificate names.

    Read from the launcher's own admin space (`hil.bus.config.ZenohConfig.adminspace`,
    on in secure mode): each link's ``auth_identifier``, the common name of the peer's
    certificate. Empty without TLS or with the admin space off; a session that is not
    linked to the launcher directly is not in it.
    """
    zid = str(launcher.session.info.zid())
    roles: dict[str, str] = {}
    for reply in launcher.session.get(
        f"@/{zid}/session/transport/unicast/*/link/*", timeout=timeout_s
    ):
        sample = reply.ok
        if sample is None:
            continue
        try:
            link = json.loads(sample.payload.to_bytes())
        except ValueError:
            continue
        parts = str(sample.key_expr).split("/")
        if isinstance(link, dict) and link.get("auth_identifier") and len(parts) > 5:
            roles[parts[5]] = str(link["auth_identifier"])
    return roles


def denied_peers(joined: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The sessions that joined as an external node with a certificate of another role.

    Args:
        joined: `wait_joined`'s account (its ``certificates``: session -> role).

    Returns:
        One entry per such session: ``node``, ``session``, ``role`` (its
        certificate's), ``expected_role`` (the node's, `hil.node_specs`),
        ``description``.
    """
    out = []
    for name, entry in joined.items():
        expected = node_spec(name).role
        for zid, role in sorted((entry.get("certificates") or {}).items()):
            if role is not None and role != expected:
                out.append(
                    {
                        "node": name,
                        "session": zid,
                        "role": role,
                        "expected_role": expected,
                        "description": (
                            f"session {zid} joined as {name} with a {role} certificate, "
                            f"not {expected}: access control denies it {expected}'s topics"
                        ),
                    }
                )
    return out


def wait_joined(
    launcher: Any,
    externals: Sequence[str],
    timeout_s: float,
    check: Any,
    join_file: Path,
) -> dict[str, dict[str, Any]]:
    """Wait for every external node's liveliness token, at most ``timeout_s``.

    Args:
        launcher: The launcher's Zenoh transport.
        externals: The external nodes.
        timeout_s: The join timeout.
        check: Called while waiting (raises when a started node died).
        join_file: Named in the message of a node that never joined.

    Returns:
        Per external node: ``sessions`` (the session ids announcing it when it
        joined), ``joined_after_s`` and ``certificates`` (per session, the role its
        certificate names, None when unknown: no TLS, or no direct link to the
        launcher; `certificate_roles`).

    Raises:
        UpError: A node did not join in time.
    """
    t0 = time.monotonic()
    secure = _tls(launcher)
    joined: dict[str, dict[str, Any]] = {}
    while True:
        check()
        for name in externals:
            if name not in joined and (zids := node_sessions(launcher, name)):
                joined[name] = {"sessions": zids, "joined_after_s": time.monotonic() - t0}
        if len(joined) == len(externals):
            roles = certificate_roles(launcher)
            for entry in joined.values():
                entry["certificates"] = {z: roles.get(z) for z in entry["sessions"]}
            return joined
        if time.monotonic() - t0 >= timeout_s:
            missing = ", ".join(n for n in externals if n not in joined)
            tls = (
                "; in secure mode its certificate must be from the run's CA and valid now, "
                "or the TLS handshake refuses it"
                if secure
                else ""
            )
            raise UpError(
                f"hil up: external node {missing} did not join within {timeout_s:g} s "
                f"(its identity and endpoints: {join_file}{tls})"
            )
        time.sleep(0.1)


def _tls(launcher: Any) -> bool:
    config = getattr(launcher, "config", None)
    return getattr(config, "secure", None) is not None


def refused_by_publisher(bridge: Mapping[str, Any]) -> dict[str, int]:
    """GID hex -> the ``publisher`` refusals of each publisher the bridge did not obey.

    Read from the bridge's ``commands_by_publisher`` (`hil.bus.command_gate`).
    """
    by_publisher = bridge.get("commands_by_publisher") or {}
    if not isinstance(by_publisher, dict):
        return {}
    out = {}
    for gid, entry in by_publisher.items():
        rejected = entry.get("rejected") if isinstance(entry, dict) else None
        count = rejected.get("publisher", 0) if isinstance(rejected, dict) else 0
        if count and gid != "none":
            out[gid] = int(count)
    return out


def foreign_publishers(
    refused: Mapping[str, Any], keys: Mapping[str, bytes], runner_sessions: Sequence[str]
) -> list[dict[str, Any]]:
    """The publishers other than the runner whose commands the bridge refused, named.

    A GID that one of the run's nodes is known to use (its key's) is named by that
    node; any other is an unknown publisher: the sessions that announced the
    runner's name by the end are listed beside it (a second ``jetson_runner``).

    Args:
        refused: `refused_by_publisher` of the bridge's report (GID hex -> count).
        keys: The run's GID keys by node.
        runner_sessions: The session ids announcing ``jetson_runner`` at the end.

    Returns:
        One entry per GID: ``gid``, ``commands``, ``node`` (None: unknown),
        ``description``.
    """
    from hil import topics
    from hil.bus.transport import derived_gid

    known = {
        derived_gid(key, topic).hex(): name
        for name, key in keys.items()
        for topic in (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION)
    }
    out = []
    for gid, count in sorted(refused.items()):
        node = known.get(gid)
        who = f"node {node}" if node else "an unknown publisher"
        if node is None and len(runner_sessions) > 1:
            who += f" (sessions announcing jetson_runner: {', '.join(runner_sessions)})"
        out.append(
            {
                "gid": gid,
                "commands": int(count),
                "node": node,
                "description": f"{int(count)} commands from {who}, GID {gid}",
            }
        )
    return out


def judge(
    externals: Sequence[str],
    joined: Mapping[str, Mapping[str, Any]],
    bridge: Mapping[str, Any],
    keys: Mapping[str, bytes],
    runner_sessions: Sequence[str],
    runner: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The run's extras about who flew it: ``external``, ``commanded_by`` and the rest.

    The rest: ``foreign_publishers`` and ``denied_peers`` (`denied_peers`). What each
    external node did: the runner, the commands the bridge accepted from it
    (``commands_accepted``); the camera, the frames hil's runner took from its
    publishers (``frames_taken``) and those it ignored from any other
    (``frames_ignored``: they never reached the pipeline); the bridge, its touchdown
    report (``bridge`` is then that report, whose gate counts hil's bridge adds).

    Args:
        externals: The external nodes.
        joined: `wait_joined`'s account of each.
        bridge: The bridge's report (or its touchdown report, when it is external).
        keys: The run's GID keys by node.
        runner_sessions: The session ids announcing ``jetson_runner`` at the end.
        runner: hil's runner's report (None or empty: the runner is external).
    """
    accepted = int(bridge.get("commands_accepted", 0) or 0)
    did: dict[str, dict[str, Any]] = {"jetson_runner": {"commands_accepted": accepted}}
    if runner:
        did["virtual_camera"] = {
            "frames_taken": int(runner.get("frames_received", 0)),
            "frames_ignored": int(runner.get("frames_ignored", 0)),
        }
    external = {name: {**dict(joined.get(name, {})), **did.get(name, {})} for name in externals}
    flown = "jetson_runner (external)" if "jetson_runner" in externals else "jetson_runner"
    return {
        "external": external,
        "commanded_by": flown if accepted > 0 else None,
        "foreign_publishers": foreign_publishers(
            refused_by_publisher(bridge), keys, runner_sessions
        ),
        "denied_peers": denied_peers(joined),
    }
