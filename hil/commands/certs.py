"""Make a CA and a certificate per node role for secure mode (--secure DIR), or issue one more.

hil certs DIR writes DIR/ca.pem, DIR/ca.key (mode 0600) and DIR/<role>.pem,
DIR/<role>.key for the roles camera, runner, bridge, recorder and launcher (ECDSA
P-256, signed by the CA, the role as common name). hil certs DIR --issue NAME
--role ROLE signs DIR/NAME.pem, DIR/NAME.key with the CA kept there.
"""

from __future__ import annotations

import argparse
import ipaddress
import re
from pathlib import Path

from hil.argtypes import in_bound
from hil.errors import UsageError
from hil.tomltable import Bound

__all__ = ["CERT_DAYS", "add_arguments", "host_name", "run"]

#: ``--days``: at least a day, at most 100 years (past that Python's dates overflow).
CERT_DAYS = Bound(1.0, 36500.0, "days")
#: ``--issue``: a file name of letters, digits, ``_`` and ``-`` (not ``ca``).
_ISSUE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
#: A DNS label (RFC 1123): letters, digits and hyphens, no hyphen at either end.
_LABEL = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?$")


def host_name(text: str) -> str:
    """``--host``: an IP address or a DNS name (RFC 1123), never empty."""
    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        pass
    labels = text.removesuffix(".").split(".")
    if len(text) > 253 or not all(_LABEL.match(label) for label in labels):
        raise argparse.ArgumentTypeError(
            "expected a host name (letters, digits, '-', '.') or an IP address, "
            f"found {text[:60]!r}"
        )
    return text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil certs``'s options."""
    parser.add_argument("folder", metavar="DIR", help="where to write them (created if missing)")
    parser.add_argument(
        "--days",
        type=in_bound(CERT_DAYS),
        default=365.0,
        help=f"validity, {CERT_DAYS.expected} (365)",
    )
    parser.add_argument(
        "--host",
        action="append",
        type=host_name,
        default=[],
        metavar="NAME",
        help="a host name or IP address the certificates also hold (besides localhost)",
    )
    parser.add_argument(
        "--issue",
        metavar="NAME",
        help="issue one certificate, DIR/NAME.pem and .key, from the CA in DIR",
    )
    parser.add_argument(
        "--role",
        metavar="ROLE",
        help="with --issue: the role it may act as (runner, camera, bridge, recorder)",
    )
    parser.add_argument("--force", action="store_true", help="overwrite certificates in DIR")


def _issue(args: argparse.Namespace, folder: Path) -> int:
    """``hil certs DIR --issue NAME --role ROLE`` (`hil.bus.certs.issue_cert`)."""
    from hil.bus.certs import ISSUE_ROLES, issue_cert
    from hil.bus.errors import SecureDirError

    name, role = str(args.issue), args.role
    if not _ISSUE_NAME.match(name) or name == "ca":
        raise UsageError(
            f"hil certs: --issue: expected a name of letters, digits, '_' and '-' "
            f"(not 'ca'), found {name[:60]!r}"
        )
    if role not in ISSUE_ROLES:
        found = "none (--role is required with --issue)" if role is None else repr(role[:60])
        raise UsageError(
            f"hil certs: --role: expected one of {', '.join(ISSUE_ROLES)}, found {found}"
        )
    if not (folder / "ca.key").is_file():
        why = (
            "no ca.key: made before hil certs kept its CA"
            if (folder / "ca.pem").exists()
            else "no CA"
        )
        raise UsageError(f"hil certs: {folder}: {why} (make one with `hil certs {folder}`)")
    if (folder / f"{name}.pem").exists() and not args.force:
        raise UsageError(f"hil certs: {folder} already holds {name}.pem (use --force to replace)")
    try:
        issue_cert(folder, name, role, days=round(args.days), hosts=args.host)
    except SecureDirError as exc:
        raise UsageError(f"hil certs: {exc}") from None
    print(
        f"hil certs: issued {folder / name}.pem and .key, role {role}, "
        f"signed by {folder / 'ca.pem'}"
    )
    return 0


def run(args: argparse.Namespace) -> int:
    """Run ``hil certs`` (`hil.bus.certs.make_certs`, `hil.bus.certs.issue_cert`)."""
    from hil.bus.certs import make_certs

    folder = Path(args.folder)
    if folder.exists() and not folder.is_dir():
        raise UsageError(f"hil certs: {folder} is a file, expected a directory")
    if args.issue is not None:
        return _issue(args, folder)
    if args.role is not None:
        raise UsageError("hil certs: --role goes with --issue NAME")
    if (folder / "ca.pem").exists() and not args.force:
        raise UsageError(f"hil certs: {folder} already holds ca.pem (use --force to replace)")
    written = make_certs(folder, days=round(args.days), hosts=args.host)
    print(f"hil certs: wrote {len(written)} files to {folder} (valid {round(args.days)} days)")
    return 0
