"""rmw_zenoh key expressions and liveliness tokens of `hil.bus.keys`."""

from __future__ import annotations

import pickle

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.bus import (
    BusError,
    KeyExprError,
    TopicNameError,
    entity_token,
    liveliness_pattern,
    node_token,
    parse_topic_key,
    topic_key,
    topic_pattern,
)
from hil.msgs import COMPRESSED_IMAGE, DETECTION, HIL_TYPES, UnknownTypeError, rihs01

# Jazzy's published hash of sensor_msgs/msg/CompressedImage (also pinned in tests/msgs).
COMPRESSED_IMAGE_HASH = "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a"

token = st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,11}", fullmatch=True)
topics = st.lists(token, min_size=1, max_size=5).map(lambda parts: "/" + "/".join(parts))


def test_the_key_of_compressed_image_is_the_one_worked_out_from_the_rmw_zenoh_design():
    assert topic_key("/camera/image/compressed", COMPRESSED_IMAGE) == (
        "0/camera/image/compressed/sensor_msgs::msg::dds_::CompressedImage_/"
        + COMPRESSED_IMAGE_HASH
    )


def test_the_key_of_a_hil_type_carries_its_dds_name_and_rihs01_hash():
    assert topic_key("/hil/detection", DETECTION, domain_id=42) == (
        f"42/hil/detection/hil_msgs::msg::dds_::Detection_/{rihs01(DETECTION)}"
    )


def test_a_topic_without_leading_slash_gets_the_same_key():
    assert topic_key("camera/image/compressed", COMPRESSED_IMAGE) == topic_key(
        "/camera/image/compressed", COMPRESSED_IMAGE
    )


def test_the_topic_pattern_matches_any_type_on_the_topic():
    assert topic_pattern("/camera/image/compressed") == "0/camera/image/compressed/*/*"
    assert topic_pattern("/uav/state", domain_id=7) == "7/uav/state/*/*"


def test_parsing_the_compressed_image_key_gives_back_its_parts():
    key = topic_key("/camera/image/compressed", COMPRESSED_IMAGE)
    domain_id, topic, typename, type_hash = parse_topic_key(key)
    assert (domain_id, topic, typename) == (0, "/camera/image/compressed", COMPRESSED_IMAGE)
    assert type_hash == COMPRESSED_IMAGE_HASH


@given(
    topic=topics,
    typename=st.sampled_from([COMPRESSED_IMAGE, *HIL_TYPES]),
    domain=st.integers(0, 232),
)
def test_parse_topic_key_inverts_topic_key(topic, typename, domain):
    parsed = parse_topic_key(topic_key(topic, typename, domain))
    assert parsed == (domain, topic, typename, rihs01(typename))
    assert parsed.topic == topic


def test_a_key_of_a_type_hil_does_not_know_still_parses():
    key = "0/chatter/std_msgs::msg::dds_::String_/TypeHashNotSupported"
    assert parse_topic_key(key) == (0, "/chatter", "std_msgs/msg/String", "TypeHashNotSupported")


@pytest.mark.parametrize(
    ("key", "problem"),
    [
        ("0/chatter/std_msgs::msg::dds_::String_", "at least 4 needed"),
        ("x/chatter/std_msgs::msg::dds_::String_/" + COMPRESSED_IMAGE_HASH, "domain id 'x'"),
        ("0/chatter/std_msgs/msg/String/" + COMPRESSED_IMAGE_HASH, "not a DDS type name"),
        ("0/chatter/std_msgs::msg::dds_::String_/RIHS01_ABC", "not RIHS01_"),
        ("0/9lives/std_msgs::msg::dds_::String_/" + COMPRESSED_IMAGE_HASH, "'9lives'"),
    ],
)
def test_a_malformed_key_is_a_one_line_key_expr_error_naming_the_problem(key, problem):
    with pytest.raises(KeyExprError) as info:
        parse_topic_key(key)
    assert problem in str(info.value)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, BusError)
    again = pickle.loads(pickle.dumps(info.value))
    assert str(again) == str(info.value)


@pytest.mark.parametrize("topic", ["", "/", "/camera//image", "/camera/", "/9x", "/a b", "~/x"])
def test_a_bad_topic_name_is_refused(topic):
    with pytest.raises(TopicNameError, match="bad topic name"):
        topic_key(topic, DETECTION)


def test_an_unknown_type_is_refused():
    with pytest.raises(UnknownTypeError):
        topic_key("/x", "hil_msgs/msg/Nope")


def test_a_negative_domain_is_refused():
    with pytest.raises(KeyExprError, match="non-negative"):
        topic_pattern("/x", domain_id=-1)


def test_the_node_token_mangles_the_root_namespace_and_enclave_to_percent():
    assert node_token("abc123", "jetson_runner") == "@ros2_lv/0/abc123/0/0/NN/%/%/jetson_runner"


def test_the_publisher_token_has_the_mangled_topic_type_hash_and_default_qos():
    assert entity_token("MP", "abc123", "camera", "/camera/image/compressed", COMPRESSED_IMAGE) == (
        "@ros2_lv/0/abc123/0/1/MP/%/%/camera/%camera%image%compressed/"
        f"sensor_msgs::msg::dds_::CompressedImage_/{COMPRESSED_IMAGE_HASH}/::,:,:,:,,"
    )


def test_a_token_in_a_namespace_mangles_every_slash():
    token = entity_token(
        "MS", "z", "runner", "/uav/state", DETECTION, namespace="/hil/bench", eid=3
    )
    assert token.startswith("@ros2_lv/0/z/0/3/MS/%/%hil%bench/runner/%uav%state/")


def test_an_unknown_entity_kind_is_refused():
    with pytest.raises(KeyExprError, match="entity kind"):
        entity_token("XX", "z", "n", "/t", DETECTION)


def test_the_liveliness_pattern_selects_one_kind_and_node():
    assert liveliness_pattern(0, "NN", "camera") == "@ros2_lv/0/*/*/*/NN/*/*/camera/**"
