"""A live view of a run in Foxglove (``--foxglove [HOST:PORT]``).

The recording's channels go over the Foxglove WebSocket protocol, served by the
``foxglove-sdk`` package (not a server of hil's own) behind a byte relay
(`hil.live_relay`) that accepts either name of the protocol and ends each
connection with a close code. `FoxgloveSink` is a
`hil.record.MessageSink`: whatever a run would write to its MCAP recording (the same
topics, ``ros2msg`` schemas and ``cdr`` messages, the same log times) it also hands
to every connected client as it happens. It only reads what the run produces, so a
run served live has the digest of the same run unserved. Loopback (127.0.0.1:8765)
unless told otherwise.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any

from hil import topics
from hil.errors import UsageError
from hil.live_relay import OLD_SUBPROTOCOL, SUBPROTOCOL

__all__ = [
    "DEFAULT_ENDPOINT",
    "OLD_SUBPROTOCOL",
    "SUBPROTOCOL",
    "FoxgloveSink",
    "Pacer",
    "TeeSink",
    "add_foxglove_arguments",
    "check_foxglove_options",
    "compressed_view",
    "endpoint",
    "live_view",
    "watch_rate",
]

#: ``--foxglove`` with no value: Foxglove's own default port, on loopback only.
DEFAULT_ENDPOINT = "127.0.0.1:8765"

_SCHEMA_ENCODING = "ros2msg"
_MESSAGE_ENCODING = "cdr"
#: The SDK's server logs under this name (pyo3-log: Rust's module path, dotted).
_SDK_SERVER_LOGGER = "foxglove.websocket.server"
#: The JPEG quality of the compressed view of a raw frame (a view, never recorded).
_VIEW_JPEG_QUALITY = 80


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
    Beside each message it sends the protocol's ``time`` op (capability ``time``):
    the newest log time written, the run's own clock, so Foxglove's timeline follows
    the simulation, not the viewer's host. A raw frame (`topics.CAMERA_IMAGE_RAW`)
    is also sent as a JPEG on `topics.CAMERA_IMAGE` (the layout's Image panel),
    unless the run sends compressed frames itself. Closing unadvertises every
    channel before the server stops; each client then gets a close frame with
    status 1000 ("run ended"). The SDK's server listens on a free loopback port;
    clients connect through `hil.live_relay`'s relay (a process) at ``host:port``.

    Attributes:
        port: The port it listens on (the one picked, when asked for 0).
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        channels: Mapping[str, str] | None = None,
        rate: float | None = None,
        prog: str = "hil",
    ) -> None:
        """Start serving.

        Args:
            host: The address to listen on.
            port: The port (0: a free one).
            channels: ``{topic: type}`` to advertise at once, before any message, so a
                client can subscribe before the run starts (`wait_for_subscriber`).
            rate: Pace the messages at this multiple of real time by their log
                times (`Pacer`); None sends each as it is written.
            prog: The command, for the line said when a client's handshake is refused.

        Raises:
            UsageError: The server could not listen there (one line).
        """
        import foxglove
        from foxglove.websocket import Capability, ServerListener

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._subscribed = threading.Event()
        self._channels: dict[str, Any] = {}
        self._pacer = Pacer(rate) if rate else None
        self._clock_ns = -1
        self._compressed_seen = False
        self._refusals = _RefusalNotice(prog)
        sink = self

        class _Listener(ServerListener):
            def on_subscribe(self, client: Any, channel: Any) -> None:
                sink._subscribed.set()

        try:
            self._server = foxglove.start_server(
                name="hil",
                host="127.0.0.1",
                port=0,
                context=self._context,
                capabilities=[Capability.Time],
                server_listener=_Listener(),
                supported_encodings=[_MESSAGE_ENCODING],
            )
        except Exception as exc:  # the SDK raises its own error type for a bind failure
            self._refusals.remove()
            raise UsageError(f"--foxglove: cannot start the Foxglove server: {exc}") from None
        self._relay = _start_relay(host, port, self._server.port)
        answer = self._relay_line()
        if not answer.isdigit():
            self._server.stop()
            self._refusals.remove()
            self._relay.wait(5)
            reason = answer.removeprefix("error: ") or "the relay did not start"
            raise UsageError(f"--foxglove {host}:{port}: cannot serve there: {reason}")
        self.port: int = int(answer)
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

    def _relay_line(self) -> str:
        assert self._relay.stdout is not None
        return self._relay.stdout.readline().strip()

    def wait_for_subscriber(self, timeout_s: float) -> bool:
        """Wait until a client subscribes to any channel, at most ``timeout_s``."""
        return self._subscribed.wait(timeout_s)

    def write_message(
        self, topic: str, typename: str, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Send one CDR message to the clients subscribed to its topic.

        Under a ``rate`` it waits first until the message's log time is due on the
        wall clock; a newer log time is also sent as the server's time.

        Args:
            topic: The topic.
            typename: Its message type (its schema on first use).
            data: CDR with the encapsulation header, as in the recording.
            log_time_ns: Its log time, as in the recording.
            publish_time_ns: Its publish time (the protocol carries one time).
        """
        if self._pacer is not None:
            self._pacer.wait(log_time_ns)
        if log_time_ns > self._clock_ns:
            self._clock_ns = log_time_ns
            self._server.broadcast_time(log_time_ns)
        self._channel(topic, typename).log(data, log_time=log_time_ns)
        if topic == topics.CAMERA_IMAGE:
            self._compressed_seen = True
        elif topic == topics.CAMERA_IMAGE_RAW and not self._compressed_seen:
            view = self._channel(topics.CAMERA_IMAGE, topics.TOPIC_TYPES[topics.CAMERA_IMAGE])
            if view.has_sinks():  # encoded only while someone watches
                view.log(compressed_view(data), log_time=log_time_ns)

    def close(self, linger_s: float = 0.0) -> None:
        """Unadvertise every channel, then stop serving.

        Args:
            linger_s: How long to wait first for what is on its way to the clients.
        """
        if linger_s > 0:
            time.sleep(linger_s)
        for channel in self._channels.values():
            channel.close()  # the clients get an unadvertise for each
        self._channels.clear()
        if linger_s > 0:
            time.sleep(min(linger_s, 0.1))
        assert self._relay.stdin is not None
        with contextlib.suppress(OSError):  # the relay's code-less closes go out as 1000
            self._relay.stdin.write("end\n")
            self._relay.stdin.flush()
            self._relay_line()  # "ending": set before the SDK sends its closes
        self._server.stop()
        with contextlib.suppress(OSError):
            self._relay.stdin.close()  # the relay stops when its connections have ended
        try:
            self._relay.wait(5)
        except subprocess.TimeoutExpired:
            self._relay.kill()
            self._relay.wait()
        self._refusals.remove()

    def __enter__(self) -> FoxgloveSink:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close(linger_s=0.2 if kind is None else 0.0)


def _start_relay(host: str, port: int, upstream_port: int) -> subprocess.Popen[str]:
    """`hil.live_relay` as a process of its own, importing hil from where this one did."""
    import hil

    env = dict(os.environ)
    root = str(Path(hil.__file__).resolve().parents[1])
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [root, env.get("PYTHONPATH")]))
    # -S: no site-packages scan (the relay needs the standard library only), 110 ms to
    # its port against 190 ms with it on a loaded 2-core machine.
    cmd = [sys.executable, "-S", "-m", "hil.live_relay", host, str(port), str(upstream_port)]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env)


class Pacer:
    """Holds a stream of log times to a multiple of real time (``--rate``).

    The first time seen is due at once; each later one when as much wall time has
    passed, divided by the rate. A time older than the newest seen waits for nothing.
    """

    def __init__(self, rate: float) -> None:
        """Args: rate: The multiple of real time (> 0)."""
        if not rate > 0:
            raise ValueError(f"rate must be > 0, found {rate!r}")
        self.rate = rate
        self._origin: tuple[int, float] | None = None

    def wait(self, t_ns: int) -> None:
        """Sleep until ``t_ns`` (a log time, ns) is due on the wall clock."""
        if self._origin is None:
            self._origin = (t_ns, time.perf_counter())
            return
        t0, wall0 = self._origin
        delay = wall0 + (t_ns - t0) / 1e9 / self.rate - time.perf_counter()
        if delay > 0:
            time.sleep(delay)


def compressed_view(data: bytes) -> bytes:
    """A raw ``sensor_msgs/msg/Image`` (bgr8, CDR) as a JPEG ``CompressedImage`` (CDR).

    The same header: the view is the frame, for a viewer that shows compressed
    frames only. It never reaches the pipeline or a recording.
    """
    import numpy as np

    from hil.msgs.cdr import decode, encode, new
    from hil.sim.codec import encode_frame

    raw = decode(data, topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW])
    h, w = int(raw.height), int(raw.width)
    pixels = np.frombuffer(bytes(raw.data), dtype=np.uint8)
    image = pixels.reshape(h, int(raw.step))[:, : 3 * w].reshape(h, w, 3)
    if raw.encoding == "rgb8":
        image = image[:, :, ::-1]
    fmt, jpeg = encode_frame(np.ascontiguousarray(image), _VIEW_JPEG_QUALITY)
    typename = topics.TOPIC_TYPES[topics.CAMERA_IMAGE]
    return encode(new(typename, header=raw.header, format=fmt, data=jpeg), typename)


class _RefusalNotice(logging.Filter):
    """Says, once per command, why a client's WebSocket handshake was refused.

    The relay passes on ``foxglove.websocket.v1`` as ``foxglove.sdk.v1``; a client
    that offers neither (or no WebSocket upgrade at all) is refused by foxglove-sdk,
    which logs a bare "handshake failed", and the run goes on unwatched. This filter
    on the SDK's logger puts one line naming the cause in its place.
    """

    def __init__(self, prog: str) -> None:
        super().__init__()
        self.prog = prog
        self.refused = 0
        self._logger = logging.getLogger(_SDK_SERVER_LOGGER)
        self._logger.addFilter(self)

    def filter(self, record: logging.LogRecord) -> bool:
        if "handshake failed" not in record.getMessage():
            return True
        self.refused += 1
        if self.refused == 1:
            print(
                f"{self.prog}: a Foxglove client was refused at the WebSocket handshake: "
                f"this server speaks the subprotocols {SUBPROTOCOL} and {OLD_SUBPROTOCOL} "
                "only (see docs/live.md)",
                file=sys.stderr,
                flush=True,
            )
        return False

    def remove(self) -> None:
        self._logger.removeFilter(self)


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
    spec: str,
    wait_s: float,
    prog: str,
    channels: Mapping[str, str],
    rate: float | None = None,
) -> Iterator[FoxgloveSink]:
    """The live view of ``--foxglove SPEC``, said on stderr, closed on leaving.

    It advertises ``channels`` before the run, so that a client can subscribe before
    the first message, and waits up to ``wait_s`` (``--foxglove-wait``) for one.

    Args:
        spec: ``--foxglove``'s value (`endpoint`).
        wait_s: How long to wait for a subscriber (0: not at all).
        prog: The command, for the lines on stderr (``hil land``).
        channels: ``{topic: type}`` to advertise.
        rate: Pace the messages at this multiple of real time (`FoxgloveSink`).

    Yields:
        The sink, serving.
    """
    host, port = endpoint(spec)
    with FoxgloveSink(host, port, channels=channels, rate=rate, prog=prog) as live:
        paced = f", paced at {rate:g}x real time" if rate else ""
        print(
            f"{prog}: Foxglove live view on ws://{host}:{live.port}{paced}",
            file=sys.stderr,
            flush=True,
        )
        if wait_s > 0 and not live.wait_for_subscriber(wait_s):
            print(f"{prog}: no Foxglove client subscribed within {wait_s:g} s", file=sys.stderr)
        yield live


def watch_rate(rate: float | None, watched: bool) -> float | None:
    """The pace of a run from ``--rate`` (`hil.commands.options.add_rate_argument`).

    Args:
        rate: ``--rate``'s value: None when absent, 0 for as fast as it goes.
        watched: ``--foxglove`` is given: a live view plays at real time by default.

    Returns:
        The multiple of real time to pace at, or None for unpaced.
    """
    if rate is None:
        return 1.0 if watched else None
    return rate or None
