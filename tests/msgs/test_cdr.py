"""CDR round trips, decode errors and message constructors of `hil.msgs.cdr`."""

from __future__ import annotations

import contextlib
import math
import pickle
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from rosbags.interfaces import Nodetype
from rosbags.typesys.base import normalize_fieldname

from hil.core.command import CoordinateSystem, GimbalMode, RollPitchMode, VerticalMode, YawMode
from hil.core.controller import Phase
from hil.errors import HilError
from hil.msgs import (
    CAMERA_INFO,
    CLOCK,
    COMPRESSED_IMAGE,
    DETECTION,
    ENCAPSULATION_CDR_LE,
    FLIGHT_CONTROL,
    GIMBAL_ROTATION,
    HEADER,
    HIL_TYPES,
    IMAGE,
    IMAGE_ANNOTATIONS,
    STAGE_TIMING,
    TIME,
    UAV_STATE,
    MessageDecodeError,
    MessageEncodeError,
    MsgError,
    UnknownTypeError,
    decode,
    encode,
    get_typestore,
    header,
    new,
    stamp_ns,
    time_msg,
    time_ns,
)

ROUND_TRIP_TYPES = (
    *HIL_TYPES,
    COMPRESSED_IMAGE,
    CAMERA_INFO,
    CLOCK,
    IMAGE,
    HEADER,
    IMAGE_ANNOTATIONS,
)

INT_RANGES = {
    "byte": (-(2**7), 2**7 - 1),
    "char": (0, 2**8 - 1),
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
NDTYPE = {"bool": np.bool_, "char": np.uint8}
TIME_RANGE_NS = (-(2**31) * 10**9, 2**31 * 10**9 - 1)

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# --- a strategy for a random message of any registered type ---------------------------


def base_values(basename: str, bound: int = 0) -> st.SearchStrategy[Any]:
    """Values of a ROS base type as rosbags holds them in a message."""
    if basename == "string":
        # CDR strings are NUL-terminated UTF-8: no NUL, no lone surrogates.
        text = st.text(st.characters(exclude_categories=("Cs",), exclude_characters="\x00"))
        return text.filter(lambda s: len(s.encode()) <= bound) if bound else text
    if basename == "bool":
        return st.booleans()
    if basename == "float32":
        return st.floats(width=32)
    if basename == "float64":
        return st.floats()
    low, high = INT_RANGES[basename]
    return st.integers(low, high)


def field_values(desc: Any) -> st.SearchStrategy[Any]:
    """Values of one field, walking its rosbags field description."""
    kind, arg = desc
    if kind == Nodetype.BASE:
        return base_values(*arg)
    if kind == Nodetype.NAME:
        return messages(arg)
    sub, count = arg
    fixed = kind == Nodetype.ARRAY
    if sub[0] == Nodetype.BASE and sub[1][0] != "string":
        dtype = np.dtype(NDTYPE.get(sub[1][0], sub[1][0]))
        shape: Any = count if fixed else st.integers(0, count or 40)
        return hnp.arrays(dtype, shape)
    if fixed:
        return st.lists(field_values(sub), min_size=count, max_size=count)
    return st.lists(field_values(sub), max_size=count or 3)


def messages(typename: str) -> st.SearchStrategy[Any]:
    """A random message of any type in hil's typestore."""
    store = get_typestore()
    fields = {
        normalize_fieldname(name): field_values(desc) for name, desc in store.fielddefs[typename][1]
    }
    return st.fixed_dictionaries(fields).map(lambda kwargs: store.types[typename](**kwargs))


def assert_same(got: Any, want: Any, path: str = "msg") -> None:
    """Compare two messages field by field; numpy arrays and NaN compare equal to themselves."""
    msgtype = getattr(type(want), "__msgtype__", None)
    if msgtype is not None:
        assert getattr(type(got), "__msgtype__", None) == msgtype, path
        for name, _ in get_typestore().fielddefs[msgtype][1]:
            attr = normalize_fieldname(name)
            assert_same(getattr(got, attr), getattr(want, attr), f"{path}.{attr}")
    elif isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray), path
        assert got.dtype == want.dtype, path
        assert np.array_equal(got, want, equal_nan=want.dtype.kind == "f"), path
    elif isinstance(want, list):
        assert isinstance(got, list), path
        assert len(got) == len(want), path
        for index, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_same(g, w, f"{path}[{index}]")
    elif isinstance(want, float) and math.isnan(want):
        assert isinstance(got, float), path
        assert math.isnan(got), path
    else:
        assert type(got) is type(want), path
        assert got == want, path


# --- round trips ----------------------------------------------------------------------


@pytest.mark.parametrize("typename", ROUND_TRIP_TYPES)
@FAST
@given(data=st.data())
def test_every_tested_type_round_trips_through_cdr(typename: str, data: st.DataObject) -> None:
    msg = data.draw(messages(typename))
    assert_same(decode(encode(msg, typename), typename), msg)


@pytest.mark.parametrize("typename", ROUND_TRIP_TYPES)
@FAST
@given(data=st.data())
def test_re_encoding_a_decoded_message_gives_the_same_bytes(
    typename: str, data: st.DataObject
) -> None:
    raw = encode(data.draw(messages(typename)), typename)
    assert encode(decode(raw, typename), typename) == raw


@pytest.mark.parametrize("typename", ROUND_TRIP_TYPES)
def test_encoding_writes_the_little_endian_encapsulation_header(typename: str) -> None:
    raw = encode(new(typename), typename)
    assert isinstance(raw, bytes)
    assert raw[:4] == bytes([0x00, 0x01, 0x00, 0x00]) == ENCAPSULATION_CDR_LE


def test_decoding_a_memoryview_copies_the_callers_buffer() -> None:
    msg = new(COMPRESSED_IMAGE, format="jpeg", data=b"\x01\x02\x03")
    buffer = bytearray(encode(msg, COMPRESSED_IMAGE))
    decoded = decode(memoryview(buffer), COMPRESSED_IMAGE)
    buffer[-3:] = b"\x00\x00\x00"  # a transport reusing its buffer
    assert decoded.data.tolist() == [1, 2, 3]


def test_big_endian_cdr_decodes_too() -> None:
    store = get_typestore()
    msg = new(DETECTION, header=header(5, "cam"), frame_seq=9, found=True, xmax=2.5)
    raw = bytes(store.serialize_cdr(msg, DETECTION, little_endian=False))
    assert raw[:2] == b"\x00\x00"
    assert_same(decode(raw, DETECTION), msg)


# --- decode errors --------------------------------------------------------------------


@pytest.mark.parametrize("typename", HIL_TYPES)
@settings(max_examples=10, deadline=None)
@given(data=st.data())
def test_every_truncation_of_a_message_is_a_decode_error(
    typename: str, data: st.DataObject
) -> None:
    raw = encode(data.draw(messages(typename)), typename)
    for size in range(len(raw)):
        with pytest.raises(MessageDecodeError):
            decode(raw[:size], typename)


@pytest.mark.parametrize("data", [b"", b"\x00", b"\x00\x01\x00"])
def test_bytes_shorter_than_the_header_are_a_decode_error(data: bytes) -> None:
    with pytest.raises(MessageDecodeError, match=r"expected at least the 4-byte") as info:
        decode(data, DETECTION)
    assert info.value.typename == DETECTION


def test_an_unknown_encapsulation_is_a_decode_error() -> None:
    raw = encode(new(DETECTION), DETECTION)
    with pytest.raises(MessageDecodeError, match=r"encapsulation header 00 07 00 00"):
        decode(b"\x00\x07" + raw[2:], DETECTION)


def test_trailing_garbage_is_a_decode_error() -> None:
    raw = encode(new(DETECTION), DETECTION)
    with pytest.raises(MessageDecodeError, match=r"left over"):
        decode(raw + b"\xde\xad\xbe\xef\x00\x00\x00\x00", DETECTION)


def test_up_to_three_bytes_of_alignment_padding_are_accepted() -> None:
    # Some CDR writers pad the body to a multiple of 4; rosbags accepts that.
    msg = new(DETECTION, frame_seq=3)
    assert_same(decode(encode(msg, DETECTION) + b"\x00\x00\x00", DETECTION), msg)


def test_garbage_is_a_decode_error_with_a_one_line_message() -> None:
    with pytest.raises(MessageDecodeError) as info:
        decode(ENCAPSULATION_CDR_LE + b"\xff" * 40, DETECTION)
    error = info.value
    assert str(error).startswith("cannot decode hil_msgs/msg/Detection: ")
    assert "\n" not in str(error)
    assert error.reason
    assert error.reason in str(error)
    assert isinstance(error, MsgError)
    assert isinstance(error, HilError)


def test_bytes_of_another_type_are_a_decode_error_when_they_do_not_fit() -> None:
    raw = encode(new(DETECTION, frame_seq=1, found=True, xmin=1.0, confidence=0.5), DETECTION)
    with pytest.raises(MessageDecodeError) as info:
        decode(raw, STAGE_TIMING)
    assert info.value.typename == STAGE_TIMING


def test_a_string_that_is_not_utf8_is_a_decode_error() -> None:
    raw = ENCAPSULATION_CDR_LE + bytes(8) + b"\x02\x00\x00\x00\xff\x00"
    with pytest.raises(MessageDecodeError, match=r"not UTF-8"):
        decode(raw, HEADER)


@pytest.mark.parametrize("typename", [*HIL_TYPES, COMPRESSED_IMAGE, CAMERA_INFO, IMAGE_ANNOTATIONS])
@settings(max_examples=40, deadline=None)
@given(data=st.binary(max_size=160), plain=st.booleans())
def test_random_bytes_either_decode_or_raise_a_decode_error(
    typename: str, data: bytes, plain: bool
) -> None:
    raw = ENCAPSULATION_CDR_LE + data if plain else data
    # Any other exception fails the test.
    with contextlib.suppress(MessageDecodeError):
        decode(raw, typename)


@pytest.mark.parametrize("typename", [*HIL_TYPES, IMAGE_ANNOTATIONS])
@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_corrupted_messages_either_decode_or_raise_a_decode_error(
    typename: str, data: st.DataObject
) -> None:
    raw = bytearray(encode(data.draw(messages(typename)), typename))
    for _ in range(data.draw(st.integers(1, 4))):
        raw[data.draw(st.integers(4, len(raw) - 1))] = data.draw(st.integers(0, 255))
    with contextlib.suppress(MessageDecodeError):
        decode(bytes(raw), typename)


def test_an_unknown_type_raises_unknown_type_error_everywhere() -> None:
    for call in (
        lambda: decode(ENCAPSULATION_CDR_LE, "hil_msgs/msg/Nope"),
        lambda: encode(object(), "hil_msgs/msg/Nope"),
        lambda: new("hil_msgs/msg/Nope"),
    ):
        with pytest.raises(UnknownTypeError) as info:
            call()
        assert info.value.typename == "hil_msgs/msg/Nope"
        assert "'hil_msgs/msg/Nope'" in str(info.value)


def test_errors_survive_pickling_with_their_fields() -> None:
    for error in (
        MessageDecodeError(DETECTION, "truncated"),
        MessageEncodeError(DETECTION, "frame_seq=-1"),
        UnknownTypeError("a/msg/B"),
    ):
        clone = pickle.loads(pickle.dumps(error))
        assert type(clone) is type(error)
        assert str(clone) == str(error)
        assert vars(clone) == vars(error)


# --- encode errors --------------------------------------------------------------------


@pytest.mark.parametrize(
    ("typename", "fields", "expected"),
    [
        (DETECTION, {"frame_seq": -1}, r"frame_seq=-1, expected uint64"),
        (FLIGHT_CONTROL, {"phase": 300}, r"phase=300, expected uint8"),
        (DETECTION, {"xmin": "left"}, r"xmin='left', expected a float"),
        (CAMERA_INFO, {"k": np.zeros(8)}, r"k has 8 items, expected exactly 9"),
        (HEADER, {"frame_id": 5}, r"frame_id=5, expected a str"),
    ],
)
def test_values_a_field_cannot_carry_are_an_encode_error(
    typename: str, fields: dict[str, Any], expected: str
) -> None:
    msg = new(typename)
    for name, value in fields.items():
        setattr(msg, name, value)  # bypass new()'s conversion
    with pytest.raises(MessageEncodeError, match=expected) as info:
        encode(msg, typename)
    assert info.value.typename == typename
    assert str(info.value).startswith(f"cannot encode {typename}: ")


def test_a_message_of_another_type_is_an_encode_error() -> None:
    with pytest.raises(MessageEncodeError, match=r"is a rosgraph_msgs/msg/Clock"):
        encode(new(CLOCK), DETECTION)


def test_a_nested_bad_value_is_named_by_its_path() -> None:
    msg = new(UAV_STATE)
    msg.header.stamp.nanosec = -5
    with pytest.raises(MessageEncodeError, match=r"header\.stamp\.nanosec=-5"):
        encode(msg, UAV_STATE)


# --- constructors and stamps ----------------------------------------------------------


@pytest.mark.parametrize("typename", ROUND_TRIP_TYPES)
def test_new_zero_fills_every_field_and_encodes(typename: str) -> None:
    msg = new(typename)
    assert_same(decode(encode(msg, typename), typename), msg)


def test_new_converts_lists_bytes_and_mappings() -> None:
    timing = new(STAGE_TIMING, stage=["detect"], start_ns=[10], duration_ns=(20,))
    assert timing.start_ns.dtype == np.int64
    assert timing.duration_ns.tolist() == [20]
    image = new(COMPRESSED_IMAGE, data=b"\xff\xd8", format="jpeg")
    assert image.data.dtype == np.uint8
    assert image.data.tolist() == [0xFF, 0xD8]
    overlay = new(IMAGE_ANNOTATIONS, circles=[{"diameter": 4.0, "position": {"x": 1.5}}])
    assert overlay.circles[0].position.x == 1.5
    assert overlay.circles[0].diameter == 4.0
    assert decode(encode(overlay, IMAGE_ANNOTATIONS), IMAGE_ANNOTATIONS).circles[0].diameter == 4.0


def test_new_refuses_a_field_the_type_lacks() -> None:
    with pytest.raises(TypeError, match=r"has no field colour"):
        new(DETECTION, colour=1)


@given(ns=st.integers(*TIME_RANGE_NS), frame_id=st.sampled_from(["", "camera_optical"]))
def test_header_stamps_round_trip_through_nanoseconds(ns: int, frame_id: str) -> None:
    made = header(ns, frame_id)
    assert 0 <= made.stamp.nanosec < 10**9
    assert stamp_ns(made) == ns
    assert stamp_ns(decode(encode(made, HEADER), HEADER)) == ns
    assert made.frame_id == frame_id


def test_negative_times_are_floored_as_rclcpp_does() -> None:
    stamp = time_msg(-1)
    assert (stamp.sec, stamp.nanosec) == (-1, 999_999_999)
    assert time_ns(stamp) == -1
    assert time_ns(time_msg(1_500_000_001)) == 1_500_000_001


@pytest.mark.parametrize("ns", [TIME_RANGE_NS[0] - 1, TIME_RANGE_NS[1] + 1])
def test_a_stamp_beyond_int32_seconds_is_an_encode_error(ns: int) -> None:
    with pytest.raises(MessageEncodeError) as info:
        header(ns)
    assert info.value.typename == TIME


# --- constants ------------------------------------------------------------------------


def test_flight_control_constants_match_the_core_enums() -> None:
    cls = get_typestore().types[FLIGHT_CONTROL]
    pairs = [
        (cls.ROLL_PITCH_ANGLE, RollPitchMode.ANGLE),
        (cls.ROLL_PITCH_VELOCITY, RollPitchMode.VELOCITY),
        (cls.YAW_ANGLE, YawMode.ANGLE),
        (cls.YAW_ANGULAR_VELOCITY, YawMode.ANGULAR_VELOCITY),
        (cls.VERTICAL_VELOCITY, VerticalMode.VELOCITY),
        (cls.VERTICAL_POSITION, VerticalMode.POSITION),
        (cls.COORDINATE_GROUND, CoordinateSystem.GROUND),
        (cls.COORDINATE_BODY, CoordinateSystem.BODY),
    ]
    pairs += [(getattr(cls, f"PHASE_{phase.name}"), phase) for phase in Phase]
    for constant, member in pairs:
        assert constant == int(member), member


def test_gimbal_rotation_constants_match_the_core_enum() -> None:
    cls = get_typestore().types[GIMBAL_ROTATION]
    for mode in GimbalMode:
        assert getattr(cls, mode.name) == int(mode)
