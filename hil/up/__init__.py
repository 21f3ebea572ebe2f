"""``hil up``: the three adapters as separate OS processes joined over Zenoh.

`hil.up.launch` holds the launch file (`Launch`, `load_launch`);
`hil.up.supervisor` the child processes (started nodes, watched and stopped);
`hil.up.lockstep` the driver of the lockstep clock; `hil.up.follow` the progress bar
and the live view; `hil.up.run` `run_up`, one landing with the nodes live or in
lockstep (spawn, supervise, collect). The ``hil up`` command is `hil.commands.up`;
the nodes it starts are the catalog's (`hil.node_specs`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hil.lazy import lazy_attribute

if TYPE_CHECKING:
    from hil.up.errors import LaunchError, UpError
    from hil.up.launch import NODE_NAMES, Launch, NodeLaunch, load_launch, parse_launch
    from hil.up.run import run_up, transport_lost

#: Where each name lives, imported on first use: a node that needs only
#: `hil.up.supervisor`'s stall watch (the bridge) does not load the launcher.
_HOMES = {
    "LaunchError": "errors",
    "UpError": "errors",
    "NODE_NAMES": "launch",
    "Launch": "launch",
    "NodeLaunch": "launch",
    "load_launch": "launch",
    "parse_launch": "launch",
    "run_up": "run",
    "transport_lost": "run",
}


def __getattr__(name: str) -> Any:
    """A name of `__all__`, from its module (imported now, once)."""
    return lazy_attribute(__name__, _HOMES, name)


__all__ = [
    "NODE_NAMES",
    "Launch",
    "LaunchError",
    "NodeLaunch",
    "UpError",
    "load_launch",
    "parse_launch",
    "run_up",
    "transport_lost",
]
