"""Log maintenance."""

from __future__ import annotations

import argparse

from hil.commands.options import add_json_argument

__all__ = ["add_arguments", "run"]

_RECOVER_HELP = (
    "salvage a truncated or damaged MCAP "
    "(exit 0 nothing lost, 3 some lost or the file was cut, 1 nothing readable)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil log``'s subcommands: ``recover``."""
    sub = parser.add_subparsers(dest="log_command", required=True, parser_class=type(parser))
    rec = sub.add_parser(
        "recover",
        help=_RECOVER_HELP,
        description=_RECOVER_HELP[0].upper() + _RECOVER_HELP[1:] + ".",
    )
    rec.add_argument("input", metavar="IN", help="the damaged MCAP file")
    rec.add_argument("output", metavar="OUT", help="the MCAP file to write")
    rec.add_argument("--force", action="store_true", help="replace an existing output")
    add_json_argument(rec)


def run(args: argparse.Namespace) -> int:
    """Run ``hil log recover`` (`hil.log.recovery.recover`).

    Returns:
        0 nothing lost, 3 some messages lost or the file was cut, 1 nothing readable.
    """
    from hil.jsonout import dumps
    from hil.log.recovery import recover

    report = recover(args.input, args.output, overwrite=args.force)
    if args.json:
        print(dumps("hil-recover", report.to_json()))
    else:
        print(report.describe(args.output))
    return report.exit_code
