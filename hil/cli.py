"""The ``hil`` command: the top parser, its subcommands in order, and the exit codes.

Each subcommand is a module ``hil.commands.<verb>`` (`hil.commands`): its docstring
gives the help and the description, ``add_arguments`` its options, ``run`` the work.
Exit codes (docs/architecture.md §10): 0 success, 1 a failed verdict (the landing
missed the target), 2 bad input or usage. Bad input prints one line,
``error: <message>``, and no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from hil import __version__
from hil.errors import HilError, UsageError

__all__ = ["COMMANDS", "main"]

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

#: The subcommands, in the order ``hil --help`` lists them: each is the module
#: ``hil.commands.<verb>``, a dash in the verb an underscore in the module's name.
COMMANDS: tuple[str, ...] = (
    "land",
    "replay",
    "budget",
    "scenarios",
    "info",
    "convert",
    "log",
    "suite",
    "regress",
    "envelope",
    "node",
    "up",
    "record",
    "verdict",
    "certs",
    "train",
    "compress",
    "train-detector",
    "export-onnx",
    "resim",
    "plugins",
)

#: ``hil --help``'s text: plain words, as a terminal shows them (no reST markup).
_DESCRIPTION = (
    "hil: a hardware-in-the-loop test harness, with record and replay, for a camera-only "
    "UAV landing controller."
)
_EPILOG = (
    "Exit codes: 0 success, 1 a failed verdict, 2 bad input or usage (one line, no "
    "traceback); hil log recover also exits 3 when some data was lost. "
    "HIL COMMAND --help describes each command."
)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one-line `UsageError`s."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def command_texts(doc: str | None) -> tuple[str, str]:
    """A command module's help and description, from its docstring.

    The first line is the help ``hil --help`` lists (its first letter in lower case,
    its full stop dropped); the paragraphs after it are the description
    ``hil VERB --help`` prints, and without any the first line is.

    Args:
        doc: The module's docstring.

    Returns:
        ``(help, description)``.
    """
    summary, _, rest = (doc or "").strip().partition("\n")
    help_text = summary.removesuffix(".")
    if help_text[1:2].islower():  # a word, not an acronym
        help_text = help_text[0].lower() + help_text[1:]
    return help_text, " ".join(rest.split()) or summary


def _add_command(sub: argparse._SubParsersAction[_Parser], verb: str) -> None:
    module = importlib.import_module("hil.commands." + verb.replace("-", "_"))
    help_text, description = command_texts(module.__doc__)
    parser = sub.add_parser(verb, help=help_text, description=description)
    module.add_arguments(parser)
    parser.set_defaults(func=module.run)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hil", description=_DESCRIPTION, epilog=_EPILOG)
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for verb in COMMANDS:
        _add_command(sub, verb)
    return parser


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
        print(f"error: {exc.command_line()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        # Reported, not wrapped: the OS's own words name the file and the reason.
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    return code


if __name__ == "__main__":
    sys.exit(main())
