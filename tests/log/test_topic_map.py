"""Topic maps: loading TOML, defaults, and checking them against a log."""

from __future__ import annotations

import pickle

import pytest

from hil import topics
from hil.log import McapWriter, TopicMap, TopicMapError, check_topic_map, load_topic_map, open_log
from hil.msgs import IMAGE, UAV_STATE, encode, new


def test_the_default_map_is_hils_own_topic_names():
    tm = load_topic_map(None)
    assert tm == TopicMap()
    assert tm.camera == topics.CAMERA_IMAGE
    assert tm.telemetry == topics.UAV_STATE
    assert tm.explicit == frozenset()
    assert tm.profile == "mavic-air-live"
    assert tm.estimate == topics.TARGET_ESTIMATE


def test_a_map_file_sets_roles_and_the_camera_profile(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(
        '[topics]\ncamera = "/dji/camera"\ntelemetry = "/dji/state"\n'
        '[camera]\nprofile = "mavic-air-live"\n'
    )
    tm = load_topic_map(path)
    assert (tm.camera, tm.telemetry, tm.detection) == (
        "/dji/camera",
        "/dji/state",
        topics.DETECTION,
    )
    assert tm.camera_profile == "mavic-air-live"
    assert tm.explicit == {"camera", "telemetry"}
    assert tm.source == str(path)


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('[topics]\ncamra = "/x"\n', "topics.camra"),
        ("[topics]\ncamera = 3\n", "topics.camera"),
        ('[camera]\nprofile = "gopro"\n', "camera.profile"),
        ('[cams]\nx = "/x"\n', "cams"),
        ("[topics\n", "(file)"),
    ],
)
def test_a_bad_map_file_is_a_one_line_error_naming_file_and_key(tmp_path, text, key):
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(TopicMapError) as info:
        load_topic_map(path)
    assert info.value.key == key
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    assert pickle.loads(pickle.dumps(info.value)).key == key


def test_a_map_naming_a_missing_topic_lists_the_topics_the_log_has(corpus):
    tm = load_topic_map(corpus["topic_map_missing"])
    with open_log(corpus["good"]) as r, pytest.raises(TopicMapError) as info:
        check_topic_map(tm, r)
    message = str(info.value)
    assert info.value.key == "topics.camera"
    assert "/dji/camera/compressed" in message
    assert str(corpus["topic_map_missing"]) in message
    assert "/camera/image/compressed (sensor_msgs/msg/CompressedImage)" in message
    assert "\n" not in message


def test_a_log_without_a_camera_topic_fails_the_default_map(corpus):
    with open_log(corpus["stamps"]) as r, pytest.raises(TopicMapError, match=r"topics\.camera"):
        check_topic_map(TopicMap(), r)


def test_the_default_map_passes_on_our_own_log_and_optional_roles_may_be_absent(corpus):
    with open_log(corpus["good"]) as r:
        assert check_topic_map(TopicMap(), r) == TopicMap()  # no gimbal topic: fine


def test_a_raw_image_camera_is_allowed_and_found_without_a_map(tmp_path):
    path = tmp_path / "raw.mcap"
    with McapWriter(path) as w:
        w.write_message(
            "/camera/image",
            IMAGE,
            encode(new(IMAGE, height=1, width=1, step=3, encoding="bgr8", data=b"abc"), IMAGE),
            0,
            0,
        )
        w.write_message("/uav/state", UAV_STATE, encode(new(UAV_STATE), UAV_STATE), 0, 0)
        w.write_message("/dji/camera", IMAGE, encode(new(IMAGE), IMAGE), 0, 0)
    with open_log(path) as r:
        assert TopicMap().camera_topic(r) == "/camera/image"
        assert check_topic_map(TopicMap(), r).camera == "/camera/image"
        explicit = TopicMap(camera="/dji/camera", explicit=frozenset({"camera"}))
        assert check_topic_map(explicit, r).camera == "/dji/camera"


def test_a_topic_of_the_wrong_type_is_refused(corpus):
    tm = TopicMap(camera="/hil/detection", explicit=frozenset({"camera"}))
    with open_log(corpus["good"]) as r, pytest.raises(TopicMapError, match="type hil_msgs"):
        check_topic_map(tm, r)
