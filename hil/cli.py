"""The ``hil`` command.

Exit codes (DESIGN §10): 0 success, 1 a failed verdict (the landing missed the
target), 2 bad input or usage. Bad input prints one line, ``error: <message>``, and
no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, NoReturn

from hil import __version__
from hil.errors import HilError, UsageError

if TYPE_CHECKING:
    from hil.land import LandingResult
    from hil.policy.protocol import Policy

__all__ = ["main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

#: Modules that add subcommands (``add_commands(subparsers)``); kept light to import:
#: heavy imports belong inside the command functions.
_COMMAND_MODULES: tuple[str, ...] = ()


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one-line `UsageError`s."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hil", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    land = sub.add_parser("land", help="fly one closed-loop simulated landing")
    land.add_argument("--scenario", required=True, help="built-in name or path to a .toml")
    land.add_argument("--seed", type=_seed, help="overrides the scenario's [run] seed")
    land.add_argument("--policy", default="baseline", help="the controller: baseline")
    land.add_argument("--geometry", choices=("linear", "exact"), default="linear")
    land.add_argument("--json", action="store_true", help="print one JSON object")
    land.set_defaults(func=_cmd_land)

    scen = sub.add_parser("scenarios", help="list the built-in scenarios")
    scen.add_argument("--json", action="store_true", help="print a JSON list")
    scen.set_defaults(func=_cmd_scenarios)

    # Subpackages register their own commands: each module has
    # ``add_commands(sub)`` adding parsers whose ``func(args) -> int`` runs them.
    for name in _COMMAND_MODULES:
        module = importlib.import_module(name)
        module.add_commands(sub)
    return parser


def _seed(text: str) -> int:
    """Parse a seed: a non-negative integer."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer, found {text!r}"
        ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, found {text!r}")
    return value


def _policy(name: str) -> Policy:
    from hil.policy.baseline import BaselinePolicy

    if name == "baseline":
        return BaselinePolicy()
    raise UsageError(f"unknown policy {name!r}, expected one of: baseline")


def _cmd_land(args: argparse.Namespace) -> int:
    from hil.land import run_landing
    from hil.sim.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    policy = _policy(args.policy)
    result = run_landing(scenario, args.seed, policy, geometry=args.geometry)
    if args.json:
        print(json.dumps(result.to_json(), sort_keys=True))
    else:
        print(_land_summary(result))
    return EXIT_OK if result.inside_target else EXIT_FAILED


def _land_summary(r: LandingResult) -> str:
    if not r.landed:
        verdict = f"did not land within {r.time_s:.1f} s (timeout), final phase {r.final_phase}"
    else:
        where = (
            "inside the target"
            if r.inside_target
            else ("on the platform, outside the target" if r.on_platform else "off the platform")
        )
        verdict = f"landed {where}: {100 * r.deviation_m:.1f} cm from the platform centre"
    speed = r.time_s / r.wall_s if r.wall_s > 0 else float("inf")
    lines = [
        f"hil land: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}",
        f"  result   {verdict}",
        f"  time     {r.time_s:.2f} s simulated in {r.wall_s:.2f} s wall ({speed:.0f}x real time)",
        f"  frames   {r.frames_processed} processed at 8 FPS, "
        f"{r.target_lost_frames} with the target lost",
        f"  digest   {r.digest}",
        f"  verdict  {'PASS' if r.inside_target else 'FAIL'}",
    ]
    return "\n".join(lines)


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from hil.sim.scenario import builtin_scenarios, load_scenario

    names = builtin_scenarios()
    if args.json:
        items = [{"name": n, "description": load_scenario(n).description} for n in names]
        print(json.dumps(items))
    else:
        width = max(len(n) for n in names)
        for name in names:
            print(f"{name:<{width}}  {load_scenario(name).description}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``hil`` command.

    Args:
        argv: Arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        code: int = args.func(args)
    except HilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        # Reported, not wrapped: the OS's own words name the file and the reason.
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
