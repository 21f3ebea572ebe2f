"""The recorder writes every stream of a run, decodable, with the frame's lineage."""

import dataclasses

import pytest

from hil import topics
from hil.core.camera import MAVIC_AIR_LIVE
from hil.land import run_landing
from hil.msgs.cdr import decode, stamp_ns
from hil.outputs import Digest
from hil.record import PLATFORM_TRUTH, LandingRecorder
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import load_scenario


class ListSink:
    def __init__(self):
        self.items = []

    def write_message(self, topic, typename, data, log_time_ns, publish_time_ns):
        self.items.append((topic, typename, data, log_time_ns, publish_time_ns))


@pytest.fixture(scope="module", params=[0, 80], ids=["raw", "jpeg"])
def recording(request):
    scenario = dataclasses.replace(
        load_scenario("static"), timeout_s=1.5, render=RenderOptions(jpeg_quality=request.param)
    )
    sink = ListSink()
    recorder = LandingRecorder(sink, MAVIC_AIR_LIVE)
    result = run_landing(scenario, 2, on_frame=recorder.record)
    return request.param, result, sink.items


def test_every_processed_frame_records_each_stream_once(recording):
    quality, result, items = recording
    camera = topics.CAMERA_IMAGE if quality else topics.CAMERA_IMAGE_RAW
    counts = {}
    for topic, *_ in items:
        counts[topic] = counts.get(topic, 0) + 1
    expected = {
        camera,
        topics.CAMERA_INFO,
        topics.UAV_STATE,
        topics.DETECTION,
        topics.TARGET_ESTIMATE,
        topics.FLIGHT_CONTROL,
        topics.GIMBAL_ROTATION,
        topics.STAGE_TIMING,
        topics.IMAGE_ANNOTATIONS,
        PLATFORM_TRUTH,
    }
    assert set(counts) == expected
    assert all(n == result.frames_processed for n in counts.values())


def test_recorded_messages_decode_and_carry_the_frame_stamp_and_sequence(recording):
    _, _, items = recording
    frames = {}
    for topic, typename, data, log_ns, pub_ns in items:
        msg = decode(data, typename)
        assert log_ns >= pub_ns >= 0
        if topic == topics.UAV_STATE:
            frames[stamp_ns(msg.header)] = msg.frame_seq
    for topic, typename, data, _, _ in items:
        if topic in (topics.DETECTION, topics.FLIGHT_CONTROL):
            msg = decode(data, typename)
            assert frames[stamp_ns(msg.header)] == msg.frame_seq


def test_recorded_outputs_are_the_digested_bytes(recording):
    _, result, items = recording
    digest = Digest()
    for topic, _, data, _, _ in items:
        if topic in topics.DIGEST_TOPICS:
            digest.update(data)
    assert digest.hexdigest() == result.digest


def test_camera_info_holds_the_profile_intrinsics(recording):
    _, _, items = recording
    _, typename, data, _, _ = next(i for i in items if i[0] == topics.CAMERA_INFO)
    info = decode(data, typename)
    assert (info.width, info.height) == (1280, 720)
    assert info.k[0] == pytest.approx(MAVIC_AIR_LIVE.fx)
    assert info.k[2] == pytest.approx(640.0)


def test_annotations_box_the_detection(recording):
    _, _, items = recording
    dets = [decode(d, t) for top, t, d, _, _ in items if top == topics.DETECTION]
    anns = [decode(d, t) for top, t, d, _, _ in items if top == topics.IMAGE_ANNOTATIONS]
    for det, ann in zip(dets, anns, strict=True):
        assert len(ann.points) == int(det.found)
        if det.found:
            xs = [p.x for p in ann.points[0].points]
            assert min(xs) == det.xmin
            assert max(xs) == det.xmax
