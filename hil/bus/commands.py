"""``hil record``: record live Zenoh traffic (rmw_zenoh format) into an MCAP file.

``hil record [--topics T1,T2 ...] -o PATH.mcap [--connect EP] [--listen EP]
[--duration S] [--force] [--json]`` joins Zenoh (peer on loopback, multicast off;
``--connect`` / ``--listen`` to reach other hosts), records until ``--duration``
seconds have passed or SIGINT / SIGTERM arrives, closes the file cleanly (complete,
indexed) and prints a summary: messages and lost messages per topic and publisher.
Exit 0; 2 for bad input (one ``error:`` line). Once subscribed it prints one line
``hil record: recording ...`` to stderr.

The work is `hil.bus.record.LiveRecorder`; this module is the command-line plumbing.
Light to import: Zenoh and the log layer are imported inside `main`.
"""

from __future__ import annotations

import argparse
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.argtypes import non_negative_integer, number_above
from hil.errors import UsageError
from hil.jsonout import dumps
from hil.signals import stop_on_signals

if TYPE_CHECKING:
    from hil.bus.config import ZenohConfig

__all__ = ["RecordConfig", "add_commands", "config_from_args", "main"]

EXIT_OK = 0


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


def add_commands(sub: Any) -> None:
    """Add ``hil record`` to the ``hil`` subcommands.

    Args:
        sub: The ``add_subparsers`` object of the ``hil`` parser.
    """
    rec = sub.add_parser(
        "record",
        help="record live Zenoh (rmw_zenoh) traffic into an MCAP file",
        description="Record rmw_zenoh samples into MCAP until --duration or SIGINT/SIGTERM.",
    )
    rec.add_argument(
        "--topics",
        action="extend",
        nargs="+",
        default=[],
        metavar="T1,T2",
        help="topics to record (comma-separated and/or several); default: all",
    )
    rec.add_argument("-o", "--output", required=True, metavar="PATH.mcap", help="the file")
    rec.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, e.g. tcp/localhost:7447; repeatable",
    )
    rec.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on; repeatable",
    )
    rec.add_argument(
        "--mode", choices=("peer", "client"), default="peer", help="Zenoh session mode (peer)"
    )
    from hil.bus.config import add_zenoh_config_argument

    add_zenoh_config_argument(rec)
    rec.add_argument(
        "--secure", metavar="DIR", help="mutual TLS with the certificates of hil certs DIR"
    )
    rec.add_argument("--domain-id", type=non_negative_integer, default=0, help="ROS domain id (0)")
    rec.add_argument(
        "--duration", type=number_above(0.0, finite=True), metavar="S", help="stop after S seconds"
    )
    rec.add_argument("--force", action="store_true", help="overwrite an existing file")
    rec.add_argument("--json", action="store_true", help="print one JSON object")
    rec.set_defaults(func=_cmd_record)

    certs = sub.add_parser(
        "certs",
        help="make a CA and a certificate per node role for secure mode (--secure DIR)",
        description=(
            "Write DIR/ca.pem and DIR/<role>.pem, DIR/<role>.key for the roles camera, "
            "runner, bridge, recorder and launcher (ECDSA P-256, signed by the CA, the "
            "role as common name). The CA's key is not kept."
        ),
    )
    certs.add_argument("folder", metavar="DIR", help="where to write them (created if missing)")
    certs.add_argument(
        "--days", type=number_above(0.0, finite=True), default=365.0, help="validity (365)"
    )
    certs.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME",
        help="a host name or IP address the certificates also hold (besides localhost)",
    )
    certs.add_argument("--force", action="store_true", help="overwrite certificates in DIR")
    certs.set_defaults(func=_cmd_certs)


def _cmd_certs(args: argparse.Namespace) -> int:
    from hil.bus.certs import make_certs

    folder = Path(args.folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"hil certs: {folder} is a file, expected a directory")
    if (folder / "ca.pem").exists() and not args.force:
        raise UsageError(f"hil certs: {folder} already holds ca.pem (use --force to replace)")
    written = make_certs(folder, days=round(args.days), hosts=args.host)
    print(f"hil certs: wrote {len(written)} files to {folder} (valid {round(args.days)} days)")
    return EXIT_OK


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


def main(config: RecordConfig, stop: threading.Event | None = None) -> int:
    """Record until the duration has passed or ``stop`` is set (SIGINT / SIGTERM set it).

    Args:
        config: What to record, where, and how to join Zenoh.
        stop: An event that ends the recording (a fresh one when None).

    Returns:
        0 (the summary is printed on stdout).

    Raises:
        SessionError: Zenoh refused to open the session.
        LogExistsError: The file exists and overwriting was not asked for.
    """
    from hil.bus.record import LiveRecorder
    from hil.bus.zenoh_transport import ZenohTransport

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
        by_signal = stopped.wait(config.duration_s)
        # On a signal, take what is already on its way first (at most 2 s).
        summary = recorder.close("signal" if by_signal else "duration", 2.0 if by_signal else 0.0)
    if config.json:
        print(dumps("hil-record", summary.to_json()))
    else:
        print(summary.format())
    return EXIT_OK


def _cmd_record(args: argparse.Namespace) -> int:
    return main(config_from_args(args))
