"""What does the live view's relay (hil/live_relay.py) add to each message's trip?

One `hil.live.FoxgloveSink` serves one channel; two minimal WebSocket clients
subscribe to it, one straight to the foxglove-sdk server's loopback port, one
through the relay at the port a user is given. Each message is logged once and
reaches both; per client, the latency is its arrival time minus the time it was
logged (one clock, one process). The figure: the median and 95th percentile of
each, and the relay's added median, for small messages (a state, 1 KiB) and
raw-frame-sized ones (640x480 bgr8, 0.9 MB) at 30 Hz.

Run: ``python tools/bench_live_relay.py [--messages 300]``.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import socket
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.live import FoxgloveSink
from hil.live_relay import frame_head

TOPIC, TYPE = "/bench", "std_msgs/msg/String"


class _Client:
    """A bare Foxglove client: subscribes to the first channel, stamps each message."""

    def __init__(self, port: int, count: int) -> None:
        self.arrived = [0.0] * count
        self.subscribed = threading.Event()
        self._sock = socket.create_connection(("127.0.0.1", port))
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        key = base64.b64encode(os.urandom(16)).decode()
        self._sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n"
            ).encode()
        )
        self._buf = b""
        while b"\r\n\r\n" not in self._buf:
            self._buf += self._sock.recv(4096)
        self._buf = self._buf[self._buf.index(b"\r\n\r\n") + 4 :]
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _frame(self) -> tuple[int, bytes] | None:
        while True:
            head = frame_head(memoryview(self._buf))
            if head is not None and len(self._buf) >= head[1] + head[2]:
                opcode, hl, n = head
                payload, self._buf = self._buf[hl : hl + n], self._buf[hl + n :]
                return opcode, payload
            data = self._sock.recv(1 << 20)
            if not data:
                return None
            self._buf += data

    def _read(self) -> None:
        while (frame := self._frame()) is not None:
            opcode, payload = frame
            now = time.perf_counter()
            if opcode == 1 and json.loads(payload).get("op") == "advertise":
                channel = json.loads(payload)["channels"][0]["id"]
                sub = {"op": "subscribe", "subscriptions": [{"id": 1, "channelId": channel}]}
                text = json.dumps(sub).encode()
                # A client's frame is masked; a zero key leaves the payload as it is.
                self._sock.sendall(bytes([0x81, 0x80 | len(text)]) + bytes(4) + text)
                self.subscribed.set()
            elif opcode == 2 and payload[0] == 1:  # message data: op, sub id, time, payload
                seq = int.from_bytes(payload[13:21], "little")
                self.arrived[seq] = now
            elif opcode == 8:
                return


def _run(count: int, size: int, period_s: float) -> tuple[list[float], list[float]]:
    with FoxgloveSink("127.0.0.1", 0, channels={TOPIC: TYPE}) as sink:
        direct = _Client(sink._server.port, count)  # the SDK's own port, no relay
        relayed = _Client(sink.port, count)
        for c in (direct, relayed):
            c.subscribed.wait(10)
        time.sleep(0.3)  # both subscriptions reach the server
        sent = [0.0] * count
        body = bytes(size - 8)
        for seq in range(count):
            sent[seq] = time.perf_counter()
            sink.write_message(TOPIC, TYPE, seq.to_bytes(8, "little") + body, seq, seq)
            time.sleep(period_s)
        time.sleep(0.5)
    return (
        [(a - s) * 1e3 for a, s in zip(direct.arrived, sent, strict=True) if a],
        [(a - s) * 1e3 for a, s in zip(relayed.arrived, sent, strict=True) if a],
    )


def main() -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--messages", type=int, default=300, metavar="N")
    args = parser.parse_args()
    print(reference_figure())
    for label, size in (("1 KiB", 1024), ("0.9 MB frame", 640 * 480 * 3)):
        direct, relayed = _run(args.messages, size, 1 / 30)

        def figs(ms: list[float]) -> str:
            p95 = statistics.quantiles(ms, n=20)[-1]
            return f"median {statistics.median(ms):.3f} ms, p95 {p95:.3f} ms ({len(ms)} got)"

        added = statistics.median(relayed) - statistics.median(direct)
        print(f"{label} at 30 Hz: direct {figs(direct)}; relayed {figs(relayed)}")
        print(f"{label}: the relay adds {added:.3f} ms a message (median)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
