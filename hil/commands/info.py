"""Summarise a log (MCAP, ROS 1 bag, ROS 2 bag)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from hil.commands.options import add_json_argument

if TYPE_CHECKING:
    from hil.log.info import LogInfo

__all__ = ["add_arguments", "format_info", "run"]

_TRUNCATED = "  (TRUNCATED: showing what is readable)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil info``'s options."""
    parser.add_argument("log", metavar="LOG", help="an .mcap file, a .bag file or a bag folder")
    add_json_argument(parser)
    parser.add_argument("--strict", action="store_true", help="fail at the first problem")


def run(args: argparse.Namespace) -> int:
    """Run ``hil info`` (`hil.log.info.log_info`)."""
    from hil.jsonout import dumps
    from hil.log.info import log_info

    info = log_info(args.log, strict=args.strict)
    if args.json:
        body = info.to_json()
        body["log_format"] = body.pop("format")  # "format" names the document
        print(dumps("hil-info", body))
    else:
        print(format_info(info))
    return 0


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
