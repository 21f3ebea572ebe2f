"""Plumbing the three nodes share: options, the Zenoh session, signals, reports.

Every node takes the same Zenoh options (``--listen``, ``--connect``, ``--mode``,
``--domain-id``), the scenario it simulates (``--scenario``, ``--seed``) and a
``--report PATH`` where it writes a JSON summary when it stops. SIGINT and SIGTERM
set a stop event; the node's loop sees it, closes its session and exits 0.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, NoReturn

from hil.bus.certs import check_secure_dir
from hil.bus.config import ZenohConfig, config_file_from_env
from hil.commands.options import add_domain_id_argument, add_zenoh_config_argument
from hil.errors import HilError, UsageError
from hil.node_specs import PEER_KEY_OPTIONS
from hil.signals import exit_with_parent, stop_on_signals
from hil.tomltable import Bound

__all__ = [
    "READY_TIMEOUT",
    "TOUCHDOWN_TOPIC",
    "TOUCHDOWN_TYPE",
    "LockstepLink",
    "NodeConfig",
    "NodeParser",
    "add_common_arguments",
    "check_bound",
    "common_from_args",
    "gid_key",
    "percentiles_ms",
    "run_cli",
    "stop_on_signals",
    "wall_ns",
    "write_report",
]

#: Before the first lockstep tick, how often a node re-checks its subscribers and acks
#: ``ready``: each wait for it delays the first frame (0.5 s cost up to 1 s of start).
READY_HELLO_S = 0.1
#: ``--ready-timeout``: how long a node waits for its peers, s (``hil up``'s
#: ``[run] ready_timeout_s`` goes to 600 s; 0: do not wait). 1e300 overflowed a wait.
READY_TIMEOUT = Bound(0.0, 600.0, "s")

#: The bridge's end-of-run report: one ``std_msgs/String`` holding a JSON object.
TOUCHDOWN_TOPIC = "/hil/touchdown"
TOUCHDOWN_TYPE = "std_msgs/msg/String"

_LOG = logging.getLogger("hil_adapters")


class NodeParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one-line `UsageError`s."""

    def error(self, message: str) -> NoReturn:
        """Raise the message as a `UsageError` (printed as one line, exit 2)."""
        raise UsageError(f"{self.prog}: {message}")


@dataclass(frozen=True)
class NodeConfig:
    """What every node is told.

    Attributes:
        zenoh: How to join Zenoh (peer on loopback, multicast off by default).
        scenario: A built-in scenario name or a path to a scenario file.
        seed: Overrides the scenario's seed.
        report: Where to write the JSON summary at exit (None: nowhere).
        gid_key: Key of this node's publisher GIDs (`hil.bus.transport.derived_gid`),
            so that the peers it talks to can tell its messages; None: random GIDs.
        peer_keys: Node name (`PEER_KEY_OPTIONS`) -> that peer's GID key: what this
            node takes from that peer (frames, state, commands, clock ticks, acks) it
            takes only from that peer's publishers. A peer without a key: the first
            publisher heard, learned again after 1 s of silence.
    """

    zenoh: ZenohConfig
    scenario: str = "linear"
    seed: int | None = None
    report: Path | None = None
    gid_key: bytes | None = None
    peer_keys: Mapping[str, bytes] = field(default_factory=dict)

    def peer_gid(self, peer: str, topic: str) -> bytes | None:
        """The GID of ``peer``'s publisher of ``topic``, if its key was given."""
        from hil.bus.transport import derived_gid

        key = self.peer_keys.get(peer)
        return None if key is None else derived_gid(key, topic)


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options every node takes.

    Args:
        parser: The node's parser.
    """
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447; repeatable",
    )
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to; repeatable",
    )
    parser.add_argument(
        "--mode", choices=("peer", "client"), default="peer", help="Zenoh session mode (peer)"
    )
    add_domain_id_argument(parser)
    parser.add_argument("--scenario", default="linear", help="built-in name or path")
    parser.add_argument("--seed", type=int, default=None, help="overrides the scenario's seed")
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="PATH.json",
        help="write the node's JSON report here when it stops",
    )
    parser.add_argument("--log-level", default="WARNING", help="Python logging level (WARNING)")
    add_zenoh_config_argument(parser)
    parser.add_argument(
        "--secure",
        metavar="DIR",
        default=None,
        help="mutual TLS with the certificates of hil certs DIR (tls/ endpoints only)",
    )
    parser.add_argument(
        "--gid-key",
        type=gid_key,
        default=None,
        metavar="HEX",
        help="derive this node's publisher GIDs from this key (hil up gives one)",
    )
    parser.add_argument(
        "--exit-with",
        type=int,
        default=None,
        metavar="PID",
        help="stop when process PID exits (hil up gives its own: no node outlives it)",
    )
    for peer, (option, what) in PEER_KEY_OPTIONS.items():
        parser.add_argument(
            option,
            type=gid_key,
            default=None,
            metavar="HEX",
            dest=f"peer_key_{peer}",
            help=f"{peer}'s --gid-key: take {what} only from its publishers",
        )


def gid_key(text: str) -> bytes:
    """A GID key on the command line: 16-64 bytes as hex.

    Raises:
        argparse.ArgumentTypeError: Not hex, or the wrong length.
    """
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected hex digits, found {text!r}") from None
    if not 16 <= len(key) <= 64:
        raise argparse.ArgumentTypeError(f"expected 16-64 bytes of hex, found {len(key)} bytes")
    return key


def check_bound(option: str, value: float, bound: Bound) -> float:
    """``value`` of ``option`` if ``bound`` holds it, else one `UsageError` line."""
    if not bound.contains(value):
        raise UsageError(f"{option}: expected {bound.expected}, found {value:g}")
    return value


def common_from_args(args: argparse.Namespace, role: str) -> NodeConfig:
    """Build the shared part of a node's config from parsed options.

    Args:
        args: Parsed options (see `add_common_arguments`).
        role: The node's certificate role in secure mode (`hil.bus.certs.ROLES`).

    Returns:
        The config.

    Raises:
        UsageError: The seed is negative.
        EndpointError: An endpoint is malformed.
    """
    logging.basicConfig(level=str(args.log_level).upper(), stream=sys.stderr)
    if args.seed is not None and args.seed < 0:
        raise UsageError(f"--seed: expected a non-negative integer, found {args.seed}")
    zenoh = ZenohConfig.from_options(
        listen=args.listen,
        connect=args.connect,
        mode=args.mode,
        domain_id=args.domain_id,
        file=args.zenoh_config or config_file_from_env(),
        secure=None if args.secure is None else check_secure_dir(args.secure, role),
    )
    return NodeConfig(
        zenoh=zenoh,
        scenario=args.scenario,
        seed=args.seed,
        report=args.report,
        gid_key=args.gid_key,
        peer_keys={
            peer: key
            for peer in PEER_KEY_OPTIONS
            if (key := getattr(args, f"peer_key_{peer}", None)) is not None
        },
    )


def write_report(path: Path | None, report: dict[str, Any]) -> None:
    """Write a node's JSON summary atomically (a reader never sees half a file).

    Args:
        path: Where; nothing is written when None.
        report: The summary.
    """
    if path is None:
        return
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(report, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def wall_ns() -> int:
    """The host's real-time clock in ns (rmw_zenoh's attachment source timestamp)."""
    return time.time_ns()


def percentiles_ms(values_ns: Sequence[int]) -> dict[str, float | None]:
    """Return p50, p99 and max of durations, in ms (None when there are none).

    Args:
        values_ns: Durations in ns.

    Returns:
        ``{"p50_ms", "p99_ms", "max_ms", "count"}``.
    """
    if not values_ns:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None, "count": 0}
    ordered = sorted(values_ns)

    def at(q: float) -> float:
        index = min(len(ordered) - 1, max(0, round(q * (len(ordered) - 1))))
        return ordered[index] / 1e6

    return {
        "p50_ms": at(0.5),
        "p99_ms": at(0.99),
        "max_ms": ordered[-1] / 1e6,
        "count": len(ordered),
    }


def node_description(module: ModuleType) -> str:
    """A node's ``--help`` description: the first line of its module's docstring."""
    return (module.__doc__ or "").strip().splitlines()[0] if module.__doc__ else ""


def run_cli(
    prog: str,
    add_arguments: Callable[[argparse.ArgumentParser], None],
    config_from_args: Callable[[argparse.Namespace], Any],
    main: Callable[[Any], int],
    argv: Sequence[str] | None = None,
) -> int:
    """Parse a node's options and run it; bad input is one ``error:`` line, exit 2.

    Args:
        prog: The program name shown in usage and errors.
        add_arguments: Adds the node's options.
        config_from_args: Builds its config.
        main: Runs it.
        argv: Options (default ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    parser = NodeParser(prog=prog, description=node_description(sys.modules[main.__module__]))
    add_arguments(parser)
    try:
        args = parser.parse_args(argv)
        config = config_from_args(args)
        if getattr(args, "exit_with", None) is not None:
            exit_with_parent(args.exit_with)
        return main(config)
    except HilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


class LockstepLink:
    """A node's side of the lockstep clock (`hil.bus.clock`): ticks in, acks out.

    Subscribes ``/clock`` and ``/hil/clock_ack`` and publishes acks. `poll_ready`,
    called from the node's loop, acks ``ready`` every 0.1 s until the first tick once
    every subscription its samples must reach is visible. `cond` is notified on every
    tick and ack (and by the node, for its own inputs), so one wait covers them all.

    Ticks are taken only from the launcher's clock publisher and acks naming a peer
    only from that peer's ack publisher, where ``config`` holds their keys (else the
    first clock publisher heard); the rest is counted in ``ticks_ignored`` and
    ``acks.forged``.

    Args:
        bus: The node's `hil.bus.ZenohTransport`.
        node: The node's name.
        published: The topics it publishes (their subscribers must be ready).
        config: The node's shared settings (its peers' keys).
    """

    def __init__(
        self, bus: Any, node: str, published: Sequence[str], config: NodeConfig | None = None
    ) -> None:
        from hil.bus.clock import (
            ACK_TOPIC,
            ACK_TYPE,
            CLOCK_TOPIC,
            CLOCK_TYPE,
            AckBoard,
            decode_clock,
        )
        from hil.bus.command_gate import PublisherLock

        trusted = {}
        if config is not None:
            for peer in config.peer_keys:
                gid = config.peer_gid(peer, ACK_TOPIC)
                if gid is not None:
                    trusted[peer] = gid
        clock_gid = None if config is None else config.peer_gid("hil_up", CLOCK_TOPIC)
        self._clock_lock = PublisherLock(clock_gid)
        self.ticks_ignored = 0
        self.cond = threading.Condition()
        self.acks = AckBoard(trusted)
        self.started = False
        self._bus = bus
        self._node = node
        self._published = (*published, ACK_TOPIC)
        self._ticks: deque[int] = deque()
        self._subscribers_ok = False
        self._next_hello = 0.0
        self._decode_clock = decode_clock
        self._ack_pub = bus.publisher(ACK_TOPIC, ACK_TYPE)
        bus.subscribe(CLOCK_TOPIC, CLOCK_TYPE, self._on_clock)
        bus.subscribe(ACK_TOPIC, ACK_TYPE, self._on_ack)

    def _on_clock(self, sample: Any) -> None:
        att = sample.attachment
        now = time.monotonic_ns()
        with self.cond:
            if att is None or not self._clock_lock.believes(att.gid, now):
                self.ticks_ignored += 1  # not the launcher: no tick may move us
                return
            self._clock_lock.admit(att.gid, now)
        t_ns = self._decode_clock(sample.data)
        with self.cond:
            self._ticks.append(t_ns)
            self.started = True
            self.cond.notify_all()

    def _on_ack(self, sample: Any) -> None:
        att = sample.attachment
        self.acks.on_sample(sample.data, None if att is None else att.gid)
        self.notify()

    def ignored(self) -> dict[str, int]:
        """For the node's report: clock ticks and acks not taken (wrong publisher)."""
        return {"ticks_ignored": self.ticks_ignored, "acks_forged": self.acks.forged}

    def notify(self) -> None:
        """Wake whoever waits on `cond`."""
        with self.cond:
            self.cond.notify_all()

    def ack(
        self,
        kind: str,
        tick: int = -1,
        frame: int = -1,
        outputs: int = 0,
        report: dict[str, Any] | None = None,
        act_ns: int = -1,
    ) -> None:
        """Publish an ack (`hil.bus.clock.Ack`)."""
        from hil.bus.clock import Ack, encode_ack

        ack = Ack(self._node, kind, tick, frame, outputs, dict(report or {}), act_ns)
        self._ack_pub.publish(encode_ack(ack), wall_ns())

    def poll_ready(self) -> None:
        """Until the first tick: ack ``ready`` every `READY_HELLO_S` once subscribers are there."""
        from hil.bus.clock import missing_subscribers

        if self.started or time.monotonic() < self._next_hello:
            return
        self._next_hello = time.monotonic() + READY_HELLO_S
        if not self._subscribers_ok:
            missing = missing_subscribers(self._bus, self._published, 0.2)
            if missing:
                _LOG.info("%s: waiting for subscribers %s", self._node, missing)
                return
            self._subscribers_ok = True
        self.ack("ready")

    def next_tick(self, timeout_s: float) -> int | None:
        """The next tick's stream time, waiting up to ``timeout_s`` (None: none yet)."""
        with self.cond:
            if not self._ticks:
                self.cond.wait(timeout_s)
            return self._ticks.popleft() if self._ticks else None

    def wait(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait on `cond` until ``predicate()`` holds or ``timeout_s`` passes."""
        with self.cond:
            return self.cond.wait_for(predicate, timeout_s)
