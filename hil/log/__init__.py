"""Logs: MCAP read/write, ROS 1 and ROS 2 bags, info, recover and convert.

hil records MCAP (profile ``ros2``, ``ros2msg`` schemas, ``cdr`` messages, chunked
and compressed, docs/architecture.md §8) with `McapWriter`, and reads MCAP, ROS 1 ``.bag`` and
ROS 2 bag folders (sqlite3 and mcap storage) with `open_log`, whose messages are
always ROS 2 CDR. `log_info` summarises a log per topic, `recover` salvages a
truncated or damaged MCAP, `convert` moves a log between the formats, and a TOML
`TopicMap` says which topics of a field log are the camera, telemetry and commands.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hil.lazy import lazy_attribute

if TYPE_CHECKING:
    from hil.log.conversion import ConvertReport, convert
    from hil.log.errors import (
        LogError,
        LogExistsError,
        LogProblemError,
        LogReadError,
        LogWriteError,
        NotALogError,
        TopicMapError,
    )
    from hil.log.formats import FORMATS, detect_format
    from hil.log.info import LogInfo, TopicStats, log_info
    from hil.log.reader import open_log
    from hil.log.reader_base import PROBLEM_KINDS, LogMessage, LogProblem, LogReader
    from hil.log.recovery import RecoverReport, recover
    from hil.log.topic_map import TopicMap, check_topic_map, load_topic_map
    from hil.log.writer import McapWriter

# Where each name lives: imported on first use, so that the CLI, which imports
# hil.commands.info and its kin to build its parser, does not pay for mcap, rosbags
# and numpy.
_HOMES = {
    "ConvertReport": "conversion",
    "convert": "conversion",
    "LogError": "errors",
    "LogExistsError": "errors",
    "LogProblemError": "errors",
    "LogReadError": "errors",
    "LogWriteError": "errors",
    "NotALogError": "errors",
    "TopicMapError": "errors",
    "LogInfo": "info",
    "TopicStats": "info",
    "log_info": "info",
    "FORMATS": "formats",
    "detect_format": "formats",
    "PROBLEM_KINDS": "reader_base",
    "LogMessage": "reader_base",
    "LogProblem": "reader_base",
    "LogReader": "reader_base",
    "open_log": "reader",
    "RecoverReport": "recovery",
    "recover": "recovery",
    "TopicMap": "topic_map",
    "check_topic_map": "topic_map",
    "load_topic_map": "topic_map",
    "McapWriter": "writer",
}


def __getattr__(name: str) -> Any:
    """A name of `__all__`, from its module (imported now, once)."""
    return lazy_attribute(__name__, _HOMES, name)


__all__ = [
    "FORMATS",
    "PROBLEM_KINDS",
    "ConvertReport",
    "LogError",
    "LogExistsError",
    "LogInfo",
    "LogMessage",
    "LogProblem",
    "LogProblemError",
    "LogReadError",
    "LogReader",
    "LogWriteError",
    "McapWriter",
    "NotALogError",
    "RecoverReport",
    "TopicMap",
    "TopicMapError",
    "TopicStats",
    "check_topic_map",
    "convert",
    "detect_format",
    "load_topic_map",
    "log_info",
    "open_log",
    "recover",
]
