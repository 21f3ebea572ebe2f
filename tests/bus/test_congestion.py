"""A slow subscriber and the camera's QoS, measured on real Zenoh sessions on loopback.

A camera-like publisher (raw 1280x720 bgr8 frames, 2.7 MB, and a camera info beside
each, 30 a second) with the catalog's policy (`hil.node_specs.congestion`), one fast
subscriber (a `ZenohTransport` subscription, as the runner's) and one deliberately
slow one: a callback that sleeps on Zenoh's own network thread (``indirect=False``),
so its link backs up as a recorder's does when its receive cannot keep up (TLS on a
loaded machine). hil's own subscriptions hand samples to a Python thread instead; a
callback that merely sleeps there does not back the link up.

Live, the camera drops on the slow link: the camera keeps its rate, the slow
subscriber loses frames and `hil.bus.lost` counts each. The fast subscriber gets
every frame its own link can take: Zenoh drops a frame on any link whose queue has
no room for its next fragment within ``max_wait_before_drop_fragments`` (50 ms), which
a starved CPU can cause (measured on a loaded 2-core machine: 1 of 30 once, 1 of 450
in a longer run), so the bound is "all but `FAST_BOUND`", each loss counted, never
the slow link's dozens.
In lockstep (and before this policy, everywhere) the camera blocks: the slow
subscriber gets everything and holds the camera to its own pace.
"""

from __future__ import annotations

import threading
import time

import zenoh

from hil import topics
from hil.bus import (
    LossCounter,
    ZenohConfig,
    ZenohTransport,
    decode_attachment,
    topic_key,
)
from hil.node_specs import congestion
from tests.bus.test_zenoh import WAIT_S, Collector, open_listener

FRAMES = 30
FPS = 30.0
#: The slow subscriber's time per frame: 10 frames a second, a third of the camera's.
SLOW_S = 0.1
RAW = bytes(4) + bytes(1280 * 720 * 3)  # an encapsulation header and a bgr8 frame's size
INFO = bytes(4) + bytes(400)
#: The frames the fast link may lose to a starved CPU (see above), out of `FRAMES`.
FAST_BOUND = 2
IMAGE_TYPE = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
INFO_TYPE = topics.TOPIC_TYPES[topics.CAMERA_INFO]


class SlowSubscriber:
    """A raw Zenoh session whose callback sleeps on the network thread per frame."""

    def __init__(self, port: int) -> None:
        config = ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"])
        self.session = zenoh.open(config.to_zenoh())
        self.images = LossCounter(from_first=True)
        self.infos = LossCounter(from_first=True)
        self._lock = threading.Lock()
        self._subs = [
            self.session.declare_subscriber(
                topic_key(topic, typename),
                zenoh.handlers.Callback(self._on(counter, sleep), indirect=False),
            )
            for topic, typename, counter, sleep in (
                (topics.CAMERA_IMAGE_RAW, IMAGE_TYPE, self.images, SLOW_S),
                (topics.CAMERA_INFO, INFO_TYPE, self.infos, 0.0),
            )
        ]

    def _on(self, counter: LossCounter, sleep: float):
        def callback(sample: zenoh.Sample) -> None:
            attachment = decode_attachment(sample.attachment.to_bytes())
            with self._lock:
                counter.observe(attachment)
            time.sleep(sleep)

        return callback

    def close(self) -> None:
        self.session.close()


def run_camera(*, lockstep: bool) -> dict[str, object]:
    """Publish `FRAMES` frames at `FPS` to a fast and a slow subscriber; what each got."""
    camera, port = open_listener(node="virtual_camera")
    fast = ZenohTransport(ZenohConfig.loopback(0, connect=[f"tcp/127.0.0.1:{port}"]))
    slow = SlowSubscriber(port)
    try:
        images, infos = Collector(FRAMES), Collector(FRAMES)
        fast.subscribe(topics.CAMERA_IMAGE_RAW, IMAGE_TYPE, images)
        fast.subscribe(topics.CAMERA_INFO, INFO_TYPE, infos)
        pubs = [
            camera.publisher(t, ty, congestion=congestion("virtual_camera", t, lockstep=lockstep))
            for t, ty in ((topics.CAMERA_IMAGE_RAW, IMAGE_TYPE), (topics.CAMERA_INFO, INFO_TYPE))
        ]
        for pub in pubs:
            assert pub.wait_matched(WAIT_S)
        time.sleep(0.5)  # both subscribers' declarations reach the camera's session
        start = time.monotonic()
        for n in range(FRAMES):
            for pub, cdr in zip(pubs, (RAW, INFO), strict=True):
                pub.publish(cdr, n)
            time.sleep(max(0.0, start + (n + 1) / FPS - time.monotonic()))
        elapsed = time.monotonic() - start
        images.wait(WAIT_S)
        infos.wait(WAIT_S)
        time.sleep(1.0)  # the slow subscriber takes what its link still holds
        return {
            "elapsed": elapsed,
            "congestion": [pub.congestion for pub in pubs],
            "fast": (len(images.samples), len(infos.samples)),
            "slow": slow.images.stats(pubs[0].gid),
            "slow_info": slow.infos.stats(pubs[1].gid),
        }
    finally:
        slow.close()
        fast.close()
        camera.close()


def test_the_catalog_drops_only_the_live_camera() -> None:
    """Live: the camera's frames and camera info drop; all else, and lockstep, block."""
    for topic in (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW, topics.CAMERA_INFO):
        assert congestion("virtual_camera", topic, lockstep=False) == "drop"
        assert congestion("virtual_camera", topic, lockstep=True) == "block"
    for node, topic in (
        ("virtual_camera", topics.CLOCK_ACK),
        ("jetson_runner", topics.FLIGHT_CONTROL),
        ("dji_bridge", topics.UAV_STATE),
        ("dji_bridge", topics.TOUCHDOWN),
        ("hil_up", topics.CLOCK),
        ("someone_else", topics.CAMERA_IMAGE_RAW),
    ):
        assert congestion(node, topic, lockstep=False) == "block", (node, topic)


def test_a_slow_subscriber_loses_live_frames_and_never_holds_the_camera() -> None:
    got = run_camera(lockstep=False)
    assert got["congestion"] == ["drop", "drop"]
    # The camera kept its rate: 30 frames in about 1 s, not the slow subscriber's 3 s.
    assert got["elapsed"] < FRAMES / FPS + 0.5, got
    assert min(got["fast"]) >= FRAMES - FAST_BOUND, got
    slow = got["slow"]
    # The slow link lost frames, and every one is counted: a gap, or missed at the end.
    missed_at_end = FRAMES - slow.last_seq
    assert slow.lost + missed_at_end > FAST_BOUND, got
    assert slow.received + slow.lost + missed_at_end == FRAMES, got
    assert slow.duplicates == 0


def test_in_lockstep_the_camera_blocks_and_the_slow_subscriber_gets_everything() -> None:
    got = run_camera(lockstep=True)
    assert got["congestion"] == ["block", "block"]
    assert got["fast"] == (FRAMES, FRAMES), got
    assert (got["slow"].received, got["slow"].lost) == (FRAMES, 0), got
    # ... at the slow subscriber's pace, which held the camera back.
    assert got["elapsed"] > 2 * FRAMES / FPS, got
