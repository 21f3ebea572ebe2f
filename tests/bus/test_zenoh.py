"""Real Zenoh on loopback: `hil.bus.ZenohTransport` between sessions and processes."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading
import time

import pytest

from hil.bus import (
    Attachment,
    LossCounter,
    SessionError,
    TransportClosedError,
    ZenohConfig,
    ZenohTransport,
    entity_token,
    free_loopback_port,
    liveliness_pattern,
    topic_key,
)
from hil.msgs import COMPRESSED_IMAGE, DETECTION, decode, encode, header, new

TOPIC = "/hil/detection"

#: Upper bound on any wait in these tests, so a broken network fails, never hangs.
WAIT_S = 10.0


def open_listener(**kwargs) -> tuple[ZenohTransport, int]:
    """Open a peer listening on a free loopback port (retrying if the port was taken)."""
    for _ in range(5):
        port = free_loopback_port()
        try:
            return ZenohTransport(ZenohConfig.loopback(port), **kwargs), port
        except SessionError:
            continue
    raise RuntimeError("no free loopback port after 5 tries")


def connect_to(port: int, **kwargs) -> ZenohTransport:
    """Open a peer that listens on any loopback port and connects to ``port``."""
    return ZenohTransport(ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"]), **kwargs)


class Collector:
    """A thread-safe callback that keeps samples and signals when enough arrived."""

    def __init__(self, expected: int) -> None:
        self.expected = expected
        self.samples = []
        self._lock = threading.Lock()
        self._done = threading.Event()

    def __call__(self, sample) -> None:
        with self._lock:
            self.samples.append(sample)
            if len(self.samples) >= self.expected:
                self._done.set()

    def wait(self, timeout_s: float = WAIT_S) -> bool:
        return self._done.wait(timeout_s)


def wait_until(predicate, timeout_s: float = WAIT_S) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return True


@pytest.fixture
def zenoh_pair():
    """Two peers in this process: ``(listener, connector, port)``; both closed after."""
    listener, port = open_listener(node="listener")
    try:
        connector = connect_to(port, node="connector")
    except BaseException:
        listener.close()
        raise
    yield listener, connector, port
    connector.close()
    listener.close()


def detection(seq: int) -> bytes:
    msg = new(DETECTION, header=header(seq * 1_000_000, "camera"), frame_seq=seq, found=True)
    return encode(msg, DETECTION)


def test_two_sessions_exchange_200_messages_in_order_with_nothing_lost(zenoh_pair):
    listener, connector, _ = zenoh_pair
    got = Collector(200)
    sub = listener.subscribe(TOPIC, DETECTION, got)
    pub = connector.publisher(TOPIC, DETECTION)
    assert pub.wait_matched(WAIT_S), "the publisher never saw the subscriber"
    for seq in range(1, 201):
        pub.publish(detection(seq), seq * 1_000_000)
    assert got.wait(), f"only {len(got.samples)} of 200 samples arrived"

    counter = LossCounter(from_first=True)
    for sample in got.samples:
        counter.observe(sample.attachment)
    assert [decode(s.data, DETECTION).frame_seq for s in got.samples] == list(range(1, 201))
    assert [s.attachment.seq for s in got.samples] == list(range(1, 201))
    assert [s.attachment.timestamp_ns for s in got.samples] == [
        n * 1_000_000 for n in range(1, 201)
    ]
    assert {s.attachment.gid for s in got.samples} == {pub.gid}
    assert {s.key for s in got.samples} == {topic_key(TOPIC, DETECTION)}
    assert {(s.topic, s.typename) for s in got.samples} == {(TOPIC, DETECTION)}
    assert (counter.lost_total, counter.duplicates_total, counter.reordered_total) == (0, 0, 0)
    assert (sub.errors, sub.bad_attachments, sub.skipped) == (0, 0, 0)


def test_deliberately_skipped_sequence_numbers_are_counted_as_lost(zenoh_pair):
    listener, connector, _ = zenoh_pair
    got = Collector(4)
    listener.subscribe(TOPIC, DETECTION, got)
    pub = connector.publisher(TOPIC, DETECTION)
    assert pub.wait_matched(WAIT_S)
    pub.publish(detection(1), 1)  # seq 1
    pub.put(detection(4), Attachment(4, 4, pub.gid))  # 2 and 3 never sent
    assert pub.next_seq == 2  # put() leaves the counter alone
    pub.skip(10 - pub.next_seq)  # 5..9 never sent either
    pub.publish(detection(10), 10)  # seq 10
    pub.publish(detection(11), 11)
    assert got.wait()
    counter = LossCounter(from_first=True)
    for sample in got.samples:
        counter.observe(sample.attachment)
    assert [s.attachment.seq for s in got.samples] == [1, 4, 10, 11]
    assert counter.lost_total == 2 + 5


def test_an_untyped_subscription_receives_every_type_on_the_topic(zenoh_pair):
    listener, connector, _ = zenoh_pair
    got = Collector(2)
    sub = listener.subscribe("/camera/image/compressed", None, got)
    assert sub.key == "0/camera/image/compressed/*/*"
    image = connector.publisher("/camera/image/compressed", COMPRESSED_IMAGE)
    other = connector.publisher("/camera/image/compressed", DETECTION)
    assert image.wait_matched(WAIT_S)
    assert other.wait_matched(WAIT_S)
    image.publish(encode(new(COMPRESSED_IMAGE, format="jpeg"), COMPRESSED_IMAGE), 1)
    other.publish(detection(1), 2)
    assert got.wait()
    assert sorted(s.typename for s in got.samples) == sorted([COMPRESSED_IMAGE, DETECTION])


def test_a_sample_without_attachment_is_still_delivered_and_counted(zenoh_pair):
    listener, connector, _ = zenoh_pair
    got = Collector(1)
    sub = listener.subscribe(TOPIC, DETECTION, got)
    pub = connector.publisher(TOPIC, DETECTION)  # only to wait for the route
    assert pub.wait_matched(WAIT_S)
    connector.session.put(topic_key(TOPIC, DETECTION), detection(1))
    assert got.wait()
    assert got.samples[0].attachment is None
    assert sub.bad_attachments == 1


def test_a_raising_callback_is_counted_and_the_subscription_goes_on(zenoh_pair):
    listener, connector, _ = zenoh_pair
    calls = Collector(3)

    def flaky(sample):
        calls(sample)
        if sample.attachment.seq == 2:
            raise ValueError("boom")

    sub = listener.subscribe(TOPIC, DETECTION, flaky)
    pub = connector.publisher(TOPIC, DETECTION)
    assert pub.wait_matched(WAIT_S)
    for seq in (1, 2, 3):
        pub.publish(detection(seq), seq)
    assert calls.wait()
    assert wait_until(lambda: sub.errors == 1)


def test_liveliness_tokens_announce_nodes_publishers_and_subscriptions(zenoh_pair):
    listener, connector, _ = zenoh_pair
    listener.subscribe(TOPIC, DETECTION, lambda s: None)
    connector.publisher(TOPIC, DETECTION)
    assert listener.wait_for_nodes(["listener", "connector"], WAIT_S)
    assert not listener.wait_for_nodes(["nobody"], 0.2)

    expected = entity_token("MP", connector.zid, "connector", TOPIC, DETECTION, eid=1)
    pattern = liveliness_pattern(0, "MP", "connector")

    def tokens():
        return {str(r.ok.key_expr) for r in listener.session.liveliness().get(pattern, timeout=1)}

    assert wait_until(lambda: expected in tokens())


def test_a_closed_transport_refuses_to_publish_and_closes_twice_quietly():
    transport, _ = open_listener()
    pub = transport.publisher(TOPIC, DETECTION)
    transport.close()
    transport.close()
    assert pub.closed
    with pytest.raises(TransportClosedError):
        pub.publish(detection(1), 1)
    with pytest.raises(TransportClosedError):
        transport.subscribe(TOPIC, DETECTION, lambda s: None)


CHILD = textwrap.dedent(
    """
    import sys
    from hil.bus import ZenohConfig, ZenohTransport
    from hil.msgs import DETECTION, encode, header, new

    port, count = int(sys.argv[1]), int(sys.argv[2])
    config = ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"])
    with ZenohTransport(config, node="child") as bus:
        pub = bus.publisher("/hil/detection", DETECTION)
        if not pub.wait_matched(10.0):
            sys.exit(3)
        for seq in range(1, count + 1):
            msg = new(DETECTION, header=header(seq, "camera"), frame_seq=seq)
            pub.publish(encode(msg, DETECTION), seq)
        print(pub.gid.hex(), flush=True)
        # Stay until the parent has everything (it closes our stdin).
        sys.stdin.read()
    """
)


def test_a_separate_process_publishes_to_this_one_over_loopback():
    listener, port = open_listener(node="parent")
    try:
        got = Collector(50)
        listener.subscribe(TOPIC, DETECTION, got)
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(port), "50"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            arrived = got.wait(30.0)
            out, err = child.communicate(input="", timeout=30.0)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait(5.0)
        assert child.returncode == 0, err
        assert arrived, f"only {len(got.samples)} of 50 samples arrived"
        counter = LossCounter(from_first=True)
        for sample in got.samples:
            counter.observe(sample.attachment)
        assert [decode(s.data, DETECTION).frame_seq for s in got.samples] == list(range(1, 51))
        assert {s.attachment.gid.hex() for s in got.samples} == {out.strip()}
        assert counter.lost_total == 0
    finally:
        listener.close()


def test_a_connector_started_before_its_listener_still_gets_through():
    # Peers retry their connect endpoints, so start order does not matter.
    port = free_loopback_port()
    early = connect_to(port, node="early")
    try:
        late = ZenohTransport(ZenohConfig.loopback(port), node="late")
        try:
            got = Collector(1)
            late.subscribe(TOPIC, DETECTION, got)
            pub = early.publisher(TOPIC, DETECTION)
            assert pub.wait_matched(WAIT_S)
            pub.publish(detection(1), 1)
            assert got.wait()
        finally:
            late.close()
    finally:
        early.close()
