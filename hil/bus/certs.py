"""Certificates for secure mode: one CA, one key and certificate per node role, and more.

``hil certs DIR`` writes::

    DIR/ca.pem, DIR/ca.key          the certificate authority and its key (mode 0600)
    DIR/<role>.pem, DIR/<role>.key  per role: camera, runner, bridge, recorder, launcher

and ``hil certs DIR --issue NAME --role ROLE`` one more pair, ``DIR/NAME.pem`` and
``DIR/NAME.key``, signed by the same CA (`issue_cert`): a third party's runner,
camera driver or bridge gets its own certificate instead of hil's.

Every certificate is signed by the CA, names its role as its common name (what
Zenoh's access control keys on: one rule for hil's nodes and anyone else's) and
holds ``localhost``, ``127.0.0.1`` and the ``--host`` names given as subject
alternative names, so that Zenoh can check the name of the host it connects to. An
issued certificate also names its party (``NAME``) as the subject's organizational
unit. Keys are ECDSA P-256, unencrypted, mode 0600. There is no revocation list:
re-issuing the CA (``hil certs DIR --force``) revokes every certificate it signed.

`check_secure_dir` checks a directory before any session opens: every file there,
each certificate signed by the CA, in its validity period, with its role's name.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.bus.errors import SecureDirError
from hil.derived import derived_sequence
from hil.node_specs import roles

__all__ = [
    "CA_NAME",
    "ISSUE_ROLES",
    "ROLES",
    "SecureFiles",
    "check_secure_dir",
    "issue_cert",
    "make_certs",
]

#: The CA certificate's common name.
CA_NAME = "hil-ca"

#: The node roles that get a certificate, and their common names (the catalog's,
#: `hil.node_specs.roles`).
ROLES: Sequence[str] = derived_sequence(roles)

#: The roles ``--issue`` gives a party: every role but the launcher's (``hil up``'s
#: own session, which reads every topic and puts the lockstep clock).
ISSUE_ROLES: tuple[str, ...] = tuple(r for r in ROLES if r != "launcher")


@dataclass(frozen=True)
class SecureFiles:
    """The files one role uses in secure mode.

    Attributes:
        ca: The CA certificate every peer is checked against.
        certificate: This role's certificate.
        key: This role's private key.
        role: The role (the certificate's common name).
    """

    ca: str
    certificate: str
    key: str
    role: str


def _names(hosts: Sequence[str]) -> list[Any]:
    """The subject alternative names: localhost, 127.0.0.1 and ``hosts``."""
    from cryptography import x509

    alt: list[x509.GeneralName] = [x509.DNSName("localhost")]
    for host in ("127.0.0.1", *hosts):
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            alt.append(x509.DNSName(host))
    return alt


def _write_key(path: Path, key: Any) -> None:
    """A private key, PEM, unencrypted, created with mode 0600 (never readable by others)."""
    from cryptography.hazmat.primitives import serialization

    data = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(data)
    path.chmod(0o600)


def _leaf(
    out: Path,
    name: str,
    role: str,
    ca: Any,
    ca_key: Any,
    span: tuple[datetime.datetime, datetime.datetime],
    hosts: Sequence[str],
) -> list[Path]:
    """Sign one certificate (common name ``role``) and write ``name``.pem and .key."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    subject = [x509.NameAttribute(NameOID.COMMON_NAME, role)]
    if name != role:  # the party, beside the role that access control keys on
        subject.append(x509.NameAttribute(NameOID.ORGANIZATIONAL_UNIT_NAME, name))
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name(subject))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(span[0])
        .not_valid_after(span[1])
        .add_extension(x509.SubjectAlternativeName(_names(hosts)), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    pem, key_path = out / f"{name}.pem", out / f"{name}.key"
    pem.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    _write_key(key_path, key)
    return [pem, key_path]


def _span(days: int) -> tuple[datetime.datetime, datetime.datetime]:
    now = datetime.datetime.now(datetime.UTC)
    return now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)


def make_certs(
    folder: str | os.PathLike[str],
    roles: Sequence[str] = ROLES,
    days: int = 365,
    hosts: Sequence[str] = (),
) -> list[Path]:
    """Write a CA (certificate and key) and a certificate and key per role into ``folder``.

    Args:
        folder: The directory (created if missing).
        roles: The roles, each a certificate's common name.
        days: Validity of every certificate.
        hosts: Host names or IP addresses beside localhost and 127.0.0.1.

    Returns:
        The files written.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import NameOID

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    span = _span(days)
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, CA_NAME)])
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(span[0])
        .not_valid_after(span[1])
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    written = [out / "ca.pem", out / "ca.key"]
    written[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    _write_key(written[1], ca_key)
    for role in roles:
        written += _leaf(out, role, role, ca, ca_key, span, hosts)
    return written


def issue_cert(
    folder: str | os.PathLike[str],
    name: str,
    role: str,
    days: int = 365,
    hosts: Sequence[str] = (),
) -> list[Path]:
    """Issue one more certificate from the CA that ``hil certs`` kept in ``folder``.

    The certificate's common name is ``role`` (what access control keys on, one rule
    for hil's nodes and a third party's alike); ``name`` names the files
    (``name``.pem, ``name``.key) and, as the subject's organizational unit, the party.
    Its validity is ``days``, cut to the CA's.

    Args:
        folder: A directory with ``ca.pem`` and ``ca.key``.
        name: The party (`ISSUE_NAME`).
        role: One of `ROLES`.
        days: Validity.
        hosts: Host names or IP addresses beside localhost and 127.0.0.1.

    Returns:
        The files written.

    Raises:
        SecureDirError: The CA's certificate or key is missing or unreadable, or they
            do not belong together.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    where = Path(folder)
    ca_pem, ca_key_path = where / "ca.pem", where / "ca.key"
    for path in (ca_pem, ca_key_path):
        if not path.is_file():
            raise SecureDirError(str(where), f"no {path.name} (made by `hil certs DIR`)")
    try:
        ca = x509.load_pem_x509_certificate(ca_pem.read_bytes())
        ca_key = serialization.load_pem_private_key(ca_key_path.read_bytes(), password=None)
    except (ValueError, TypeError, OSError) as exc:
        raise SecureDirError(str(where), f"unreadable CA ({exc})") from None
    from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

    if ca.public_key().public_bytes(
        Encoding.PEM, PublicFormat.SubjectPublicKeyInfo
    ) != ca_key.public_key().public_bytes(Encoding.PEM, PublicFormat.SubjectPublicKeyInfo):
        raise SecureDirError(str(ca_key_path), f"not the key of {ca_pem}")
    start, end = _span(days)
    return _leaf(where, name, role, ca, ca_key, (start, min(end, ca.not_valid_after_utc)), hosts)


def check_secure_dir(folder: str | os.PathLike[str], role: str) -> SecureFiles:
    """Check a secure-mode directory for one role, before any session opens.

    Args:
        folder: The directory ``hil certs`` wrote.
        role: The role about to use it.

    Returns:
        The role's files.

    Raises:
        SecureDirError: A file is missing or unreadable, a certificate is not the
            CA's, expired or not yet valid, or names another role.
    """
    from cryptography import x509
    from cryptography.exceptions import InvalidSignature
    from cryptography.x509.oid import NameOID

    where = Path(folder)
    if not where.is_dir():
        raise SecureDirError(str(where), "not a directory (make one with `hil certs DIR`)")
    files = SecureFiles(
        str(where / "ca.pem"), str(where / f"{role}.pem"), str(where / f"{role}.key"), role
    )
    for path in (files.ca, files.certificate, files.key):
        if not os.path.isfile(path):
            raise SecureDirError(str(where), f"no {Path(path).name} (made by `hil certs DIR`)")

    def load(path: str) -> x509.Certificate:
        try:
            return x509.load_pem_x509_certificate(Path(path).read_bytes())
        except (ValueError, OSError) as exc:
            raise SecureDirError(path, f"not a PEM certificate ({exc})") from None

    ca, cert = load(files.ca), load(files.certificate)
    now = datetime.datetime.now(datetime.UTC)
    for path, c in ((files.ca, ca), (files.certificate, cert)):
        if not c.not_valid_before_utc <= now <= c.not_valid_after_utc:
            span = f"{c.not_valid_before_utc:%Y-%m-%d} to {c.not_valid_after_utc:%Y-%m-%d}"
            raise SecureDirError(path, f"not valid now (valid {span})")
    try:
        cert.verify_directly_issued_by(ca)
    except (InvalidSignature, ValueError, TypeError):
        raise SecureDirError(files.certificate, f"not signed by {files.ca}") from None
    names = [a.value for a in cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)]
    if names != [role]:
        raise SecureDirError(files.certificate, f"common name {names}, expected [{role!r}]")
    return files
