"""Make a CA and a certificate per node role for secure mode (--secure DIR).

Write DIR/ca.pem and DIR/<role>.pem, DIR/<role>.key for the roles camera, runner,
bridge, recorder and launcher (ECDSA P-256, signed by the CA, the role as common
name). The CA's key is not kept.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from hil.argtypes import number_above
from hil.errors import UsageError

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil certs``'s options."""
    parser.add_argument("folder", metavar="DIR", help="where to write them (created if missing)")
    parser.add_argument(
        "--days", type=number_above(0.0, finite=True), default=365.0, help="validity (365)"
    )
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="NAME",
        help="a host name or IP address the certificates also hold (besides localhost)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite certificates in DIR")


def run(args: argparse.Namespace) -> int:
    """Run ``hil certs`` (`hil.bus.certs.make_certs`)."""
    from hil.bus.certs import make_certs

    folder = Path(args.folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"hil certs: {folder} is a file, expected a directory")
    if (folder / "ca.pem").exists() and not args.force:
        raise UsageError(f"hil certs: {folder} already holds ca.pem (use --force to replace)")
    written = make_certs(folder, days=round(args.days), hosts=args.host)
    print(f"hil certs: wrote {len(written)} files to {folder} (valid {round(args.days)} days)")
    return 0
