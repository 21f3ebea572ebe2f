"""Zenoh session settings: peer mode on loopback, multicast scouting off (docs/architecture.md §7).

`ZenohConfig` holds what hil lets a user choose (``--listen``, ``--connect``, the mode,
the ROS domain, a Zenoh configuration file) and builds a `zenoh.Config` from it.

A configuration file (``--zenoh-config FILE``, Zenoh's own JSON5 format) is the base:
TLS, authentication, access control, timeouts, anything Zenoh knows. hil's own
settings (mode, listen and connect endpoints, multicast scouting off) are applied on
top only where the file is silent, that is where its value is Zenoh's unset default.
The library reads nothing from the environment, so a test's sessions stay on the
loopback ports it picked; the commands take ``ZENOH_SESSION_CONFIG_URI`` (as rmw_zenoh
does) as the default of ``--zenoh-config`` (`config_file_from_env`). Endpoints are
checked before Zenoh sees them, and a file before any session opens, so a typo such
as ``tcp/nohost`` or a bad file is a one-line error, not a Zenoh trace.

Example:
    >>> config = ZenohConfig.loopback(7447)
    >>> config.listen, config.multicast_scouting
    (('tcp/127.0.0.1:7447',), False)
    >>> ZenohConfig(connect=config.listen).connect
    ('tcp/127.0.0.1:7447',)
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import socket
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import zenoh

from hil.bus.certs import SecureFiles
from hil.bus.errors import BusConfigError, EndpointError, ZenohConfigFileError

__all__ = [
    "CONFIG_ENV",
    "LOOPBACK",
    "ZenohConfig",
    "check_no_plain_tcp",
    "config_file_from_env",
    "free_loopback_port",
    "load_config_file",
    "tls_endpoints",
    "validate_endpoint",
]

#: The environment variable rmw_zenoh reads a session's configuration file from.
CONFIG_ENV = "ZENOH_SESSION_CONFIG_URI"

#: The address every default endpoint binds to.
LOOPBACK = "127.0.0.1"

_MODES = ("peer", "client")
#: The highest ROS domain id (ROS 2's default port scheme; = hil.argtypes.DOMAIN_ID.hi).
MAX_DOMAIN_ID = 232
_IP_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
_OTHER_PROTOCOLS = ("unixsock-stream", "unixpipe", "serial", "vsock")
_ENDPOINT = re.compile(r"^(?P<proto>[A-Za-z][A-Za-z0-9-]*)/(?P<addr>[^?#]*)(?P<rest>[?#].*)?$")
_HOSTNAME = re.compile(
    r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)


def validate_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it is a well-formed Zenoh endpoint, else raise.

    An endpoint is ``<protocol>/<address>``, optionally followed by ``?metadata`` or
    ``#config``. For the IP protocols (tcp, udp, tls, quic, ws) the address is
    ``<host>:<port>``: an IPv4 address, a bracketed IPv6 address or a host name, and a
    port in 0–65535 (0: any free port, for listening).

    Args:
        endpoint: E.g. ``tcp/127.0.0.1:7447`` or ``tcp/[::1]:7447``.

    Returns:
        ``endpoint`` unchanged.

    Raises:
        EndpointError: It is malformed (``tcp/nohost``, ``tcp/1.2.3.4:99999``, ``foo/x``).
    """
    match = _ENDPOINT.match(endpoint)
    if match is None:
        raise EndpointError(endpoint, "no '<protocol>/' prefix")
    proto, addr = match["proto"], match["addr"]
    if proto in _OTHER_PROTOCOLS:
        if not addr:
            raise EndpointError(endpoint, f"no address after '{proto}/'")
        return endpoint
    if proto not in _IP_PROTOCOLS:
        known = ", ".join(_IP_PROTOCOLS + _OTHER_PROTOCOLS)
        raise EndpointError(endpoint, f"unknown protocol {proto!r} (known: {known})")
    host, sep, port = addr.rpartition(":")
    if not sep or not host:
        raise EndpointError(endpoint, f"no <host>:<port> after '{proto}/'")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise EndpointError(endpoint, f"port {port!r} is not a number in 0-65535")
    if not _valid_host(host):
        raise EndpointError(endpoint, f"host {host!r} is not an IP address or a host name")
    return endpoint


def _valid_host(host: str) -> bool:
    """Return whether ``host`` is IPv4, bracketed IPv6 or a DNS host name."""
    if host.startswith("[") and host.endswith("]"):
        try:
            ipaddress.IPv6Address(host[1:-1].split("%")[0])
        except ValueError:
            return False
        return True
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return False
        return True
    return _HOSTNAME.match(host) is not None


def free_loopback_port(avoid: Iterable[int] = ()) -> int:
    """Return a TCP port on 127.0.0.1 that was free a moment ago.

    The OS picks it; another process may take it before it is used, so callers that
    must not race (the ``hil up`` supervisor) should retry on `SessionError`. A port
    picked earlier and not bound yet is free again, so the OS may hand it out twice:
    pass the ports already handed out as ``avoid``.

    Args:
        avoid: Ports not to return.

    Returns:
        The port number.
    """
    taken = set(avoid)
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
            sock.bind((LOOPBACK, 0))
            port = int(sock.getsockname()[1])
        if port not in taken:
            return port


def tls_endpoints(endpoints: Sequence[str]) -> tuple[str, ...]:
    """The same endpoints over TLS: ``tcp/host:port`` becomes ``tls/host:port``."""
    return tuple("tls/" + e[4:] if e.startswith("tcp/") else e for e in endpoints)


def check_no_plain_tcp(given: dict[str, Sequence[str]]) -> None:
    """Refuse a ``tcp/`` endpoint given in secure mode (docs/nodes.md, secure mode).

    Args:
        given: ``{option: endpoints}`` as the user gave them (``--connect``).

    Raises:
        BusConfigError: One of them is ``tcp/``: it names the option and the endpoint.
    """
    for option, endpoints in given.items():
        plain = [e for e in endpoints if e.startswith("tcp/")]
        if plain:
            raise BusConfigError(
                option, plain[0], "tls/ with --secure (tcp/ is refused, not converted)"
            )


def config_file_from_env() -> str | None:
    """The configuration file ``ZENOH_SESSION_CONFIG_URI`` names (None: unset or empty)."""
    value = os.environ.get(CONFIG_ENV, "").strip()
    return value or None


def _zenoh_reason(exc: Exception) -> str:
    """Zenoh's error text on one line: no source location, no caret drawing."""
    text = re.sub(r"\s+at /\S+:\d+\.?\s*$", "", str(exc).strip())
    where = re.search(r"-->\s*(\d+):(\d+)", text)
    what = re.search(r"^\s*=\s*(.+)$", text, re.MULTILINE)
    if where and what:
        return f"line {where[1]}, column {where[2]}: {what[1].strip()}"
    return " ".join(text.split())


def load_config_file(path: str) -> zenoh.Config:
    """Read a Zenoh configuration file (JSON5, Zenoh's format).

    Raises:
        ZenohConfigFileError: Missing, unreadable, not JSON5, or keys Zenoh rejects.
    """
    if not os.path.isfile(path):
        raise ZenohConfigFileError(path, "no such file")
    try:
        return zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        raise ZenohConfigFileError(path, _zenoh_reason(exc)) from None


def _check_access_control(path: str, config: zenoh.Config, domain_id: int) -> None:
    """A file's own ``access_control`` must let each role put on its own topics and get its own.

    Raises:
        ZenohConfigFileError: It denies a role (`hil.bus.access.denied_put`,
            `hil.bus.access.denied_read`).
    """
    from hil.bus.access import TOPIC_OWNERS, denied_put, denied_read

    section = json.loads(config.get_json("access_control"))
    denied = denied_put(section, domain_id)
    if denied is not None:
        role, topic = denied
        raise ZenohConfigFileError(
            path,
            f"access_control denies the {role} its own topic {topic} "
            f"(the {role} puts {', '.join(TOPIC_OWNERS[role])})",
        )
    denied = denied_read(section, domain_id)
    if denied is not None:
        role, topic = denied
        raise ZenohConfigFileError(
            path,
            f"access_control keeps {topic} from the {role}, which subscribes it "
            "(allow put egress to it)",
        )


def _endpoints(field: str, values: Iterable[str]) -> tuple[str, ...]:
    """Validate a list of endpoints given for ``field``."""
    if isinstance(values, str):
        raise BusConfigError(field, values, "a list of endpoints, not one string")
    return tuple(validate_endpoint(str(value)) for value in values)


@dataclass(frozen=True)
class ZenohConfig:
    """How a hil process joins Zenoh.

    Attributes:
        mode: ``peer`` (the default: sessions talk to each other directly) or
            ``client`` (through a router; needs at least one connect endpoint).
        listen: Endpoints a peer listens on; by default loopback on a port the OS
            picks. Ignored in client mode.
        connect: Endpoints to connect to (another peer's listen endpoint, a router).
        multicast_scouting: Whether to discover peers by UDP multicast. Off by default
            (docs/architecture.md §7): discovery is by the configured endpoints and gossip only.
        domain_id: The ROS domain id, the first chunk of every key expression.
        file: A Zenoh configuration file: the base that the settings above are
            applied on where it is silent (None: Zenoh's defaults).
        secure: Mutual TLS with these files (`hil.bus.certs`): every endpoint must
            be ``tls/``, a peer must show a certificate from the same CA, and puts
            are allowed only from the roles that own their topics (`hil.bus.access`).
        adminspace: Let this session read its own Zenoh admin space (``@/<zid>/**``:
            its links, each with the certificate common name of the peer,
            ``auth_identifier``). ``hil up``'s launcher turns it on in secure mode to
            name a peer whose certificate is of the wrong role; access control keeps
            it from the other peers (their queries on ``@/**`` are denied).
    """

    mode: Literal["peer", "client"] = "peer"
    listen: tuple[str, ...] = (f"tcp/{LOOPBACK}:0",)
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    domain_id: int = 0
    file: str | None = None
    secure: SecureFiles | None = None
    adminspace: bool = False

    def __post_init__(self) -> None:
        if self.mode not in _MODES:
            raise BusConfigError("mode", self.mode, "'peer' or 'client'")
        object.__setattr__(self, "listen", _endpoints("listen", self.listen))
        object.__setattr__(self, "connect", _endpoints("connect", self.connect))
        if self.mode == "client" and not self.connect:
            raise BusConfigError("connect", self.connect, "at least one endpoint in client mode")
        if not isinstance(self.multicast_scouting, bool):
            raise BusConfigError("multicast_scouting", self.multicast_scouting, "true or false")
        domain = self.domain_id
        if (
            isinstance(domain, bool)
            or not isinstance(domain, int)
            or not 0 <= domain <= MAX_DOMAIN_ID
        ):
            raise BusConfigError("domain_id", domain, f"an integer in [0, {MAX_DOMAIN_ID}]")
        if self.file is not None:
            loaded = load_config_file(self.file)  # a bad file fails here, before any session
            if self.secure is not None:
                _check_access_control(self.file, loaded, self.domain_id)
        if self.secure is not None:
            for field, endpoints in (("listen", self.listen), ("connect", self.connect)):
                plain = [e for e in endpoints if not e.startswith("tls/")]
                if plain:
                    raise BusConfigError(field, plain, "tls/ endpoints only in secure mode")

    @classmethod
    def loopback(cls, port: int = 0, *, connect: Sequence[str] = ()) -> ZenohConfig:
        """Return a peer config that listens on ``tcp/127.0.0.1:<port>``.

        Args:
            port: The port to listen on; 0 lets the OS pick one.
            connect: Endpoints to connect to as well.

        Returns:
            The config.
        """
        return cls(listen=(f"tcp/{LOOPBACK}:{port}",), connect=tuple(connect))

    @classmethod
    def from_options(
        cls,
        *,
        listen: Sequence[str] = (),
        connect: Sequence[str] = (),
        mode: str = "peer",
        domain_id: int = 0,
        file: str | None = None,
        secure: SecureFiles | None = None,
    ) -> ZenohConfig:
        """Build a config from command-line options (``--listen``, ``--connect``).

        Args:
            listen: ``--listen`` values; none means loopback on a free port (peer mode).
            connect: ``--connect`` values.
            mode: ``peer`` or ``client``.
            domain_id: The ROS domain id.
            file: ``--zenoh-config``: a Zenoh configuration file.
            secure: ``--secure``: mutual TLS; the default listen endpoint is ``tls/``
                and a given ``tcp/`` endpoint is refused.

        Returns:
            The config.

        Raises:
            EndpointError: An endpoint is malformed.
            BusConfigError: The mode or domain id is not usable, or a ``tcp/``
                endpoint is given with ``secure``.
        """
        if mode not in _MODES:
            raise BusConfigError("mode", mode, "'peer' or 'client'")
        listen, connect = tuple(listen), tuple(connect)
        if secure is not None:  # refused as documented, not quietly turned into tls/
            check_no_plain_tcp({"--listen": listen, "--connect": connect})
        scheme = "tcp" if secure is None else "tls"
        listen = listen or ((f"{scheme}/{LOOPBACK}:0",) if mode == "peer" else ())
        return cls(
            mode="peer" if mode == "peer" else "client",
            listen=listen,
            connect=connect,
            domain_id=domain_id,
            file=file,
            secure=secure,
        )

    def describe(self) -> str:
        """Return a short text of the mode and endpoints, for messages and logs."""
        parts: list[str] = [self.mode]
        if self.mode == "peer" and self.listen:
            parts.append("listen " + ",".join(self.listen))
        if self.connect:
            parts.append("connect " + ",".join(self.connect))
        if self.file:
            parts.append("config " + self.file)
        if self.secure is not None:
            parts.append(f"mutual TLS as {self.secure.role}")
        return ", ".join(parts)

    def to_zenoh(self) -> zenoh.Config:
        """Return the `zenoh.Config` for these settings.

        Returns:
            A fresh Zenoh config: the file's (or Zenoh's defaults), with hil's mode,
            endpoints and multicast scouting set where the file leaves them unset.
        """
        config = zenoh.Config() if self.file is None else load_config_file(self.file)
        defaults = zenoh.Config()
        mode = self.mode
        if self.file is not None and config.get_json("mode") != defaults.get_json("mode"):
            mode = json.loads(config.get_json("mode"))
        ours: dict[str, object] = {
            "mode": self.mode,
            "connect/endpoints": list(self.connect),
            "scouting/multicast/enabled": self.multicast_scouting,
        }
        if mode == "peer":
            ours["listen/endpoints"] = list(self.listen)
        for key, value in ours.items():
            if self.file is None or config.get_json(key) == defaults.get_json(key):
                config.insert_json5(key, json.dumps(value))
        if self.adminspace and config.get_json("adminspace") == defaults.get_json("adminspace"):
            config.insert_json5("adminspace", '{"enabled": true, "permissions": {"read": true}}')
        if self.secure is not None:
            files = self.secure
            tls = {
                "root_ca_certificate": files.ca,
                "enable_mtls": True,
                "listen_certificate": files.certificate,
                "listen_private_key": files.key,
                "connect_certificate": files.certificate,
                "connect_private_key": files.key,
            }
            config.insert_json5("transport/link/tls", json.dumps(tls))
            # Who may put on which topic (`hil.bus.access`), unless the file says.
            if config.get_json("access_control") == defaults.get_json("access_control"):
                from hil.bus.access import access_control

                config.insert_json5("access_control", json.dumps(access_control(self.domain_id)))
        return config
