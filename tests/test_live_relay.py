"""hil/live_relay.py: the live view's relay changes the handshake's name and the end's close.

The end-to-end tests, with the real Foxglove client, are in tests/test_live.py; these
check the two rewrites on bytes, whatever the reads' boundaries.
"""

import itertools
import struct
import threading

from hypothesis import given
from hypothesis import strategies as st

from hil.live_relay import (
    CLOSE_REASON,
    OLD_SUBPROTOCOL,
    SUBPROTOCOL,
    _ServerFrames,
    close_frame,
    frame_head,
    rewrite_request,
)


def _frame(opcode: int, payload: bytes) -> bytes:
    """An unmasked (server) frame, with each of the three length forms."""
    n = len(payload)
    if n < 126:
        head = bytes([0x80 | opcode, n])
    elif n < 65536:
        head = bytes([0x80 | opcode, 126]) + struct.pack("!H", n)
    else:
        head = bytes([0x80 | opcode, 127]) + struct.pack("!Q", n)
    return head + payload


_frames = st.lists(
    st.one_of(
        st.tuples(st.sampled_from([1, 2]), st.binary(max_size=300)),
        st.tuples(st.just(2), st.integers(65_536, 70_000).map(lambda n: b"\x08" * n)),
        st.tuples(st.just(9), st.binary(max_size=125)),  # a ping: a control frame kept
    ),
    max_size=8,
)


def _walk(stream: bytes, cuts: list[int], ending: bool) -> bytes:
    flag = threading.Event()
    if ending:
        flag.set()
    walker = _ServerFrames(flag)
    bounds = sorted({min(c, len(stream)) for c in cuts} | {0, len(stream)})
    out = b""
    for a, b in itertools.pairwise(bounds):
        out += b"".join(bytes(p) for p in walker.feed(stream[a:b]))
    return out


@given(frames=_frames, cuts=st.lists(st.integers(0, 200_000), max_size=12), ending=st.booleans())
def test_the_server_stream_passes_unchanged_but_for_the_codeless_close_at_the_end(
    frames, cuts, ending
):
    # Payloads full of 0x88 bytes (a close frame's first byte) must not be read as frames.
    body = b"".join(_frame(op, p) for op, p in frames)
    coded = _frame(8, struct.pack("!H", 1011) + b"server error")
    # A close with a code passes as it is; a code-less one becomes 1000 once the run ends.
    assert _walk(body + coded, cuts, ending) == body + coded
    bare = _frame(8, b"")
    expected = close_frame(1000, CLOSE_REASON) if ending else bare
    assert _walk(body + bare, cuts, ending) == body + expected


def test_the_close_frame_the_client_gets_reads_1000_run_ended():
    frame = close_frame(1000, CLOSE_REASON)
    opcode, head_len, length = frame_head(memoryview(frame))
    assert (opcode, head_len, length) == (8, 2, 2 + len(CLOSE_REASON))
    assert struct.unpack("!H", frame[2:4]) == (1000,)
    assert frame[4:].decode() == "run ended"


def _request(*offers: str) -> bytes:
    lines = [
        "GET / HTTP/1.1",
        "Host: 127.0.0.1:8765",
        "Upgrade: websocket",
        "Connection: Upgrade",
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==",
        "Sec-WebSocket-Version: 13",
        *(f"Sec-WebSocket-Protocol: {o}" for o in offers),
    ]
    return ("\r\n".join(lines) + "\r\n\r\n").encode()


def test_a_client_offering_only_the_old_name_is_offered_to_the_sdk_under_its_name():
    head, renamed = rewrite_request(_request(OLD_SUBPROTOCOL))
    assert renamed
    assert head == _request(SUBPROTOCOL)
    # Any case of the header's name, several names in one header.
    head, renamed = rewrite_request(
        _request(f"x.other, {OLD_SUBPROTOCOL}").replace(b"Sec-WebSocket", b"sec-websocket")
    )
    assert renamed
    assert head.endswith(f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n".encode())


def test_a_client_offering_the_sdk_name_or_neither_goes_on_as_it_came():
    for offers in [(SUBPROTOCOL,), (OLD_SUBPROTOCOL, SUBPROTOCOL), ("foxglove.websocket.v2",), ()]:
        request = _request(*offers)
        assert rewrite_request(request) == (request, False)


def _read_all(sock) -> bytes:
    out = b""
    while data := sock.recv(65536):
        out += data
    return out


def test_the_relay_carries_a_handshake_answered_alone_then_the_frames_and_the_end():
    import socket

    from hil.live_relay import Relay

    upstream = socket.create_server(("127.0.0.1", 0))
    answer = (
        "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Accept: s3pPLMBiTxaQ9kYGzzhZRbK+xOo=\r\n"
        f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
    ).encode()
    hello, got = _frame(1, b'{"op":"serverInfo"}'), {}

    def sdk():  # a server that answers the upgrade in one write and its frames later
        conn, _ = upstream.accept()
        got["request"] = conn.recv(65536)
        conn.sendall(answer)
        threading.Event().wait(0.2)  # the relay reads the answer alone
        relay.ending.set()
        conn.sendall(hello + _frame(8, b""))
        got["reply"] = conn.recv(65536)  # the client's close, passed up
        conn.close()

    relay = Relay("127.0.0.1", 0, upstream.getsockname()[1])
    thread = threading.Thread(target=sdk)
    thread.start()
    client = socket.create_connection(("127.0.0.1", relay.port))
    client.sendall(_request(OLD_SUBPROTOCOL))
    head = b""
    while b"\r\n\r\n" not in head:
        head += client.recv(1)
    masked_close = bytes([0x88, 0x82]) + bytes(4) + struct.pack("!H", 1000)
    client.sendall(masked_close)
    rest = _read_all(client)
    thread.join(5)
    relay.stop()
    assert got["request"] == _request(SUBPROTOCOL)
    assert head == answer.replace(SUBPROTOCOL.encode(), OLD_SUBPROTOCOL.encode())
    assert rest == hello + close_frame(1000, CLOSE_REASON)
    assert got["reply"] == masked_close
