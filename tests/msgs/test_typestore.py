"""The typestore, schema text, type hashes and DDS names of `hil.msgs.typestore`."""

from __future__ import annotations

import re

import pytest
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg
from rosbags.typesys import get_typestore as rosbags_typestore

import hil.msgs
from hil.msgs import (
    CAMERA_INFO,
    CLOCK,
    COMPRESSED_IMAGE,
    DETECTION,
    FLIGHT_CONTROL,
    FOXGLOVE_TYPES,
    HIL_TYPES,
    IMAGE,
    IMAGE_ANNOTATIONS,
    POINTS_ANNOTATION,
    STAGE_TIMING,
    TARGET_ESTIMATE,
    UAV_STATE,
    UnknownTypeError,
    dds_type_name,
    get_typestore,
    has_type,
    msgdef,
    rihs01,
    typename_from_dds,
)

# Published by ROS 2 Jazzy (share/<pkg>/msg/<Type>.json, `ros2 topic info -v`).
JAZZY_STRING_RIHS01 = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
JAZZY_COMPRESSED_IMAGE_RIHS01 = (
    "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a"
)

RIHS01 = re.compile(r"^RIHS01_[0-9a-f]{64}$")
ALL_OURS = (*HIL_TYPES, *FOXGLOVE_TYPES)

EXPECTED_FIELDS = {
    DETECTION: ["header", "frame_seq", "found", "xmin", "ymin", "xmax", "ymax", "confidence"],
    TARGET_ESTIMATE: [
        "header",
        "frame_seq",
        "valid",
        "theta_deg",
        "phi_deg",
        "omega_deg",
        "d1_m",
        "d2_m",
        "h_m",
        "platform_speed_mps",
    ],
    UAV_STATE: [
        "header",
        "frame_seq",
        "position",
        "velocity",
        "yaw_deg",
        "gimbal_pitch_deg",
        "altitude_m",
        "flying",
        "landed",
        "hovering_timeout",
        "land_requested",
    ],
    STAGE_TIMING: ["header", "frame_seq", "capture_ns", "stage", "start_ns", "duration_ns"],
    IMAGE_ANNOTATIONS: ["circles", "points", "texts"],
}


def test_the_typestore_is_built_once() -> None:
    assert get_typestore() is get_typestore()


@pytest.mark.parametrize("typename", [*ALL_OURS, COMPRESSED_IMAGE, CAMERA_INFO, IMAGE, CLOCK])
def test_every_type_hil_uses_is_registered(typename: str) -> None:
    assert has_type(typename)
    assert typename in get_typestore().types


def test_an_unregistered_type_is_not_known() -> None:
    assert not has_type("hil_msgs/msg/Nope")


@pytest.mark.parametrize(("typename", "fields"), EXPECTED_FIELDS.items())
def test_message_fields_are_in_the_documented_order(typename: str, fields: list[str]) -> None:
    assert [name for name, _ in get_typestore().fielddefs[typename][1]] == fields


@pytest.mark.parametrize("typename", HIL_TYPES)
def test_every_hil_type_starts_with_a_header_and_the_frame_sequence(typename: str) -> None:
    fields = get_typestore().fielddefs[typename][1]
    assert fields[0] == ("header", fields[0][1])
    assert fields[0][1][1] == "std_msgs/msg/Header"
    assert fields[1][0] == "frame_seq"
    assert fields[1][1][1] == ("uint64", 0)


def test_hil_types_use_float64_for_every_real_value() -> None:
    store = get_typestore()
    for typename in HIL_TYPES:
        for name, desc in store.fielddefs[typename][1]:
            if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                desc = desc[1][0]
            if desc[0] == Nodetype.BASE:
                assert desc[1][0] not in ("float32", "float128"), f"{typename}.{name}"


def test_points_annotation_keeps_foxglove_type_constants() -> None:
    cls = get_typestore().types[POINTS_ANNOTATION]
    assert (cls.UNKNOWN, cls.POINTS, cls.LINE_LOOP, cls.LINE_STRIP, cls.LINE_LIST) == (
        0,
        1,
        2,
        3,
        4,
    )


# --- RIHS01 ---------------------------------------------------------------------------


@pytest.mark.parametrize("typename", [*ALL_OURS, COMPRESSED_IMAGE, CAMERA_INFO, CLOCK])
def test_rihs01_is_the_prefix_and_64_hex_digits(typename: str) -> None:
    assert RIHS01.match(rihs01(typename))


def test_rihs01_of_compressed_image_equals_what_rosbags_computes() -> None:
    jazzy = rosbags_typestore(Stores.ROS2_JAZZY)
    assert rihs01(COMPRESSED_IMAGE) == jazzy.hash_rihs01(COMPRESSED_IMAGE)


def test_rihs01_of_standard_types_equals_the_hashes_jazzy_publishes() -> None:
    assert rihs01("std_msgs/msg/String") == JAZZY_STRING_RIHS01
    assert rihs01(COMPRESSED_IMAGE) == JAZZY_COMPRESSED_IMAGE_RIHS01


def test_rihs01_differs_between_hil_types() -> None:
    assert len({rihs01(typename) for typename in ALL_OURS}) == len(ALL_OURS)


# --- msgdef ---------------------------------------------------------------------------


def test_msgdef_lists_the_fields_then_each_dependency() -> None:
    text = msgdef(DETECTION)
    assert text.startswith("std_msgs/Header header\nuint64 frame_seq\nbool found\n")
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
    assert "\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n" in text


def test_msgdef_keeps_the_enum_constants() -> None:
    assert "uint8 PHASE_LANDED=6" in msgdef(FLIGHT_CONTROL)


@pytest.mark.parametrize("typename", [*ALL_OURS, COMPRESSED_IMAGE, CAMERA_INFO])
def test_msgdef_parses_back_to_the_same_type_hash(typename: str) -> None:
    # What a reader of our MCAP schema records does: parse the text, register, hash.
    fresh = rosbags_typestore(Stores.EMPTY)
    fresh.register(get_types_from_msg(msgdef(typename), typename))
    assert fresh.hash_rihs01(typename) == rihs01(typename)


# --- DDS type names -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("typename", "dds"),
    [
        (COMPRESSED_IMAGE, "sensor_msgs::msg::dds_::CompressedImage_"),
        (CLOCK, "rosgraph_msgs::msg::dds_::Clock_"),
        (DETECTION, "hil_msgs::msg::dds_::Detection_"),
        (IMAGE_ANNOTATIONS, "foxglove_msgs::msg::dds_::ImageAnnotations_"),
    ],
)
def test_dds_type_name_follows_rmw_zenoh(typename: str, dds: str) -> None:
    assert dds_type_name(typename) == dds
    assert typename_from_dds(dds) == typename


@pytest.mark.parametrize(
    "dds", ["sensor_msgs::msg::CompressedImage", "nope::msg::dds_::Nope_", "std_msgs/msg/Header"]
)
def test_typename_from_dds_refuses_what_is_not_a_registered_dds_name(dds: str) -> None:
    with pytest.raises(UnknownTypeError):
        typename_from_dds(dds)


@pytest.mark.parametrize("call", [msgdef, rihs01, dds_type_name])
def test_an_unknown_type_raises_unknown_type_error(call: object) -> None:
    assert callable(call)
    with pytest.raises(UnknownTypeError) as info:
        call("hil_msgs/msg/Nope")
    assert info.value.typename == "hil_msgs/msg/Nope"


def test_the_package_exports_a_sorted_all() -> None:
    names = hil.msgs.__all__
    assert names == sorted(names, key=lambda n: (not n.isupper(), n))
    assert all(hasattr(hil.msgs, name) for name in names)
