"""Certificates for secure mode: one CA, one key and certificate per node role.

``hil certs DIR`` writes::

    DIR/ca.pem                      the certificate authority (its key is not kept)
    DIR/<role>.pem, DIR/<role>.key  per role: camera, runner, bridge, recorder, launcher

Every certificate is signed by the CA, names its role as its common name (what
Zenoh's access control keys on) and holds ``localhost``, ``127.0.0.1`` and the
``--host`` names given as subject alternative names, so that Zenoh can check the
name of the host it connects to. Keys are ECDSA P-256, unencrypted, mode 0600. The
CA's private key is thrown away once the certificates are signed: a new role or
host means a new directory.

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

from hil.bus.errors import SecureDirError
from hil.node_specs import derived_sequence, roles

__all__ = ["ROLES", "SecureFiles", "check_secure_dir", "make_certs"]

#: The node roles that get a certificate, and their common names (the catalog's,
#: `hil.node_specs.roles`).
ROLES: Sequence[str] = derived_sequence(roles)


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


def make_certs(
    folder: str | os.PathLike[str],
    roles: Sequence[str] = ROLES,
    days: int = 365,
    hosts: Sequence[str] = (),
) -> list[Path]:
    """Write a CA and a certificate and key per role into ``folder``.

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
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    now = datetime.datetime.now(datetime.UTC)
    start, end = now - datetime.timedelta(minutes=5), now + datetime.timedelta(days=days)

    def name(common: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common)])

    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca = (
        x509.CertificateBuilder()
        .subject_name(name("hil-ca"))
        .issuer_name(name("hil-ca"))
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    written = [out / "ca.pem"]
    written[0].write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    alt: list[x509.GeneralName] = [x509.DNSName("localhost")]
    for host in ("127.0.0.1", *hosts):
        try:
            alt.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            alt.append(x509.DNSName(host))
    for role in roles:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (
            x509.CertificateBuilder()
            .subject_name(name(role))
            .issuer_name(ca.subject)
            .public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(start)
            .not_valid_after(end)
            .add_extension(x509.SubjectAlternativeName(alt), critical=False)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(
                x509.ExtendedKeyUsage(
                    [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                ),
                critical=False,
            )
            .sign(ca_key, hashes.SHA256())
        )
        pem, key_path = out / f"{role}.pem", out / f"{role}.key"
        pem.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
        key_path.write_bytes(
            key.private_bytes(
                serialization.Encoding.PEM,
                serialization.PrivateFormat.PKCS8,
                serialization.NoEncryption(),
            )
        )
        key_path.chmod(0o600)
        written += [pem, key_path]
    return written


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
