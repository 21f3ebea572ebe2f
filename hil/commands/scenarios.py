"""List the built-in scenarios."""

from __future__ import annotations

import argparse

from hil.commands.options import add_json_argument

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil scenarios``'s options."""
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil scenarios``: each built-in's name and description."""
    from hil.jsonout import dumps
    from hil.sim.scenario import builtin_scenarios, load_scenario

    names = builtin_scenarios()
    if args.json:
        items = [{"name": n, "description": load_scenario(n).description} for n in names]
        print(dumps("hil-scenarios", {"scenarios": items}))
    else:
        width = max(len(n) for n in names)
        for name in names:
            print(f"{name:<{width}}  {load_scenario(name).description}")
    return 0
