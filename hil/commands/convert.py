"""Convert a log between MCAP, ROS 1 and ROS 2 bags."""

from __future__ import annotations

import argparse
import sys

from hil.commands.options import (
    add_compression_argument,
    add_json_argument,
    add_quiet_argument,
    add_ros_distro_argument,
)
from hil.log.formats import DEFAULT_STORAGE, LOG_FORMATS, STORAGES

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil convert``'s options."""
    parser.add_argument("input", metavar="IN", help="the log to read")
    files = ", ".join(f"*{suffix}" for fmt in LOG_FORMATS for suffix in fmt.suffixes)
    parser.add_argument(
        "output", metavar="OUT", help=f"{files}, or any other path for a ROS 2 bag folder"
    )
    parser.add_argument(
        "--storage",
        choices=STORAGES,
        default=DEFAULT_STORAGE,
        help=f"storage of a ROS 2 bag output (default {DEFAULT_STORAGE})",
    )
    add_compression_argument(parser)
    add_ros_distro_argument(parser)
    parser.add_argument("--force", action="store_true", help="replace an existing output")
    parser.add_argument("--strict", action="store_true", help="fail at the first problem")
    add_json_argument(parser)
    add_quiet_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil convert`` (`hil.log.conversion.convert`): notes and warnings on stderr."""
    from hil.jsonout import dumps
    from hil.log.conversion import convert
    from hil.progress import progress

    with progress("convert", total=None, unit="messages", quiet=args.quiet) as bar:
        report = convert(
            args.input,
            args.output,
            overwrite=args.force,
            storage=args.storage,
            ros_distro=args.ros_distro,
            strict=args.strict,
            on_progress=bar.update,
            compression=args.compression,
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
    return 0
