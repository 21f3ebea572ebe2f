"""A topic map's ``[telemetry]`` section: where each quantity of the aircraft state is.

hil's own logs carry the state as one ``hil_msgs/msg/UavState``; an aircraft's log
carries it as whatever its flight-controller wrapper publishes, one quantity per
topic, each at its own rate. The ``[telemetry]`` section of a topic map
(`hil.log.topic_map`) says, field by field, where each quantity is and in which
units and frame::

    [telemetry]
    max_gap_s = 0.5                      # longer gaps are reported (default 0.5 s)

    [telemetry.attitude]                 # yaw
    topic = "/dji_sdk/attitude"
    frame = "enu"                        # enu: body FLU in world ENU (REP 103); ned: FRD in NED

    [telemetry.velocity]
    topic = "/dji_sdk/velocity"
    frame = "enu"                        # enu | ned (world) | flu | frd (body, turned by the yaw)

    [telemetry.height]
    topic = "/dji_sdk/height_above_takeoff"
    frame = "up"                         # up: positive up (ENU z, a height); down: NED z
    offset_m = 0.0                       # subtracted: the deck's height above the zero

    [telemetry.gimbal]                   # pitch
    topic = "/dji_sdk/gimbal_angle"
    axis = "x"                           # the component holding the pitch (the M100's: y)
    unit = "deg"                         # deg | rad (vectors; quaternions are unitless)
    frame = "frd"                        # frd: positive up (DJI, MAVLink); flu: positive down

    [telemetry.position]                 # optional: the aircraft's x, y (hil resim)
    topic = "/dji_sdk/local_position"
    frame = "enu"                        # enu | ned (world)

    [telemetry.landed]                   # optional; without it, never landed
    topic = "/dji_sdk/flight_status"
    values = [0, 1, 5]                   # the values that mean on the ground

    [telemetry.commands]                 # optional: the commands the aircraft received
    topic = "/dji_sdk/flight_control_setpoint_generic"   # sensor_msgs/Joy, DJI's setpoint
    tolerance = 0.05                     # per axis, its units: still the same command

`FIELD_TYPES` lists the message types each field takes (ROS 1 logs read with
the same names).

`telemetry_from_mapping` parses the section and `check_spec` checks it against a
log; `hil.log.telemetry` reads the streams it names and gives the state at a
frame's stamp.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hil.log.errors import TopicMapError

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "EXTRA_FIELDS",
    "FIELD_TYPES",
    "FRAME_WORDS",
    "QUATERNION_TYPES",
    "FieldSpec",
    "TelemetrySpec",
    "check_spec",
    "telemetry_from_mapping",
]

DEFAULT_MAX_GAP_S = 0.5

_QS = "geometry_msgs/msg/QuaternionStamped"
_Q = "geometry_msgs/msg/Quaternion"
_PS = "geometry_msgs/msg/PoseStamped"
_PCS = "geometry_msgs/msg/PoseWithCovarianceStamped"
_ODOM = "nav_msgs/msg/Odometry"
_IMU = "sensor_msgs/msg/Imu"
_V3S = "geometry_msgs/msg/Vector3Stamped"
_V3 = "geometry_msgs/msg/Vector3"
_TS = "geometry_msgs/msg/TwistStamped"
_TCS = "geometry_msgs/msg/TwistWithCovarianceStamped"
_PTS = "geometry_msgs/msg/PointStamped"
_F32 = "std_msgs/msg/Float32"
_F64 = "std_msgs/msg/Float64"
_U8 = "std_msgs/msg/UInt8"
_I8 = "std_msgs/msg/Int8"
_BOOL = "std_msgs/msg/Bool"
# MAVROS's own types, decoded from the log's definitions (mavros_msgs/msg/*.msg).
_MAV_GIMBAL = "mavros_msgs/msg/GimbalDeviceAttitudeStatus"  # MAVLink's FRD quaternion
_MAV_EXTENDED = "mavros_msgs/msg/ExtendedState"  # landed_state 1: LANDED_STATE_ON_GROUND

#: The types each field takes, and where in each the value is.
FIELD_TYPES: dict[str, dict[str, str]] = {
    "attitude": {
        _QS: "quaternion",
        _PS: "pose.orientation",
        _PCS: "pose.pose.orientation",
        _ODOM: "pose.pose.orientation",
        _IMU: "orientation",
        _Q: "",
    },
    "velocity": {
        _V3S: "vector",
        _TS: "twist.linear",
        _TCS: "twist.twist.linear",
        _ODOM: "twist.twist.linear",
        _V3: "",
    },
    "height": {
        _F32: "data",
        _F64: "data",
        _PS: "pose.position.z",
        _PCS: "pose.pose.position.z",
        _ODOM: "pose.pose.position.z",
        _PTS: "point.z",
    },
    "gimbal": {_V3S: "vector", _V3: "", _QS: "quaternion", _Q: "", _MAV_GIMBAL: "q"},
    "position": {
        _PTS: "point",
        _PS: "pose.position",
        _PCS: "pose.pose.position",
        _ODOM: "pose.pose.position",
    },
    "landed": {_U8: "data", _I8: "data", _BOOL: "data", _MAV_EXTENDED: "landed_state"},
    "commands": {"sensor_msgs/msg/Joy": "axes"},
}

#: The frame words each field takes.
FRAME_WORDS: dict[str, tuple[str, ...]] = {
    "attitude": ("enu", "ned"),
    "velocity": ("enu", "ned", "flu", "frd"),
    "height": ("up", "down"),
    "gimbal": ("frd", "flu"),
    "position": ("enu", "ned"),
    "landed": (),
    "commands": (),
}

#: The quaternion types: a gimbal's pitch is then computed from the orientation.
QUATERNION_TYPES: tuple[str, ...] = (_QS, _Q, _MAV_GIMBAL)

_REQUIRED = ("attitude", "velocity", "height", "gimbal")
#: Fields read by the same rule but not part of the controller's state (module).
EXTRA_FIELDS = ("position",)
_KEYS: dict[str, frozenset[str]] = {
    "attitude": frozenset({"topic", "frame"}),
    "velocity": frozenset({"topic", "frame"}),
    "height": frozenset({"topic", "frame", "offset_m"}),
    "gimbal": frozenset({"topic", "frame", "axis", "unit"}),
    "position": frozenset({"topic", "frame"}),
    "landed": frozenset({"topic", "values"}),
    "commands": frozenset({"topic", "tolerance"}),
}


@dataclass(frozen=True)
class FieldSpec:
    """One field of the ``[telemetry]`` section.

    Attributes:
        name: ``attitude``, ``velocity``, ``height``, ``gimbal``, ``position`` or
            ``landed``.
        topic: Its topic.
        frame: Its frame word (`FRAME_WORDS`); "" for ``landed``.
        axis: ``gimbal``: the vector component holding the pitch.
        unit: ``gimbal``: ``deg`` or ``rad`` (vectors).
        offset_m: ``height``: subtracted from the height.
        values: ``landed``: the values that mean on the ground.
        tolerance: ``commands``: the largest difference, per axis and in the axis's
            units, of a replayed setpoint that still counts as the received one
            (0: equal as float32).
    """

    name: str
    topic: str
    frame: str = ""
    axis: str = "y"
    unit: str = "deg"
    offset_m: float = 0.0
    values: tuple[int, ...] = (1,)
    tolerance: float = 0.0


@dataclass(frozen=True)
class TelemetrySpec:
    """The ``[telemetry]`` section: where each field of the aircraft state comes from.

    Attributes:
        fields: Field name → its spec.
        max_gap_s: A stream's gap longer than this is reported and not bridged.
        optional: Fields whose topic may be missing from a log (a preset's
            ``commands``: not every field log recorded them).
    """

    fields: dict[str, FieldSpec]
    max_gap_s: float = DEFAULT_MAX_GAP_S
    optional: frozenset[str] = frozenset()

    def topics(self) -> dict[str, str]:
        """Field → topic."""
        return {name: f.topic for name, f in self.fields.items()}


def _bad(source: str, key: str, expected: str, found: object) -> TopicMapError:
    return TopicMapError(source, key, expected, repr(found))


def _number(source: str, key: str, value: object, lo: float, hi: float) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not ok or not math.isfinite(float(value)) or not lo <= float(value) <= hi:  # type: ignore[arg-type]
        raise _bad(source, key, f"a number in [{lo:g}, {hi:g}]", value)
    return float(value)  # type: ignore[arg-type]


def telemetry_from_mapping(table: Mapping[str, Any], source: str) -> TelemetrySpec:
    """Parse the ``[telemetry]`` table of a topic map.

    Args:
        table: The parsed table.
        source: The map, for messages.

    Returns:
        The spec.

    Raises:
        TopicMapError: An unknown key, a missing field, a bad frame word or value.
    """
    fields: dict[str, FieldSpec] = {}
    max_gap = DEFAULT_MAX_GAP_S
    for key, value in table.items():
        if key == "max_gap_s":
            max_gap = _number(source, "telemetry.max_gap_s", value, 0.001, 3600.0)
            continue
        if key not in FIELD_TYPES:
            raise TopicMapError(
                source,
                f"telemetry.{key}",
                f"one of max_gap_s, {', '.join(FIELD_TYPES)}",
                f"unknown key {key!r}",
            )
        if not isinstance(value, Mapping):
            raise _bad(source, f"telemetry.{key}", "a table with a topic", value)
        fields[key] = _field(source, key, value)
    missing = [f for f in _REQUIRED if f not in fields]
    if missing:
        raise TopicMapError(
            source,
            f"telemetry.{missing[0]}",
            f"a table [telemetry.{missing[0]}] (the section needs {', '.join(_REQUIRED)})",
            "none",
        )
    return TelemetrySpec(fields, max_gap)


def _field(source: str, name: str, table: Mapping[str, Any]) -> FieldSpec:
    where = f"telemetry.{name}"
    for key in table:
        if key not in _KEYS[name]:
            raise TopicMapError(
                source, f"{where}.{key}", f"one of {', '.join(sorted(_KEYS[name]))}", "unknown key"
            )
    topic = table.get("topic")
    if not isinstance(topic, str) or not topic.strip() or topic != topic.strip():
        raise _bad(source, f"{where}.topic", "a topic name such as '/dji_sdk/attitude'", topic)
    kwargs: dict[str, Any] = {}
    words = FRAME_WORDS[name]
    if words:
        frame = table.get("frame")
        if frame not in words:
            raise TopicMapError(
                source,
                f"{where}.frame",
                f"a frame word, one of {', '.join(words)}",
                f"unknown frame word {frame!r}" if frame is not None else "none",
            )
        kwargs["frame"] = frame
    if "offset_m" in table:
        kwargs["offset_m"] = _number(source, f"{where}.offset_m", table["offset_m"], -500, 500)
    if "tolerance" in table:
        kwargs["tolerance"] = _number(source, f"{where}.tolerance", table["tolerance"], 0, 10)
    if "axis" in table:
        if table["axis"] not in ("x", "y", "z"):
            raise _bad(source, f"{where}.axis", "x, y or z", table["axis"])
        kwargs["axis"] = table["axis"]
    if "unit" in table:
        if table["unit"] not in ("deg", "rad"):
            raise _bad(source, f"{where}.unit", "deg or rad", table["unit"])
        kwargs["unit"] = table["unit"]
    if "values" in table:
        values = table["values"]
        if (
            not isinstance(values, list)
            or not values
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in values)
        ):
            raise _bad(source, f"{where}.values", "a list of integers such as [1]", values)
        kwargs["values"] = tuple(values)
    return FieldSpec(name, topic, **kwargs)


def check_spec(spec: TelemetrySpec, have: Mapping[str, str], source: str) -> None:
    """Check that every field's topic is in the log with a type that gives it.

    Args:
        spec: The section.
        have: The log's topic → type.
        source: The map and the log, for messages.

    Raises:
        TopicMapError: A missing topic (the message lists the log's topics), or a
            type the field cannot be taken from.
    """
    listing = ", ".join(f"{t} ({have[t]})" for t in sorted(have)) or "no topics"
    for name, f in spec.fields.items():
        if f.topic not in have and name in spec.optional:
            continue
        if f.topic not in have:
            raise TopicMapError(
                source,
                f"telemetry.{name}.topic",
                f"topic {f.topic} in the log",
                f"it is missing; the log has {listing}",
            )
        typename = have[f.topic]
        if typename not in FIELD_TYPES[name]:
            raise TopicMapError(
                source,
                f"telemetry.{name}.topic",
                f"{f.topic} of a type that gives the {name}: "
                + " or ".join(sorted(FIELD_TYPES[name])),
                f"type {typename or '(none)'}",
            )
