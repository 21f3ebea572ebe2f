"""Run one adapter node over Zenoh.

``hil node NAME OPTIONS...``: the node of the catalog (`hil.node_specs`) whose
``hil node`` name is NAME, its options handed to its adapter as they are.
"""

from __future__ import annotations

import argparse

from hil.node_specs import node_adapters

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil node``'s arguments: the node's name, then its own options."""
    names = node_adapters()
    parser.description = (
        "Run one adapter: " + ", ".join(names) + ". Options after NAME go to it "
        "(hil node NAME --help lists them)."
    )
    parser.add_argument("name", choices=sorted(names), help="the node")
    parser.add_argument("options", nargs=argparse.REMAINDER, help="the node's options")


def run(args: argparse.Namespace) -> int:
    """Run ``hil node``: the adapter's own command line, with ``hil node NAME`` as its name."""
    from hil.nodes import run_adapter

    return run_adapter(node_adapters()[args.name], args.name, args.options)
