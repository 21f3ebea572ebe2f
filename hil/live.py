"""A live view of a run in Foxglove (``--foxglove [HOST:PORT]``).

The recording's channels go over the Foxglove WebSocket protocol, served by the
``foxglove-sdk`` package (not a server of hil's own). `FoxgloveSink` is a
`hil.record.MessageSink`: whatever a run would write to its MCAP recording (the same
topics, ``ros2msg`` schemas and ``cdr`` messages, the same log times) it also hands
to every connected client as it happens. It only reads what the run produces, so a
run served live has the digest of the same run unserved. Loopback (127.0.0.1:8765)
unless told otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from types import TracebackType
from typing import Any

from hil.errors import UsageError

__all__ = [
    "DEFAULT_ENDPOINT",
    "FoxgloveSink",
    "TeeSink",
    "add_foxglove_arguments",
    "check_foxglove_options",
    "endpoint",
    "live_view",
]

#: ``--foxglove`` with no value: Foxglove's own default port, on loopback only.
DEFAULT_ENDPOINT = "127.0.0.1:8765"

_SCHEMA_ENCODING = "ros2msg"
_MESSAGE_ENCODING = "cdr"


def add_foxglove_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--foxglove [HOST:PORT]`` and ``--foxglove-wait S`` to a command."""
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_ENDPOINT,
        metavar="HOST:PORT",
        help=f"serve the recording's channels live to Foxglove (default {DEFAULT_ENDPOINT})",
    )
    parser.add_argument(
        "--foxglove-wait",
        type=_seconds,
        default=None,
        metavar="S",
        help="with --foxglove: wait up to S seconds for a client to subscribe first",
    )


def check_foxglove_options(args: argparse.Namespace, command: str) -> None:
    """Refuse ``--foxglove-wait`` without ``--foxglove``; leave ``foxglove_wait`` a number.

    Args:
        args: The parsed options of `add_foxglove_arguments`' command.
        command: The command, for the message (``hil land``).

    Raises:
        UsageError: ``--foxglove-wait`` was given without ``--foxglove`` (it would
            wait for nothing, silently).
    """
    if args.foxglove_wait is not None and args.foxglove is None:
        raise UsageError(f"{command}: --foxglove-wait needs --foxglove (nothing to wait on)")
    if args.foxglove_wait is None:
        args.foxglove_wait = 0.0


def _seconds(text: str) -> float:
    """A ``--foxglove-wait``: a number of seconds in [0, 3600]."""
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 3600.0:
        raise argparse.ArgumentTypeError(f"expected seconds in [0, 3600], found {text!r}")
    return value


def endpoint(text: str) -> tuple[str, int]:
    """``HOST:PORT`` of ``--foxglove`` as a host and a port.

    Args:
        text: ``HOST:PORT`` (``[::1]:PORT`` for an IPv6 host); port 0 picks a free one.

    Returns:
        The host and the port.

    Raises:
        UsageError: Not ``HOST:PORT`` with a port in [0, 65535].
    """
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise UsageError(
            f"--foxglove: expected HOST:PORT with a port in [0, 65535], found {text!r}"
        )
    return host, int(port)


class FoxgloveSink:
    """A Foxglove WebSocket server fed like a recording.

    Use as a context manager; ``write_message`` as `hil.log.writer.McapWriter`'s.

    Attributes:
        port: The port it listens on (the one picked, when asked for 0).
    """

    def __init__(self, host: str, port: int, *, channels: Mapping[str, str] | None = None) -> None:
        """Start serving.

        Args:
            host: The address to listen on.
            port: The port (0: a free one).
            channels: ``{topic: type}`` to advertise at once, before any message, so a
                client can subscribe before the run starts (`wait_for_subscriber`).

        Raises:
            UsageError: The server could not listen there (one line).
        """
        import foxglove
        from foxglove.websocket import ServerListener

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._subscribed = threading.Event()
        self._channels: dict[str, Any] = {}
        sink = self

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                sink._subscribed.set()

        try:
            self._server = foxglove.start_server(
                name="hil",
                host=host,
                port=port,
                context=self._context,
                server_listener=_Listener(),
                supported_encodings=[_MESSAGE_ENCODING],
            )
        except Exception as exc:  # the SDK raises its own error type for a bind failure
            raise UsageError(f"--foxglove {host}:{port}: cannot serve there: {exc}") from None
        self.port: int = self._server.port
        for topic, typename in (channels or {}).items():
            self._channel(topic, typename)

    def _channel(self, topic: str, typename: str) -> Any:
        channel = self._channels.get(topic)
        if channel is None:
            from hil.msgs.typestore import msgdef

            schema = self._foxglove.Schema(
                name=typename, encoding=_SCHEMA_ENCODING, data=msgdef(typename).encode()
            )
            channel = self._foxglove.Channel(
                topic, schema=schema, message_encoding=_MESSAGE_ENCODING, context=self._context
            )
            self._channels[topic] = channel
        return channel

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Wait until a client subscribes to any channel, at most ``timeout_s``."""
        return self._subscribed.wait(timeout_s)

    def write_message(
        self, topic: str, typename: str, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Send one CDR message to the clients subscribed to its topic.

        Args:
            topic: The topic.
            typename: Its message type (its schema on first use).
            data: CDR with the encapsulation header, as in the recording.
            log_time_ns: Its log time, as in the recording.
            publish_time_ns: Its publish time (the protocol carries one time).
        """
        self._channel(topic, typename).log(data, log_time=log_time_ns)

    def close(self, linger_s: float = 0.0) -> None:
        """Stop serving, after ``linger_s`` for what is on its way to the clients."""
        if linger_s > 0:
            time.sleep(linger_s)
        self._server.stop()

    def __enter__(self) -> FoxgloveSink:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close(linger_s=0.2 if kind is None else 0.0)


class TeeSink:
    """Writes each message to several sinks (a recording and a live view)."""

    def __init__(self, sinks: Iterable[Any]) -> None:
        """Args: sinks: Objects with `write_message`, in the order written."""
        self._sinks = [s for s in sinks if s is not None]

    def write_message(
        self, topic: str, typename: str, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Write one message to every sink."""
        for sink in self._sinks:
            sink.write_message(topic, typename, data, log_time_ns, publish_time_ns)


@contextlib.contextmanager
def live_view(
    spec: str, wait_s: float, prog: str, channels: Mapping[str, str]
) -> Iterator[FoxgloveSink]:
    """The live view of ``--foxglove SPEC``, said on stderr, closed on leaving.

    It advertises ``channels`` before the run, so that a client can subscribe before
    the first message, and waits up to ``wait_s`` (``--foxglove-wait``) for one.

    Args:
        spec: ``--foxglove``'s value (`endpoint`).
        wait_s: How long to wait for a subscriber (0: not at all).
        prog: The command, for the lines on stderr (``hil land``).
        channels: ``{topic: type}`` to advertise.

    Yields:
        The sink, serving.
    """
    host, port = endpoint(spec)
    with FoxgloveSink(host, port, channels=channels) as live:
        print(f"{prog}: Foxglove live view on ws://{host}:{live.port}", file=sys.stderr, flush=True)
        if wait_s > 0 and not live.wait_for_subscriber(wait_s):
            print(f"{prog}: no Foxglove client subscribed within {wait_s:g} s", file=sys.stderr)
        yield live
