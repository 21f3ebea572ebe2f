"""CDR encode and decode, message constructors and stamp helpers.

Messages are the dataclasses of hil's typestore (`get_typestore`). On the wire and
in logs they are ROS 2 CDR, little-endian, with the 4-byte encapsulation header
``00 01 00 00``. `decode` treats its input as untrusted: bytes that do not decode
raise `MessageDecodeError`, never a raw ``struct.error`` or ``IndexError``.

Time is int nanoseconds; `header`, `time_msg`, `stamp_ns` and `time_ns` convert to
and from ``builtin_interfaces/msg/Time`` (``int32 sec``, ``uint32 nanosec``).
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys.base import normalize_fieldname

from hil.msgs.errors import MessageDecodeError, MessageEncodeError, UnknownTypeError
from hil.msgs.typestore import HEADER, TIME, get_typestore

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

__all__ = [
    "ENCAPSULATION_CDR_LE",
    "decode",
    "encode",
    "header",
    "header_stamp_ns",
    "new",
    "stamp_ns",
    "time_msg",
    "time_ns",
]

#: The encapsulation header `encode` writes: plain CDR, little-endian, no options.
ENCAPSULATION_CDR_LE = b"\x00\x01\x00\x00"

# Representation identifiers rosbags can read: plain CDR big- and little-endian.
_PLAIN_CDR = (b"\x00\x00", b"\x00\x01")

_OFFSET = re.compile(r"at offset (\d+)")

_NS_PER_S = 1_000_000_000
_INT32_MIN = -(2**31)
_INT32_MAX = 2**31 - 1

_INT_RANGES: dict[str, tuple[int, int]] = {
    "byte": (-(2**7), 2**7 - 1),  # rosbags packs byte as a signed char
    "char": (0, 2**8 - 1),
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (_INT32_MIN, _INT32_MAX),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
_FLOATS = frozenset({"float32", "float64", "float128"})

# A rosbags field description (``rosbags.interfaces.typing.FieldDesc``), seen as Any:
# mypy cannot narrow that union of tuples by comparing its first item.
_Desc: TypeAlias = Any


def _store_for(typename: str) -> Typestore:
    """Return the typestore, or raise `UnknownTypeError` if it lacks ``typename``."""
    store = get_typestore()
    if typename not in store.fielddefs:
        raise UnknownTypeError(typename)
    return store


def _fields(store: Typestore, typename: str) -> list[tuple[str, _Desc]]:
    """Return ``(attribute name, field description)`` of each field of ``typename``."""
    return [(normalize_fieldname(name), desc) for name, desc in store.fielddefs[typename][1]]


def _dtype(basename: str) -> np.dtype[Any]:
    """Return the numpy dtype rosbags uses for an array of ``basename``."""
    # Same mapping as rosbags.serde.utils.ndtype: bool and char are special.
    return np.dtype({"bool": np.bool_, "char": np.uint8}.get(basename, basename))


def _is_numeric(desc: _Desc) -> bool:
    """Return whether ``desc`` is a base type other than string (a numpy dtype)."""
    return bool(desc[0] == Nodetype.BASE and desc[1][0] != "string")


# --- encode ------------------------------------------------------------------------


def encode(msg: object, typename: str) -> bytes:
    """Serialize a message to CDR, little-endian, with the encapsulation header.

    Args:
        msg: A message of ``typename`` (from `new` or the typestore's classes).
        typename: Its type, e.g. ``hil_msgs/msg/Detection``.

    Returns:
        ``00 01 00 00`` followed by the CDR body.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
        MessageEncodeError: ``msg`` is of another type or holds a value that its
            field's type cannot carry.
    """
    store = _store_for(typename)
    msgtype = getattr(type(msg), "__msgtype__", None)
    if isinstance(msgtype, str) and msgtype != typename:
        raise MessageEncodeError(typename, f"the message is a {msgtype}")
    try:
        data = store.serialize_cdr(msg, typename, little_endian=True)
    except (
        AssertionError,
        AttributeError,
        IndexError,
        KeyError,
        OverflowError,
        SerdeError,
        TypeError,
        ValueError,
        struct.error,
    ) as exc:
        problem = _find_problem(store, msg, typename, "")
        raise MessageEncodeError(typename, problem or f"{type(exc).__name__}: {exc}") from exc
    return bytes(data)


def _find_problem(store: Typestore, msg: object, typename: str, path: str) -> str | None:
    """Walk a message that failed to encode and describe its first bad field.

    Only called after serialization failed, so its cost does not matter.

    Returns:
        ``"<field path>=<value>, expected <what>"``, or None if nothing was found.
    """
    for name, desc in _fields(store, typename):
        where = f"{path}{name}"
        if not hasattr(msg, name):
            return f"field {where} is missing"
        problem = _value_problem(store, getattr(msg, name), desc, where)
        if problem:
            return problem
    return None


def _value_problem(store: Typestore, value: Any, desc: _Desc, where: str) -> str | None:
    """Describe why ``value`` cannot be written as ``desc``, or return None."""
    kind = desc[0]
    if kind == Nodetype.BASE:
        return _scalar_problem(value, desc[1][0], desc[1][1], where)
    if kind == Nodetype.NAME:
        subtype = desc[1]
        assert isinstance(subtype, str)
        return _find_problem(store, value, subtype, f"{where}.")
    sub, count = desc[1]
    fixed = kind == Nodetype.ARRAY
    if _is_numeric(sub):
        dtype = _dtype(sub[1][0])
        if not isinstance(value, np.ndarray) or value.dtype != dtype or value.ndim != 1:
            return f"{where}={_short(value)}, expected a 1-D numpy array of {dtype}"
        items: list[Any] = []
    elif not isinstance(value, list):
        return f"{where}={_short(value)}, expected a list"
    else:
        items = value
    length = len(value)
    if fixed and length != count:
        return f"{where} has {length} items, expected exactly {count}"
    if not fixed and count and length > count:
        return f"{where} has {length} items, expected at most {count}"
    for index, item in enumerate(items):
        problem = _value_problem(store, item, sub, f"{where}[{index}]")
        if problem:
            return problem
    return None


def _scalar_problem(value: Any, basename: str, bound: int, where: str) -> str | None:
    """Describe why ``value`` cannot be written as base type ``basename``."""
    if basename == "string":
        if not isinstance(value, str):
            return f"{where}={_short(value)}, expected a str"
        if bound and len(value.encode()) > bound:
            return f"{where} is {len(value.encode())} bytes long, expected at most {bound}"
        return None
    if basename == "bool":
        return None  # rosbags packs any value's truth
    if basename in _FLOATS:
        if isinstance(value, int | float | np.integer | np.floating):
            return None
        return f"{where}={_short(value)}, expected a float"
    low, high = _INT_RANGES.get(basename, (-math.inf, math.inf))
    if not isinstance(value, int | np.integer):
        return f"{where}={_short(value)}, expected an int ({basename})"
    if not low <= value <= high:
        return f"{where}={value!r}, expected {basename} in [{low}, {high}]"
    return None


def _short(value: Any) -> str:
    """Return a short repr of ``value`` for an error message."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


# --- decode ------------------------------------------------------------------------


def decode(data: bytes | memoryview, typename: str) -> Any:
    """Deserialize CDR bytes (with the encapsulation header) into a message.

    Plain CDR in either byte order is accepted. The message never aliases the
    caller's buffer: anything but ``bytes`` is copied first, so numpy arrays in the
    result stay valid when a transport reuses its buffer.

    Args:
        data: The encapsulation header and the CDR body.
        typename: The type to decode as.

    Returns:
        A message of ``typename``.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
        MessageDecodeError: The bytes are not a message of ``typename``: too short,
            an unknown encapsulation, truncated, bytes left over, a bad string.
            Bytes of another type that happen to fit are not always detected.
    """
    store = _store_for(typename)
    raw = data if isinstance(data, bytes) else bytes(data)
    if len(raw) < len(ENCAPSULATION_CDR_LE):
        raise MessageDecodeError(
            typename, f"{len(raw)} bytes, expected at least the 4-byte encapsulation header"
        )
    if raw[:2] not in _PLAIN_CDR:
        raise MessageDecodeError(
            typename,
            f"encapsulation header {raw[:4].hex(' ')}, expected 00 01 00 00 "
            "(plain CDR, little-endian) or 00 00 00 00",
        )
    try:
        return store.deserialize_cdr(raw, typename)
    except Exception as exc:  # untrusted bytes: any failure means "does not decode"
        raise MessageDecodeError(typename, _decode_reason(exc, len(raw))) from exc


def _decode_reason(exc: Exception, size: int) -> str:
    """Turn a rosbags or struct failure into a short reason."""
    cause = exc.__cause__ if isinstance(exc, SerdeError) and exc.__cause__ else exc
    if isinstance(cause, struct.error):
        return f"truncated: the {size} bytes end inside a field"
    if isinstance(cause, UnicodeDecodeError):
        return f"a string is not UTF-8 ({cause.reason} at byte {cause.start} of the string)"
    text = str(cause).rstrip(".")
    if "size mismatch" in text:
        return f"bytes left over after the message ({size} bytes in all)"
    if not text:
        return type(cause).__name__
    # rosbags counts offsets from the end of the encapsulation header; count from 0.
    text = _OFFSET.sub(lambda m: f"at byte {int(m[1]) + len(ENCAPSULATION_CDR_LE)}", text)
    return f"{text[0].lower()}{text[1:]} ({size} bytes in all)"


# --- constructors ------------------------------------------------------------------


def new(typename: str, /, **fields: Any) -> Any:
    """Build a message, zero-filling the fields not given.

    Defaults are ``0``, ``0.0``, ``False``, ``""``, zero-filled fixed arrays, empty
    sequences and default nested messages. Numeric arrays and sequences may be
    given as lists (or ``bytes`` for ``uint8[]``): they are converted to numpy
    arrays of the field's dtype, as rosbags needs. A nested message may be given as
    a mapping of its fields.

    Args:
        typename: The message type, e.g. ``hil_msgs/msg/Detection``.
        **fields: Field values by name.

    Returns:
        The message.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
        TypeError: A name in ``fields`` is not a field of ``typename``.
    """
    store = _store_for(typename)
    known = _fields(store, typename)
    unknown = fields.keys() - {name for name, _ in known}
    if unknown:
        raise TypeError(f"{typename} has no field {', '.join(sorted(unknown))}")
    values = {
        name: _coerce(store, fields[name], desc) if name in fields else _default(store, desc)
        for name, desc in known
    }
    return store.types[typename](**values)


def _default(store: Typestore, desc: _Desc) -> Any:
    """Return the zero value of a field."""
    kind = desc[0]
    if kind == Nodetype.BASE:
        basename = desc[1][0]
        if basename == "string":
            return ""
        if basename == "bool":
            return False
        return 0.0 if basename in _FLOATS else 0
    if kind == Nodetype.NAME:
        subtype = desc[1]
        assert isinstance(subtype, str)
        return new(subtype)
    sub, count = desc[1]
    if kind == Nodetype.SEQUENCE:
        count = 0
    if _is_numeric(sub):
        return np.zeros(count, dtype=_dtype(sub[1][0]))
    return [_default(store, sub) for _ in range(count)]


def _coerce(store: Typestore, value: Any, desc: _Desc) -> Any:
    """Convert a convenient value (list, bytes, mapping) to what rosbags encodes."""
    kind = desc[0]
    if kind == Nodetype.NAME and isinstance(value, Mapping):
        subtype = desc[1]
        assert isinstance(subtype, str)
        return new(subtype, **value)
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        sub = desc[1][0]
        if _is_numeric(sub):
            dtype = _dtype(sub[1][0])
            if isinstance(value, bytes | bytearray | memoryview):
                return np.frombuffer(bytes(value), dtype=dtype)
            if isinstance(value, np.ndarray) and value.dtype == dtype:
                return value
            return np.asarray(value, dtype=dtype)
        if sub[0] == Nodetype.NAME and isinstance(value, list | tuple):
            return [_coerce(store, item, sub) for item in value]
        if isinstance(value, tuple):
            return list(value)
    return value


def time_msg(ns: int) -> Any:
    """Return the ``builtin_interfaces/msg/Time`` of a stream time in nanoseconds.

    Negative times are floored as rclcpp does: ``-1`` ns is ``sec=-1,
    nanosec=999999999``.

    Args:
        ns: Nanoseconds.

    Returns:
        The Time message.

    Raises:
        MessageEncodeError: ``ns`` is outside the int32 seconds range of Time.
    """
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise MessageEncodeError(
            TIME, f"stamp {ns} ns is outside the int32 seconds range [{_INT32_MIN}, {_INT32_MAX}]"
        )
    return get_typestore().types[TIME](sec=sec, nanosec=nanosec)


def time_ns(time: Any) -> int:
    """Return the nanoseconds of a ``builtin_interfaces/msg/Time``.

    Args:
        time: The Time message.

    Returns:
        ``sec * 10**9 + nanosec``.
    """
    return int(time.sec) * _NS_PER_S + int(time.nanosec)


def header(stamp_ns: int, frame_id: str = "") -> Any:
    """Return a ``std_msgs/msg/Header`` stamped with a stream time.

    Args:
        stamp_ns: Stream time, nanoseconds.
        frame_id: The coordinate frame (e.g. ``camera_optical``).

    Returns:
        The Header message.

    Raises:
        MessageEncodeError: ``stamp_ns`` is outside the range of Time.
    """
    return get_typestore().types[HEADER](stamp=time_msg(stamp_ns), frame_id=frame_id)


def stamp_ns(header: Any) -> int:
    """Return the stamp of a ``std_msgs/msg/Header`` in nanoseconds.

    Args:
        header: The Header (or any message with a ``stamp`` Time).

    Returns:
        The stream time, nanoseconds.
    """
    return time_ns(header.stamp)


def header_stamp_ns(data: bytes | memoryview) -> int | None:
    """The ``header.stamp`` of CDR bytes whose type starts with a ``std_msgs/Header``.

    Read from the first eight bytes after the encapsulation header, without decoding
    the rest (a camera frame is a megabyte).

    Args:
        data: CDR with the encapsulation header.

    Returns:
        The stamp, ns; None when the bytes are too short or not plain CDR.
    """
    raw = bytes(data[:12])
    if len(raw) < 12 or raw[:2] not in _PLAIN_CDR:
        return None
    order = "<" if raw[:2] == b"\x00\x01" else ">"
    sec, nanosec = struct.unpack(order + "iI", raw[4:12])
    return int(sec) * _NS_PER_S + int(nanosec)
