"""What a publisher sent after the recording's last message is counted, not lost unseen.

A sequence gap shows a loss only when a later message arrives; messages sent after
the recorder stopped hearing (its publisher's session closed with them in flight, or
the recording stopped first) show only against the publisher's own count
(`hil.bus.transport.Publisher.sent_report`, `hil.bus.record.missed_at_end`).
"""

from __future__ import annotations

import time

from hil.bus import ZenohConfig, ZenohTransport
from hil.bus.record import LiveRecorder, missed_at_end
from hil.msgs import DETECTION, encode, header, new

from ..adapters.node_helpers import listening_peer

TOPIC = "/hil/detection"


def _detection(n: int) -> bytes:
    return encode(new(DETECTION, header=header(n, "camera"), frame_seq=n, found=True), DETECTION)


def test_messages_sent_after_the_recording_stopped_are_counted_against_the_publisher(tmp_path):
    with listening_peer("test_publisher") as (bus, port):
        config = ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"])
        with ZenohTransport(config, node="recorder") as rbus:
            rec = LiveRecorder(tmp_path / "tail.mcap", rbus)
            rec.start()
            pub = bus.publisher(TOPIC, DETECTION)
            assert pub.wait_matched(10.0)
            for i in range(12):
                pub.publish(_detection(i), i)
            deadline = time.monotonic() + 10.0
            while rec.message_count < 12 and time.monotonic() < deadline:
                time.sleep(0.01)
            summary = rec.close("caller")
        for i in range(12, 17):  # the recording has stopped: these five never reach it
            pub.publish(_detection(i), i)
        sent = bus.sent()
    assert (summary.messages, summary.lost) == (12, 0)  # no gap shows them
    assert [(s["topic"], s["sent"], s["last_seq"]) for s in sent] == [(TOPIC, 17, 17)]
    assert missed_at_end(summary, sent) == {TOPIC: 5}
    # A topic the recording never heard counts whole, unless it recorded a subset.
    other = {"topic": "/hil/other", "gid": "00" * 16, "sent": 3, "last_seq": 3}
    assert missed_at_end(summary, [*sent, other]) == {TOPIC: 5, "/hil/other": 3}
    assert missed_at_end(summary, [*sent, other], every_topic=False) == {TOPIC: 5}
