"""``hil node NAME`` and ``hil up``: the adapters as processes joined over Zenoh.

The adapters live in the repository's ``adapters/`` folder, packaged as
``hil_adapters`` (a PyPI distribution named ``adapters`` exists, so ours is never a
top-level ``adapters`` module). `load_adapter` imports ``hil_adapters.<module>``
and, where that package is not installed (a checkout whose packaging does not list
it yet), loads it from ``adapters/`` beside the ``hil`` package by path.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from hil.argtypes import in_bound
from hil.errors import UsageError
from hil.live import add_foxglove_arguments
from hil.tomltable import SEED

__all__ = ["NODES", "PEER_KEY_OPTIONS", "adapters_dir", "add_commands", "load_adapter"]

#: ``hil node`` names and the adapter module that runs each.
NODES: dict[str, str] = {
    "virtual-camera": "virtual_camera",
    "jetson-runner": "jetson_runner",
    "dji-bridge": "dji_bridge",
}

#: The peers whose GID keys a node can be given (``hil up`` gives each node those of
#: the peers it takes messages from): peer -> (option, what it takes from that peer).
PEER_KEY_OPTIONS: dict[str, tuple[str, str]] = {
    "virtual_camera": ("--camera-key", "camera frames"),
    "jetson_runner": ("--runner-key", "flight and gimbal commands"),
    "dji_bridge": ("--bridge-key", "UAV state and lockstep acks"),
    "hil_up": ("--clock-key", "lockstep clock ticks"),
}

_PACKAGE = "hil_adapters"


def adapters_dir() -> Path:
    """The ``adapters/`` folder of the checkout that holds this ``hil`` package."""
    return Path(__file__).resolve().parent.parent / "adapters"


def load_adapter(module: str) -> ModuleType:
    """Import adapter ``module`` (e.g. ``dji_bridge``) as ``hil_adapters.<module>``.

    Args:
        module: The module's name in ``adapters/``.

    Returns:
        The module.

    Raises:
        UsageError: Neither an installed ``hil_adapters`` nor ``adapters/`` has it.
    """
    if _PACKAGE not in sys.modules:
        try:
            importlib.import_module(_PACKAGE)
        except ModuleNotFoundError:
            init = adapters_dir() / "__init__.py"
            spec = importlib.util.spec_from_file_location(
                _PACKAGE, init, submodule_search_locations=[str(init.parent)]
            )
            if spec is None or spec.loader is None or not init.is_file():
                raise UsageError(
                    f"adapter {module!r}: no installed {_PACKAGE} and no {init}"
                ) from None
            package = importlib.util.module_from_spec(spec)
            sys.modules[_PACKAGE] = package
            spec.loader.exec_module(package)
    try:
        return importlib.import_module(f"{_PACKAGE}.{module}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{_PACKAGE}.{module}":
            raise
        raise UsageError(f"adapter {module!r}: no module {_PACKAGE}.{module}") from None


def _launch_timeout(text: str) -> float:
    """``--timeout``: the launch file's ``[run] timeout_s`` range."""
    from hil.up.launch import LAUNCH_BOUNDS  # at parse time: hil.up is heavy to import

    seconds: float = in_bound(LAUNCH_BOUNDS["[run] timeout_s"])(text)
    return seconds


def add_commands(sub: Any) -> None:
    """Add ``hil node`` and ``hil up`` to the ``hil`` subcommands.

    Args:
        sub: The ``add_subparsers`` object of the ``hil`` parser.
    """
    node = sub.add_parser(
        "node",
        help="run one adapter node over Zenoh",
        description="Run one adapter: " + ", ".join(NODES) + ". Options after NAME go to it "
        "(hil node NAME --help lists them).",
    )
    node.add_argument("name", choices=sorted(NODES), help="the node")
    node.add_argument("options", nargs=argparse.REMAINDER, help="the node's options")
    node.set_defaults(func=_cmd_node)

    up = sub.add_parser("up", help="run the three nodes as processes over Zenoh and land")
    up.add_argument("launch", nargs="?", help="LAUNCH.toml (optional)")
    up.add_argument("--scenario", help="built-in name or path (overrides the launch file)")
    up.add_argument(
        "--seed", type=in_bound(SEED), help="overrides the scenario's and launch file's seed"
    )
    up.add_argument("--timeout", type=_launch_timeout, metavar="S", help="wall-clock limit, s")
    up.add_argument("--json", action="store_true", help="print one JSON object")
    add_foxglove_arguments(up)
    up.add_argument(
        "--quiet",
        action="store_true",
        help="no progress on stderr (drawn only when stderr is a terminal)",
    )
    up.add_argument("--record", metavar="PATH.mcap", help="record every topic of the run")
    up.add_argument(
        "--detector", metavar="SPEC", help="the runner's detector: hsv, cnn or PATH.onnx"
    )
    up.add_argument(
        "--device",
        choices=("auto", "cpu", "cuda"),
        help="where the runner's detector and policy network run (default auto)",
    )
    up.add_argument(
        "--lockstep",
        action="store_true",
        help="advance on the lockstep clock (hil.bus.clock): the digest of hil land",
    )
    add_zenoh_config_argument(up)
    up.add_argument(
        "--secure",
        metavar="DIR",
        help="mutual TLS on every link with the certificates of hil certs DIR",
    )
    up.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="also join this endpoint, e.g. an existing router (tcp/localhost:7447)",
    )
    up.set_defaults(func=_cmd_up)


def add_zenoh_config_argument(parser: argparse.ArgumentParser) -> None:
    """``--zenoh-config FILE``, as `hil.commands.options.add_zenoh_config_argument` adds it.

    A copy, because this layer-7 module cannot import hil.commands; it goes with the
    ``hil up`` parser when that moves to ``hil/commands/up.py`` (the node catalog).
    """
    from hil.bus.config import CONFIG_ENV

    parser.add_argument(
        "--zenoh-config",
        metavar="FILE",
        default=None,
        help=f"a Zenoh configuration file (JSON5; default: ${CONFIG_ENV}); hil's endpoints "
        "and settings apply where it is silent",
    )


def _cmd_node(args: argparse.Namespace) -> int:
    module = load_adapter(NODES[args.name])
    return int(module.cli(list(args.options), prog=f"hil node {args.name}"))


def _cmd_up(args: argparse.Namespace) -> int:
    from hil.up import cmd_up

    return cmd_up(args)
