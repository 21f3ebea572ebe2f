"""Deterministic in-process delivery of `hil.bus.InProcessTransport`."""

from __future__ import annotations

import pytest

from hil.bus import InProcessTransport, LossCounter, TransportClosedError, topic_key
from hil.msgs import DETECTION, FLIGHT_CONTROL, decode, encode, header, new


def detection(seq: int) -> bytes:
    return encode(new(DETECTION, header=header(seq * 1000, "camera"), frame_seq=seq), DETECTION)


def test_a_subscriber_receives_every_message_in_publish_order_with_its_attachment():
    with InProcessTransport(gid_seed=1) as bus:
        got = []
        bus.subscribe("/hil/detection", DETECTION, got.append)
        pub = bus.publisher("/hil/detection", DETECTION)
        for seq in range(1, 11):
            pub.publish(detection(seq), seq * 1000)
    assert [decode(s.data, DETECTION).frame_seq for s in got] == list(range(1, 11))
    assert [s.attachment.seq for s in got] == list(range(1, 11))
    assert [s.attachment.timestamp_ns for s in got] == [seq * 1000 for seq in range(1, 11)]
    assert {s.attachment.gid for s in got} == {pub.gid}
    assert got[0].key == topic_key("/hil/detection", DETECTION)
    assert (got[0].topic, got[0].typename) == ("/hil/detection", DETECTION)


def test_the_same_seed_gives_the_same_gids():
    with InProcessTransport(gid_seed=7) as a, InProcessTransport(gid_seed=7) as b:
        assert a.publisher("/x", DETECTION).gid == b.publisher("/x", DETECTION).gid
    with InProcessTransport() as c, InProcessTransport() as d:
        assert c.publisher("/x", DETECTION).gid != d.publisher("/x", DETECTION).gid


def test_a_subscriber_for_one_type_does_not_see_another_type_on_the_topic():
    with InProcessTransport() as bus:
        typed, untyped = [], []
        bus.subscribe("/t", DETECTION, typed.append)
        bus.subscribe("/t", None, untyped.append)
        bus.publisher("/t", DETECTION).publish(detection(1), 1)
        bus.publisher("/t", FLIGHT_CONTROL).publish(encode(new(FLIGHT_CONTROL), FLIGHT_CONTROL), 2)
    assert [s.typename for s in typed] == [DETECTION]
    assert [s.typename for s in untyped] == [DETECTION, FLIGHT_CONTROL]


def test_a_message_published_from_a_callback_reaches_every_subscriber_after_the_current_one():
    order = []
    with InProcessTransport() as bus:
        relay = bus.publisher("/relay", DETECTION)
        source = bus.publisher("/src", DETECTION)

        def forward(sample):
            order.append(("forward", sample.topic, sample.attachment.seq))
            relay.publish(sample.data, sample.attachment.timestamp_ns)

        bus.subscribe("/src", DETECTION, forward)
        bus.subscribe("/src", None, lambda s: order.append(("watch", s.topic, s.attachment.seq)))
        bus.subscribe("/relay", None, lambda s: order.append(("relay", s.topic, s.attachment.seq)))
        source.publish(detection(1), 1)
        source.publish(detection(2), 2)
    assert order == [
        ("forward", "/src", 1),
        ("watch", "/src", 1),
        ("relay", "/relay", 1),
        ("forward", "/src", 2),
        ("watch", "/src", 2),
        ("relay", "/relay", 2),
    ]


def test_a_callback_error_propagates_to_the_publisher():
    with InProcessTransport() as bus:

        def broken(sample):
            raise ValueError("boom")

        bus.subscribe("/x", DETECTION, broken)
        pub = bus.publisher("/x", DETECTION)
        with pytest.raises(ValueError, match="boom"):
            pub.publish(detection(1), 1)
        # The transport is still usable afterwards.
        got = []
        bus.subscribe("/y", DETECTION, got.append)
        bus.publisher("/y", DETECTION).publish(detection(2), 2)
        assert len(got) == 1


def test_a_skipped_sequence_number_is_counted_as_lost():
    counter = LossCounter()
    with InProcessTransport() as bus:
        bus.subscribe("/x", DETECTION, lambda s: counter.observe(s.attachment))
        pub = bus.publisher("/x", DETECTION)
        pub.publish(detection(1), 1)
        pub.skip(2)
        pub.publish(detection(4), 4)
    assert counter.lost_total == 2


def test_matched_says_whether_a_subscriber_exists():
    with InProcessTransport() as bus:
        pub = bus.publisher("/x", DETECTION)
        assert not pub.matched()
        sub = bus.subscribe("/x", None, lambda s: None)
        assert pub.wait_matched(0.1)
        sub.close()
        assert not pub.matched()


def test_a_closed_subscription_receives_nothing_more():
    with InProcessTransport() as bus:
        got = []
        sub = bus.subscribe("/x", DETECTION, got.append)
        pub = bus.publisher("/x", DETECTION)
        pub.publish(detection(1), 1)
        sub.close()
        pub.publish(detection(2), 2)
    assert len(got) == 1


def test_publishing_after_close_is_an_error():
    bus = InProcessTransport()
    pub = bus.publisher("/x", DETECTION)
    bus.close()
    bus.close()
    with pytest.raises(TransportClosedError, match="publisher /x is closed"):
        pub.publish(detection(1), 1)
    with pytest.raises(TransportClosedError):
        bus.publisher("/x", DETECTION)
