"""The node catalog: one frozen `NodeSpec` per node, and every table derived from it.

A node's identity is written once, here: its ROS 2 node name, its ``hil node`` name,
the adapter module that runs it (an import path), its certificate role, the option
its peers are given its GID key by, its heartbeat and stall limit, its launch-file
options, what it publishes, whose messages it takes, what it subscribes (in secure
mode all its role receives) and what it must subscribe before a lockstep run. The
launcher (``hil up``, node ``hil_up``) and the recorder (``hil record``, node
``hil_record``) are entries too, for the certificates and the keys they need; ``hil
up`` starts only the entries with an adapter.

The tables other modules kept of their own are views of the catalog
(`hil.derived.derived`): ``hil node``'s names, the peer-key options, the launch
bounds, the heartbeats and stall limits, the lockstep subscribers, the certificate
roles and the topics each role may put on and receive. A new node is its adapter
plus one `register_node` call (or one entry in `_BUILTIN`), as Gymnasium registers
an environment with an ``EnvSpec`` (gymnasium/envs/registration.py).

Orders: the catalog keeps the order of registration (``hil node``'s list, the
peer-key options, the roles); ``hil up`` starts the nodes that wait for their
consumers first (the bridge owns the world's clock), then the rest in catalog order
(`launched_nodes`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from hil import topics
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.derived import derived
from hil.tomltable import BadValueError, Bound

__all__ = [
    "NODES",
    "NODE_SPECS",
    "PEER_KEY_OPTIONS",
    "Congestion",
    "LaunchOption",
    "NodeSpec",
    "congestion",
    "congestion_table",
    "consumers_of",
    "heartbeats",
    "launch_names",
    "launched_nodes",
    "lockstep_subscribers",
    "node_adapters",
    "node_spec",
    "peer_key_options",
    "register_node",
    "roles",
    "spec_by_cli_name",
    "stall_limits",
    "topic_owners",
    "topic_readers",
    "unregister_node",
]

#: What a publisher does when a subscriber's link is full (`congestion`): ``block``
#: waits (no loss; a slow subscriber slows it for everyone), ``drop`` loses the sample
#: on that link only (sensor data; the subscriber counts a gap, `hil.bus.lost`).
Congestion = Literal["block", "drop"]


@dataclass(frozen=True)
class LaunchOption:
    """One key of a node's launch-file table and the command-line option it becomes.

    Attributes:
        key: The TOML key under ``[nodes.NAME]``.
        option: The node's command-line option.
        kind: ``int``, ``float`` or ``str``: how the value is written on the command line.
        bound: Its range (None: any string).
        rule: A check that replaces the bound's (it applies the bound itself).
        default: Given to the node when the launch sets none (None: the node's own).
    """

    key: str
    option: str
    kind: type
    bound: Bound | None = None
    rule: Callable[[Any], Any] | None = None
    default: object = None

    def argv(self, value: object) -> tuple[str, str]:
        """The option and the value as the node's command line takes them."""
        if self.kind is str:
            shown = str(value)
        elif self.kind is int:
            shown = str(int(value))  # type: ignore[call-overload]
        else:
            shown = repr(value)
        return self.option, shown


@dataclass(frozen=True)
class NodeSpec:
    """One node of the catalog.

    Attributes:
        name: Its ROS 2 node name (its liveliness token, reports and launch table).
        role: Its certificate role in secure mode (the common name access control
            keys on).
        cli_name: Its ``hil node`` name (None: not a node ``hil up`` starts).
        adapter: The import path of the module that runs it (``cli(argv, prog)``);
            None for the launcher and the recorder.
        peer_key_option: The option its peers are given its GID key by (None: none).
        peer_key_gives: What its peers take only from its publishers (for ``--help``).
        heartbeat: The topic it publishes steadily while it works (live runs).
        heartbeat_type: That topic's type, when `hil.topics.TOPIC_TYPES` lacks it.
        stall_s: The longest silence of its heartbeat that is not a stall.
        options: Its launch-file keys, in the order ``hil up`` passes them.
        publishes: The topics it may put on (its role's, in secure mode).
        trusts: The nodes whose messages it takes, whose keys ``hil up`` gives it.
        subscribes: The topics it subscribes in any run (its `reads` with
            ``lockstep_subscribes``): in secure mode its role receives only these.
        reads_all: Its role receives every topic (the recorder; the launcher, which
            records and serves Foxglove in its own session).
        lockstep_subscribes: The topics it must subscribe before a lockstep run
            starts; a node that subscribes the clock takes part in lockstep.
        waits_for_consumers: It starts its clock only once the nodes that take its
            messages are visible (``--wait-for``); ``hil up`` starts it first.
        on_request: The ``hil up`` option that starts it (None: every run starts it).
        sensor_topics: The topics of its `publishes` that are sensor data: in a live
            run their publishers drop a sample a congested subscriber's link cannot
            take (`congestion`), so a slow recorder never holds the stream back.
    """

    name: str
    role: str
    cli_name: str | None = None
    adapter: str | None = None
    peer_key_option: str | None = None
    peer_key_gives: str = ""
    heartbeat: str | None = None
    heartbeat_type: str | None = None
    stall_s: float = 0.5
    options: tuple[LaunchOption, ...] = ()
    publishes: tuple[str, ...] = ()
    trusts: tuple[str, ...] = ()
    subscribes: tuple[str, ...] = ()
    reads_all: bool = False
    lockstep_subscribes: tuple[str, ...] = ()
    waits_for_consumers: bool = False
    on_request: str | None = None
    sensor_topics: tuple[str, ...] = ()

    @property
    def launched(self) -> bool:
        """Whether ``hil up`` starts it (it has an adapter and a ``hil node`` name)."""
        return self.adapter is not None and self.cli_name is not None and self.on_request is None

    @property
    def in_lockstep(self) -> bool:
        """Whether it follows the lockstep clock (and acks its ticks)."""
        return topics.CLOCK in self.lockstep_subscribes

    @property
    def reads(self) -> tuple[str, ...] | None:
        """The topics it subscribes (None: every topic, `reads_all`)."""
        if self.reads_all:
            return None
        return tuple(dict.fromkeys((*self.subscribes, *self.lockstep_subscribes)))

    @property
    def heartbeat_msg_type(self) -> str:
        """The type of its heartbeat topic."""
        if self.heartbeat is None:
            raise ValueError(f"node {self.name} has no heartbeat")
        return self.heartbeat_type or topics.TOPIC_TYPES[self.heartbeat]

    def option(self, key: str) -> LaunchOption:
        """Its launch option ``key``."""
        for option in self.options:
            if option.key == key:
                return option
        raise KeyError(key)

    def start_command(self, python: str) -> list[str]:
        """The command line that starts it (``hil up``), before the run's options.

        The adapter's import path crosses the command line, so a node registered in
        the launcher's catalog only starts the same way (`hil.nodes.main`).

        Args:
            python: The interpreter.

        Raises:
            ValueError: ``hil up`` does not start it (no adapter or no name).
        """
        if not self.launched:
            raise ValueError(f"node {self.name} has no adapter to start")
        # -P: a hil/ folder in the working directory must not shadow the package.
        return [python, "-P", "-m", "hil.nodes", str(self.adapter), str(self.cli_name)]

    def argv(self, values: Mapping[str, object]) -> list[str]:
        """Its launch options on its command line: ``values`` over the defaults.

        Args:
            values: Launch key -> typed value (a launch file's, the command line's).

        Returns:
            The options in catalog order, each with its value.
        """
        out: list[str] = []
        for option in self.options:
            value = values.get(option.key, option.default)
            if value is not None:
                out += option.argv(value)
        return out


# --- the registry ------------------------------------------------------------------

_REGISTRY: dict[str, NodeSpec] = {}

#: Every node by ROS 2 node name, in catalog order (a read-only view).
NODE_SPECS: Mapping[str, NodeSpec] = derived(lambda: _REGISTRY)


def register_node(spec: NodeSpec) -> NodeSpec:
    """Add a node to the catalog.

    Args:
        spec: The node.

    Returns:
        The spec.

    Raises:
        ValueError: Its name, ``hil node`` name or peer-key option is taken (or bad).
    """
    for other in _REGISTRY.values():
        for what in ("name", "cli_name", "peer_key_option"):
            mine = getattr(spec, what)
            if mine is not None and mine == getattr(other, what):
                raise ValueError(f"node {spec.name}: {what} {mine!r} is {other.name}'s")
    extra = [topic for topic in spec.sensor_topics if topic not in spec.publishes]
    if extra:
        raise ValueError(f"node {spec.name}: sensor topics {extra} are not among its publishes")
    for peer in spec.trusts:
        if peer not in _REGISTRY or _REGISTRY[peer].peer_key_option is None:
            raise ValueError(f"node {spec.name}: trusts {peer!r}, which has no peer-key option")
    _REGISTRY[spec.name] = spec
    return spec


def unregister_node(name: str) -> None:
    """Remove a node from the catalog (a test's throwaway node)."""
    del _REGISTRY[name]


def node_spec(name: str) -> NodeSpec:
    """The node named ``name`` (ROS 2 node name); KeyError when there is none."""
    return _REGISTRY[name]


def spec_by_cli_name(cli_name: str) -> NodeSpec:
    """The node whose ``hil node`` name is ``cli_name``; KeyError when there is none."""
    for spec in _REGISTRY.values():
        if spec.cli_name == cli_name:
            return spec
    raise KeyError(cli_name)


# --- the derived tables ------------------------------------------------------------


def launched_nodes() -> tuple[NodeSpec, ...]:
    """The nodes ``hil up`` starts, in start order (those that wait for others first)."""
    nodes = [spec for spec in _REGISTRY.values() if spec.launched]
    return tuple(sorted(nodes, key=lambda spec: not spec.waits_for_consumers))


def node_adapters() -> dict[str, str]:
    """``hil node`` name -> adapter import path, in catalog order."""
    return {
        spec.cli_name: spec.adapter
        for spec in _REGISTRY.values()
        if spec.cli_name is not None and spec.adapter is not None
    }


def launch_names() -> dict[str, str]:
    """ROS 2 node name -> ``hil node`` name of the nodes ``hil up`` starts, in start order."""
    return {spec.name: str(spec.cli_name) for spec in launched_nodes()}


def peer_key_options() -> dict[str, tuple[str, str]]:
    """Node -> (the option its key is given by, what its peers take from it)."""
    return {
        spec.name: (spec.peer_key_option, spec.peer_key_gives)
        for spec in _REGISTRY.values()
        if spec.peer_key_option is not None
    }


def heartbeats() -> dict[str, str]:
    """Started node -> its heartbeat topic, in start order."""
    return {spec.name: spec.heartbeat for spec in launched_nodes() if spec.heartbeat is not None}


def stall_limits() -> dict[str, float]:
    """Started node -> its default stall limit (s), in start order."""
    return {spec.name: spec.stall_s for spec in launched_nodes()}


def consumers_of(name: str) -> tuple[str, ...]:
    """The started nodes that take messages from ``name``, in start order."""
    return tuple(spec.name for spec in launched_nodes() if name in spec.trusts)


def roles() -> tuple[str, ...]:
    """The certificate roles, in catalog order."""
    return tuple(dict.fromkeys(spec.role for spec in _REGISTRY.values()))


def topic_owners() -> dict[str, tuple[str, ...]]:
    """Role -> the topics it may put on, in secure mode."""
    owners: dict[str, tuple[str, ...]] = {}
    for spec in _REGISTRY.values():
        owners[spec.role] = tuple(dict.fromkeys((*owners.get(spec.role, ()), *spec.publishes)))
    return owners


def topic_readers() -> dict[str, tuple[str, ...] | None]:
    """Role -> the topics it may receive in secure mode (None: every topic)."""
    readers: dict[str, tuple[str, ...] | None] = {}
    for spec in _REGISTRY.values():
        mine, before = spec.reads, readers.get(spec.role, ())
        if mine is None or before is None:
            readers[spec.role] = None
        else:
            readers[spec.role] = tuple(dict.fromkeys((*before, *mine)))
    return readers


def lockstep_subscribers() -> dict[str, frozenset[str]]:
    """Topic -> the nodes that must subscribe it before a lockstep run starts."""
    subscribers: dict[str, set[str]] = {}
    for spec in _REGISTRY.values():
        for topic in spec.lockstep_subscribes:
            subscribers.setdefault(topic, set()).add(spec.name)
    return {topic: frozenset(nodes) for topic, nodes in subscribers.items()}


def congestion(name: str, topic: str, *, lockstep: bool) -> Congestion:
    """What node ``name``'s publisher on ``topic`` does on a congested link.

    A live run's sensor data (`NodeSpec.sensor_topics`) drops: a subscriber that falls
    behind (a recorder) loses frames, counted, and the camera goes on for the others,
    as a real camera's live feed does. All else blocks (commands, states, touchdown,
    heartbeats, acks), and so does everything in lockstep: each tick waits for its
    frame anyway, and a dropped frame would change the run (its digest is hil land's).
    A node not in the catalog blocks.
    """
    spec = _REGISTRY.get(name)
    if lockstep or spec is None or topic not in spec.sensor_topics:
        return "block"
    return "drop"


def congestion_table() -> list[tuple[str, str, Congestion, Congestion]]:
    """(node, topic, live, lockstep) for every topic a node publishes, in catalog order."""
    return [
        (s.name, t, congestion(s.name, t, lockstep=False), congestion(s.name, t, lockstep=True))
        for s in _REGISTRY.values()
        for t in s.publishes
    ]


# --- the built-in nodes ------------------------------------------------------------

_RESEND_BOUND = Bound(0.0, 25.0, "Hz", "0 off, else DJI's 5-25 Hz")


def _resend_hz(value: Any) -> float:
    # The bridge's rule: 0 turns the resend off, otherwise DJI's 5-25 Hz.
    hz: float = _RESEND_BOUND.check(value)
    if hz != 0 and hz < 5:
        raise BadValueError("0 (off) or a number in [5, 25] Hz")
    return hz


_BRIDGE_OPTIONS = (
    LaunchOption(
        "state_hz",
        "--state-hz",
        int,
        Bound(1, 1000, "Hz", "the bridge's --state-hz", integer=True),
    ),
    LaunchOption(
        "command_timeout_s", "--command-timeout", float, Bound(0.0, 60.0, "s", "DJI's is 0.5 s")
    ),
    LaunchOption("resend_hz", "--resend-hz", float, _RESEND_BOUND, rule=_resend_hz),
)
_CAMERA_OPTIONS = (
    LaunchOption(
        "jpeg_quality", "--jpeg-quality", int, Bound(0, 100, "", "0: raw frames", integer=True)
    ),
    LaunchOption("source", "--source", str),
    # From a thousandth: 1e-300 x real time overflowed the camera's sleep.
    LaunchOption("rate", "--rate", float, Bound(0.001, 100.0, "x real time", "")),
)
_RUNNER_OPTIONS = (
    LaunchOption("fps", "--fps", int, Bound(1, 1000, "Hz", "the runner's --fps", integer=True)),
    LaunchOption("policy", "--policy", str, default=DEFAULT_POLICY),
    LaunchOption("geometry", "--geometry", str, default=DEFAULT_GEOMETRY),
    LaunchOption("detector", "--detector", str, default=DEFAULT_DETECTOR),
    LaunchOption("device", "--device", str),
)

# Heartbeats: the bridge's 30 Hz state, the camera's 30 Hz camera info (beside each
# image, and small), the runner's 8 Hz flight command (also while it hovers without
# frames). Stall limits 0.5 s: the bridge's command timeout (a runner silent that long
# makes the aircraft hover), 15 camera frames, 15 states; 4 decision periods of the
# 125 ms budget.
_BUILTIN = (
    NodeSpec(
        name="virtual_camera",
        role="camera",
        cli_name="virtual-camera",
        adapter="hil_adapters.virtual_camera",
        peer_key_option="--camera-key",
        peer_key_gives="camera frames",
        heartbeat=topics.CAMERA_INFO,
        options=_CAMERA_OPTIONS,
        publishes=(
            topics.CAMERA_IMAGE,
            topics.CAMERA_IMAGE_RAW,
            topics.CAMERA_INFO,
            topics.CLOCK_ACK,
        ),
        sensor_topics=(topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW, topics.CAMERA_INFO),
        trusts=("dji_bridge", "hil_up"),
        subscribes=(topics.UAV_STATE, topics.CLOCK, topics.CLOCK_ACK),
        lockstep_subscribes=(topics.CLOCK, topics.UAV_STATE),
    ),
    NodeSpec(
        name="jetson_runner",
        role="runner",
        cli_name="jetson-runner",
        adapter="hil_adapters.jetson_runner",
        peer_key_option="--runner-key",
        peer_key_gives="flight and gimbal commands",
        heartbeat=topics.FLIGHT_CONTROL,
        options=_RUNNER_OPTIONS,
        publishes=(
            topics.FLIGHT_CONTROL,
            topics.GIMBAL_ROTATION,
            topics.DETECTION,
            topics.TARGET_ESTIMATE,
            topics.STAGE_TIMING,
            topics.IMAGE_ANNOTATIONS,
            topics.CLOCK_ACK,
        ),
        trusts=("virtual_camera", "dji_bridge", "hil_up"),
        subscribes=(
            topics.CAMERA_IMAGE,
            topics.CAMERA_IMAGE_RAW,
            topics.UAV_STATE,
            topics.CLOCK,
            topics.CLOCK_ACK,
        ),
        lockstep_subscribes=(
            topics.CLOCK,
            topics.CLOCK_ACK,
            topics.UAV_STATE,
            topics.CAMERA_IMAGE,
            topics.CAMERA_IMAGE_RAW,
        ),
    ),
    NodeSpec(
        name="dji_bridge",
        role="bridge",
        cli_name="dji-bridge",
        adapter="hil_adapters.dji_bridge",
        peer_key_option="--bridge-key",
        peer_key_gives="UAV state and lockstep acks",
        heartbeat=topics.UAV_STATE,
        options=_BRIDGE_OPTIONS,
        publishes=(topics.UAV_STATE, topics.TOUCHDOWN, topics.CLOCK_ACK),
        trusts=("jetson_runner", "hil_up"),
        subscribes=(
            topics.FLIGHT_CONTROL,
            topics.GIMBAL_ROTATION,
            topics.CLOCK,
            topics.CLOCK_ACK,
        ),
        lockstep_subscribes=(topics.CLOCK, topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION),
        waits_for_consumers=True,
    ),
    # The dji_sdk wrapper on a ROS 1 master (hil up --ros1): it speaks as the runner.
    NodeSpec(
        name="ros1_bridge",
        role="runner",
        cli_name="ros1-bridge",
        adapter="hil_adapters.ros1_bridge",
        publishes=(topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION),
        subscribes=(topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW, topics.UAV_STATE),
        on_request="--ros1",
    ),
    # `hil record` (no key: nobody takes anything from it only); it records every topic.
    NodeSpec(name="hil_record", role="recorder", reads_all=True),
    # The launcher: the lockstep clock; it takes the acks and the touchdown report,
    # watches the heartbeats, and records (--record) and serves (--foxglove) everything.
    NodeSpec(
        name="hil_up",
        role="launcher",
        reads_all=True,
        peer_key_option="--clock-key",
        peer_key_gives="lockstep clock ticks",
        publishes=(topics.CLOCK, topics.LAUNCHER_BEAT),  # its own heartbeat: hil.up.hearing
        lockstep_subscribes=(topics.CLOCK_ACK, topics.TOUCHDOWN),
    ),
)


def _register_builtins() -> None:
    # Every spec first, then the checks of whom each trusts (the catalog is circular).
    _REGISTRY.update({spec.name: spec for spec in _BUILTIN})


_register_builtins()

#: ``hil node`` name -> adapter import path (`node_adapters`).
NODES: Mapping[str, str] = derived(node_adapters)
#: The peers whose GID keys a node can be given (``hil up`` gives each node those of
#: the peers it takes messages from): peer -> (option, what it takes from that peer).
PEER_KEY_OPTIONS: Mapping[str, tuple[str, str]] = derived(peer_key_options)
