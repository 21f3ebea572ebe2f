"""Record live Zenoh (rmw_zenoh) traffic into an MCAP file.

Record rmw_zenoh samples into MCAP until --duration or SIGINT/SIGTERM.
"""

from __future__ import annotations

import argparse
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from hil.argtypes import in_bound
from hil.commands.options import (
    add_domain_id_argument,
    add_json_argument,
    add_zenoh_config_argument,
)
from hil.errors import UsageError
from hil.tomltable import Bound

if TYPE_CHECKING:
    from hil.bus.config import ZenohConfig
    from hil.bus.record import LiveRecorder

__all__ = [
    "POLL_S",
    "RECORD_DURATION",
    "RecordConfig",
    "add_arguments",
    "config_from_args",
    "record",
    "run",
]

#: ``--duration``: up to 30 days (a longer wait overflows the OS's timers).
RECORD_DURATION = Bound(0.0, 30 * 86400.0, "s", lo_open=True)

#: How often the recording checks for a write error (it ends within this of one).
POLL_S = 0.1


@dataclass(frozen=True)
class RecordConfig:
    """What ``hil record`` is told.

    Attributes:
        output: The MCAP file to write.
        zenoh: How to join Zenoh.
        topics: Topics to record; empty for all of the domain.
        duration_s: Stop after this many seconds (None: until a signal).
        overwrite: Replace an existing file (``--force``).
        json: Print the summary as one JSON object.
    """

    output: Path
    zenoh: ZenohConfig
    topics: tuple[str, ...] = ()
    duration_s: float | None = None
    overwrite: bool = False
    json: bool = False


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil record``'s options."""
    parser.add_argument(
        "--topics",
        action="extend",
        nargs="+",
        default=[],
        metavar="T1,T2",
        help="topics to record (comma-separated and/or several); default: all",
    )
    parser.add_argument("-o", "--output", required=True, metavar="PATH.mcap", help="the file")
    parser.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/localhost:7447; repeatable",
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on; repeatable",
    )
    parser.add_argument(
        "--mode", choices=("peer", "client"), default="peer", help="Zenoh session mode (peer)"
    )
    add_zenoh_config_argument(parser)
    parser.add_argument(
        "--secure", metavar="DIR", help="mutual TLS with the certificates of hil certs DIR"
    )
    add_domain_id_argument(parser)
    parser.add_argument(
        "--duration",
        type=in_bound(RECORD_DURATION),
        metavar="S",
        help=f"stop after S seconds, {RECORD_DURATION.expected}",
    )
    parser.add_argument("--force", action="store_true", help="overwrite an existing file")
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil record``: `config_from_args`, then `record`."""
    return record(config_from_args(args))


def config_from_args(args: argparse.Namespace) -> RecordConfig:
    """Build the config from parsed options, checking everything checkable offline.

    Args:
        args: Parsed ``hil record`` options.

    Returns:
        The config.

    Raises:
        UsageError: The output's folder does not exist, or the output is a folder.
        TopicNameError: A topic is not a ROS 2 topic name.
        EndpointError: An endpoint is malformed.
        BusConfigError: Client mode without ``--connect``.
        LogExistsError: The output exists and ``--force`` was not given.
    """
    from hil.bus.certs import check_secure_dir
    from hil.bus.config import ZenohConfig, config_file_from_env
    from hil.bus.keys import validate_topic
    from hil.log.errors import LogExistsError

    topics: list[str] = []
    for value in args.topics:
        topics.extend(validate_topic(part.strip()) for part in str(value).split(","))
    output = Path(args.output)
    if output.is_dir():
        raise UsageError(f"-o {output}: is a folder, expected an MCAP file path")
    if not output.parent.is_dir():
        raise UsageError(f"-o {output}: folder {output.parent} does not exist")
    if output.exists() and not args.force:
        raise LogExistsError(str(output))
    zenoh = ZenohConfig.from_options(
        listen=args.listen,
        connect=args.connect,
        mode=args.mode,
        domain_id=args.domain_id,
        file=args.zenoh_config or config_file_from_env(),
        secure=None if args.secure is None else check_secure_dir(args.secure, "recorder"),
    )
    return RecordConfig(
        output=output,
        zenoh=zenoh,
        topics=tuple(dict.fromkeys(topics)),
        duration_s=args.duration,
        overwrite=bool(args.force),
        json=bool(args.json),
    )


def record(config: RecordConfig, stop: threading.Event | None = None) -> int:
    """Record until the duration has passed or ``stop`` is set (SIGINT / SIGTERM set it).

    The work is `hil.bus.record.LiveRecorder`'s. Once subscribed it prints one line
    ``hil record: recording ...`` to stderr; the file is closed cleanly (complete,
    indexed) and the summary (messages and lost messages per topic and publisher)
    printed on stdout.

    Args:
        config: What to record, where, and how to join Zenoh.
        stop: An event that ends the recording (a fresh one when None).

    A file that can no longer be written (`LiveRecorder.error`: a full disk, a file
    made immutable) ends the recording within `POLL_S`: the error's one line on
    stderr, the summary (``stopped_by`` ``write_error``) on stdout, exit 1.

    Returns:
        0, or 1 when the file could not be written.

    Raises:
        SessionError: Zenoh refused to open the session.
        LogExistsError: The file exists and overwriting was not asked for.
    """
    import sys

    from hil.bus.record import LiveRecorder
    from hil.bus.zenoh_transport import ZenohTransport
    from hil.jsonout import dumps
    from hil.signals import stop_on_signals

    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.zenoh, node="hil_record") as bus,
        LiveRecorder(
            config.output, bus, topics=config.topics, overwrite=config.overwrite
        ) as recorder,
    ):
        print(
            f"hil record: recording {' '.join(recorder.key_exprs)} into {config.output} "
            f"({config.zenoh.describe()})",
            file=sys.stderr,
            flush=True,
        )
        stopped_by = _wait(stopped, recorder, config.duration_s)
        # On a signal, take what is already on its way first (at most 2 s).
        summary = recorder.close(stopped_by, 2.0 if stopped_by == "signal" else 0.0)
        error = recorder.error
    if error is not None:
        print(f"hil record: {error}", file=sys.stderr, flush=True)
    if config.json:
        print(dumps("hil-record", summary.to_json()))
    else:
        print(summary.format())
    return 0 if error is None else 1


def _wait(stopped: threading.Event, recorder: LiveRecorder, duration_s: float | None) -> str:
    """Wait for a signal, the duration, or a write error; say which (``stopped_by``).

    `LiveRecorder.error` is read, not only `LiveRecorder.failed`: the writer's chunk
    timer's error becomes the recorder's when it is read.
    """
    deadline = None if duration_s is None else time.monotonic() + duration_s
    while True:
        left = POLL_S if deadline is None else min(POLL_S, deadline - time.monotonic())
        if stopped.wait(max(0.0, left)):
            return "signal"
        if recorder.error is not None:
            return "write_error"
        if deadline is not None and time.monotonic() >= deadline:
            return "duration"
