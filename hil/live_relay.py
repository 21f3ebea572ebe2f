"""The live view's front door: a WebSocket relay in front of foxglove-sdk's server.

foxglove-sdk 0.30 has two gaps that no setting closes: its handshake accepts only
the subprotocol ``foxglove.sdk.v1`` (a client offering only the protocol's older
name ``foxglove.websocket.v1``, older Lichtblick or roslibjs-based ones, gets HTTP
400), and when it stops it sends a close frame without a status code (a client
reads 1005). `Relay` listens where the user asked, and for each client opens a
loopback TCP connection to the SDK's server and copies the bytes both ways. It
changes only two things, never a message: in the handshake it offers the SDK
``foxglove.sdk.v1`` for a client that offered only ``foxglove.websocket.v1`` (and
answers that client with its own name: the messages are the same), and a close
frame from the SDK without a code reaches the client as 1000 "run ended" once the
run is ending (`Relay.ending`). The WebSocket frames are parsed (headers only) in
the server-to-client direction, to find the close frame; the client's frames are
copied as they come.

The relay runs as a process of its own (`main`, ``python -m hil.live_relay``, started
by `hil.live.FoxgloveSink`): in the run's process its threads would wait on the run's
interpreter lock for every read of a raw frame, and a loaded machine then holds the
live view behind the run. It names its port on stdout; a line ``end`` on stdin
marks the run's end (answered ``ending``); end of stdin stops it.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import sys
import threading
from collections.abc import Callable

__all__ = [
    "CLOSE_REASON",
    "OLD_SUBPROTOCOL",
    "SUBPROTOCOL",
    "Relay",
    "close_frame",
    "frame_head",
    "main",
    "rewrite_request",
]

#: The subprotocol foxglove-sdk's server speaks (and the only one it accepts).
SUBPROTOCOL = "foxglove.sdk.v1"
#: The protocol's older name (its specification's), the same messages.
OLD_SUBPROTOCOL = "foxglove.websocket.v1"
#: The close frame's reason when the run ends (status 1000, normal closure).
CLOSE_REASON = "run ended"

_HEADER = b"sec-websocket-protocol:"
#: The most an HTTP upgrade request or answer may take (a browser's is < 2 KiB).
_MAX_HANDSHAKE = 16 * 1024
_CHUNK = 256 * 1024
_OP_CLOSE = 0x8


def rewrite_request(request: bytes) -> tuple[bytes, bool]:
    """A client's upgrade request, offering the SDK its subprotocol name if needed.

    Args:
        request: The HTTP request's head, up to and including the blank line.

    Returns:
        The head to forward, and whether it was rewritten (the client offered
        ``foxglove.websocket.v1`` and not ``foxglove.sdk.v1``). Anything else is
        forwarded as it came, for the SDK to accept or refuse.
    """
    lines = request.split(b"\r\n")
    offered = [
        p.strip()
        for line in lines
        if line.lower().startswith(_HEADER)
        for p in line[len(_HEADER) :].decode("latin-1").split(",")
    ]
    if SUBPROTOCOL in offered or OLD_SUBPROTOCOL not in offered:
        return request, False
    kept = [line for line in lines if not line.lower().startswith(_HEADER)]
    # The head ends with b"\r\n\r\n": the last two split parts are empty.
    kept.insert(len(kept) - 2, b"Sec-WebSocket-Protocol: " + SUBPROTOCOL.encode())
    return b"\r\n".join(kept), True


def _rewrite_answer(answer: bytes) -> bytes:
    """The SDK's 101 answer naming the old subprotocol, for a client that offered it."""
    lines = answer.split(b"\r\n")
    out = [
        b"Sec-WebSocket-Protocol: " + OLD_SUBPROTOCOL.encode()
        if line.lower().startswith(_HEADER)
        else line
        for line in lines
    ]
    return b"\r\n".join(out)


def close_frame(code: int, reason: str) -> bytes:
    """An unmasked (server-to-client) close frame with a status code and a reason."""
    payload = struct.pack("!H", code) + reason.encode()[:123]
    return bytes([0x80 | _OP_CLOSE, len(payload)]) + payload


def _read_head(sock: socket.socket) -> tuple[bytes, bytes]:
    """An HTTP head (to the blank line) and whatever came after it; b"" on EOF or excess."""
    buf = b""
    while b"\r\n\r\n" not in buf:
        if len(buf) > _MAX_HANDSHAKE:
            return b"", b""
        data = sock.recv(4096)
        if not data:
            return b"", b""
        buf += data
    end = buf.index(b"\r\n\r\n") + 4
    return buf[:end], buf[end:]


class _ServerFrames:
    """Walks the server-to-client byte stream frame by frame, holding back a close frame.

    Each chunk in is returned out unchanged, except a close frame without a status
    code while the run is ending, which becomes `close_frame` (1000, `CLOSE_REASON`).
    """

    def __init__(self, ending: threading.Event) -> None:
        self._ending = ending
        self._pending = b""  # a frame header (or a close frame) not yet whole
        self._left = 0  # payload bytes of the current data frame still to pass

    def feed(self, data: bytes) -> list[memoryview]:
        """The bytes to pass on for ``data``, as slices of it (no copy of a payload)."""
        if self._left >= len(data) and not self._pending:  # inside a frame: the common case
            self._left -= len(data)
            return [memoryview(data)]
        out: list[memoryview] = []
        view = memoryview(self._pending + data) if self._pending else memoryview(data)
        self._pending = b""
        i, n = 0, len(view)
        while i < n:
            if self._left:
                step = min(self._left, n - i)
                out.append(view[i : i + step])
                self._left -= step
                i += step
                continue
            head = frame_head(view[i:])
            if head is None:  # the header is cut between two reads
                self._pending = view[i:].tobytes()
                break
            opcode, head_len, length = head
            if opcode != _OP_CLOSE:
                out.append(view[i : i + head_len])
                self._left = length
                i += head_len
                continue
            if n - i < head_len + length:  # a control frame is short: wait for all of it
                self._pending = view[i:].tobytes()
                break
            frame = view[i : i + head_len + length]
            if length == 0 and self._ending.is_set():
                frame = memoryview(close_frame(1000, CLOSE_REASON))
            out.append(frame)
            i += head_len + length
        return out


def frame_head(buf: memoryview) -> tuple[int, int, int] | None:
    """``(opcode, header length, payload length)`` of the frame at ``buf``'s start."""
    if len(buf) < 2:
        return None
    opcode, size = buf[0] & 0x0F, buf[1] & 0x7F
    masked = 4 if buf[1] & 0x80 else 0
    if size == 126:
        if len(buf) < 4:
            return None
        return opcode, 4 + masked, int.from_bytes(buf[2:4], "big")
    if size == 127:
        if len(buf) < 10:
            return None
        return opcode, 10 + masked, int.from_bytes(buf[2:10], "big")
    return opcode, 2 + masked, size


class Relay:
    """Listens for Foxglove clients and relays each to the SDK's server on loopback.

    Attributes:
        port: The port it listens on (the one picked, when asked for 0).
        ending: Set when the run ends: the SDK's code-less close then goes out as 1000.
    """

    def __init__(self, host: str, port: int, upstream_port: int) -> None:
        """Listen on ``host:port`` (0: a free port); relay to ``127.0.0.1:upstream_port``.

        Raises:
            OSError: It cannot listen there.
        """
        info = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
        family, _, _, _, address = info[0]
        self._listener = socket.socket(family, socket.SOCK_STREAM)
        try:
            self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listener.bind(address)
            self._listener.listen(16)
        except OSError:
            self._listener.close()
            raise
        self.port: int = self._listener.getsockname()[1]
        self.ending = threading.Event()
        self._upstream = ("127.0.0.1", upstream_port)
        self._threads: list[threading.Thread] = []
        self._sockets: list[socket.socket] = []
        self._lock = threading.Lock()
        self._stopped = False
        self._accepter = threading.Thread(target=self._accept, name="hil-live-relay", daemon=True)
        self._accepter.start()

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self._listener.accept()
            except OSError:
                return  # closed by `stop`
            self._spawn(self._serve, client)

    def _spawn(self, target: Callable[..., None], *args: object) -> None:
        thread = threading.Thread(target=target, args=args, daemon=True)
        with self._lock:
            self._threads.append(thread)
        thread.start()

    def _serve(self, client: socket.socket) -> None:
        """One client: the handshake, then the two directions until both have ended."""
        server: socket.socket | None = None
        try:
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            head, rest = _read_head(client)
            if not head:
                return
            head, renamed = rewrite_request(head)
            server = socket.create_connection(self._upstream, timeout=10)
            server.settimeout(None)
            server.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                if self._stopped:
                    return
                self._sockets += [client, server]
            server.sendall(head + rest)
            answer, after = _read_head(server)
            if not answer:
                return
            if renamed and answer.split(b" ", 2)[1:2] == [b"101"]:
                answer = _rewrite_answer(answer)
            frames = _ServerFrames(self.ending)
            client.sendall(answer)
            upward = threading.Thread(target=_copy, args=(client, server), daemon=True)
            upward.start()
            data = after  # frames that came in the same read as the answer (or none)
            while True:
                for piece in frames.feed(data):
                    client.sendall(piece)
                if not (data := server.recv(_CHUNK)):
                    break
            _shut(client)
            upward.join(5.0)
        except OSError:
            pass  # a client gone mid-frame: nothing to tell it
        finally:
            for sock in (client, server):
                if sock is not None:
                    sock.close()

    def stop(self, timeout_s: float = 2.0) -> None:
        """Stop listening; wait up to ``timeout_s`` for the connections to end, then cut them."""
        with self._lock:
            self._stopped = True
            threads = list(self._threads)
        with contextlib.suppress(OSError):
            self._listener.shutdown(socket.SHUT_RDWR)
        self._listener.close()
        self._accepter.join(timeout_s)
        for thread in threads:
            thread.join(timeout_s)
        with self._lock:
            for sock in self._sockets:
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)


def _copy(src: socket.socket, dst: socket.socket) -> None:
    """Client to server: the bytes as they come, then half-close."""
    with contextlib.suppress(OSError):
        while data := src.recv(_CHUNK):
            dst.sendall(data)
    _shut(dst)


def _shut(sock: socket.socket) -> None:
    with contextlib.suppress(OSError):
        sock.shutdown(socket.SHUT_WR)


def main(argv: list[str] | None = None) -> int:
    """``python -m hil.live_relay HOST PORT UPSTREAM_PORT``: relay until stdin ends.

    Prints the port it listens on (or ``error: REASON`` and exits 2 when it cannot
    listen there), answers ``ending`` to a line ``end`` (the run is ending: set
    `Relay.ending`), and stops at the end of stdin (the parent gone or done).
    """
    host, port, upstream = argv if argv is not None else sys.argv[1:]
    try:
        relay = Relay(host, int(port), int(upstream))
    except OSError as exc:
        print(f"error: {exc.strerror or exc}", flush=True)
        return 2
    print(relay.port, flush=True)
    for line in sys.stdin:
        if line.strip() == "end":
            relay.ending.set()
            print("ending", flush=True)
    relay.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
