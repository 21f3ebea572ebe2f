"""The log subcommands: ``hil info``, ``hil convert`` and ``hil log recover``.

Light to import: the log layer is imported inside the command functions.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING, Any

from hil.jsonout import dumps
from hil.log.formats import DEFAULT_STORAGE, LOG_FORMATS, STORAGES

if TYPE_CHECKING:
    from hil.log.info import LogInfo

__all__ = ["add_commands"]

EXIT_OK = 0

_TRUNCATED = "  (TRUNCATED: showing what is readable)"


def add_commands(sub: Any) -> None:
    """Add ``info``, ``convert`` and ``log recover`` to the ``hil`` parser.

    Args:
        sub: The ``add_subparsers`` object of the ``hil`` parser.
    """
    info = sub.add_parser("info", help="summarise a log (MCAP, ROS 1 bag, ROS 2 bag)")
    info.add_argument("log", metavar="LOG", help="an .mcap file, a .bag file or a bag folder")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--strict", action="store_true", help="fail at the first problem")
    info.set_defaults(func=_cmd_info)

    conv = sub.add_parser("convert", help="convert a log between MCAP, ROS 1 and ROS 2 bags")
    conv.add_argument("input", metavar="IN", help="the log to read")
    files = ", ".join(f"*{suffix}" for fmt in LOG_FORMATS for suffix in fmt.suffixes)
    conv.add_argument(
        "output", metavar="OUT", help=f"{files}, or any other path for a ROS 2 bag folder"
    )
    conv.add_argument(
        "--storage",
        choices=STORAGES,
        default=DEFAULT_STORAGE,
        help=f"storage of a ROS 2 bag output (default {DEFAULT_STORAGE})",
    )
    conv.add_argument("--force", action="store_true", help="replace an existing output")
    conv.add_argument("--strict", action="store_true", help="fail at the first problem")
    conv.add_argument("--json", action="store_true", help="print one JSON object")
    conv.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    conv.set_defaults(func=_cmd_convert)

    log = sub.add_parser("log", help="log maintenance")
    log_sub = log.add_subparsers(dest="log_command", required=True, parser_class=type(log))
    rec = log_sub.add_parser(
        "recover",
        help="salvage a truncated or damaged MCAP "
        "(exit 0 nothing lost, 3 some lost or the file was cut, 1 nothing readable)",
    )
    rec.add_argument("input", metavar="IN", help="the damaged MCAP file")
    rec.add_argument("output", metavar="OUT", help="the MCAP file to write")
    rec.add_argument("--force", action="store_true", help="replace an existing output")
    rec.add_argument("--json", action="store_true", help="print one JSON object")
    rec.set_defaults(func=_cmd_recover)


def _cmd_info(args: argparse.Namespace) -> int:
    from hil.log.info import log_info

    info = log_info(args.log, strict=args.strict)
    if args.json:
        body = info.to_json()
        body["log_format"] = body.pop("format")  # "format" names the document
        print(dumps("hil-info", body))
    else:
        print(format_info(info))
    return EXIT_OK


def _rate(value: float) -> str:
    return f"{value:.2f} Hz"


def format_info(info: LogInfo) -> str:
    """Format a `LogInfo` for people: a few header lines, then one line per topic.

    Args:
        info: The summary.

    Returns:
        The text.
    """
    lines = [
        f"log        {info.path}",
        f"format     {info.format}{_TRUNCATED if info.truncated else ''}",
        f"span       {info.start_ns / 1e9:.3f} s to {info.end_ns / 1e9:.3f} s "
        f"({info.duration_s:.3f} s), {info.message_count} messages",
        f"problems   {info.problem_count}",
    ]
    lines.extend(f"  ! {p.describe()}" for p in info.problems[:20])
    if info.problem_count > 20:
        lines.append(f"  ! ... and {info.problem_count - 20} more (see --json)")
    width = max((len(t.topic) for t in info.topics), default=5)
    type_width = max((len(t.type) for t in info.topics), default=4)
    for t in info.topics:
        lost = "?" if t.lost is None else str(t.lost)
        lines.append(
            f"{t.topic:<{width}}  {t.type:<{type_width}}  {t.count:>7} msgs  "
            f"{_rate(t.rate_hz):>10}  gap {t.largest_gap_s:.3f} s  "
            f"out-of-order {t.out_of_order}  duplicates {t.duplicate_stamps}  lost {lost}"
        )
    return "\n".join(lines)


def _cmd_convert(args: argparse.Namespace) -> int:
    from hil.log.conversion import convert
    from hil.progress import progress

    with progress("convert", total=None, unit="messages", quiet=args.quiet) as bar:
        report = convert(
            args.input,
            args.output,
            overwrite=args.force,
            storage=args.storage,
            strict=args.strict,
            on_progress=bar.update,
        )
    if args.json:
        print(dumps("hil-convert", report.to_json()))
    else:
        print(
            f"converted {report.messages} messages on {report.topics} topics "
            f"from {report.in_format} to {report.out_format}: {args.output}"
        )
        for note in report.notes:
            print(f"note: {note}", file=sys.stderr)
        for problem in report.problems:
            print(f"warning: {problem}", file=sys.stderr)
    return EXIT_OK


def _cmd_recover(args: argparse.Namespace) -> int:
    from hil.log.recovery import recover

    report = recover(args.input, args.output, overwrite=args.force)
    if args.json:
        print(dumps("hil-recover", report.to_json()))
    else:
        print(report.describe(args.output))
    return report.exit_code
