"""Aircraft state from standard ROS messages: a topic map's ``[telemetry]`` section.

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
    axis = "y"                           # the vector component that holds the pitch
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

`FIELD_TYPES` lists the message types each field takes (ROS 1 logs read with
the same names). A message with a header is placed at its ``header.stamp``; one
without (``std_msgs/Float32``, ``UInt8``, a bare ``Quaternion``) at its log time.

**The rule at a frame's stamp** `t` (`TelemetryTrack.at`), per stream, its samples
sorted by stamp (out-of-order arrivals are put in order; of equal stamps the last
logged wins):

* a sample stamped at `t` is taken as it is;
* between two samples no more than ``max_gap_s`` apart, continuous quantities are
  interpolated linearly (yaw along the shorter way round), ``landed`` is the
  earlier sample's (a status holds until it changes);
* after the last sample, it is held for ``max_gap_s``;
* before a stream's first sample, inside a gap longer than ``max_gap_s``, or
  later than ``max_gap_s`` after the last sample, the frame has no telemetry: it is
  counted and skipped, never guessed. Every gap longer than ``max_gap_s`` is listed
  (`TelemetryGap`).

Velocity in a body frame is turned into the world with the yaw at the same stamp
(both interpolated by the rule).

``position`` (the aircraft's place in the world: a local ENU or NED frame, metres)
is not part of the state a replay feeds the controller: `TelemetryTrack.at` and its
gaps leave it out, so a map with it replays exactly as one without. ``hil resim``
reads it with `TelemetryTrack.position_at` by the same rule, and reports its gaps
apart (`TelemetryTrack.gaps` with ``extra=True``).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hil.core.controller import Telemetry
from hil.log.errors import TopicMapError

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "FIELD_TYPES",
    "FRAME_WORDS",
    "FieldSpec",
    "TelemetryGap",
    "TelemetrySpec",
    "TelemetryTrack",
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
    "gimbal": {_V3S: "vector", _V3: "", _QS: "quaternion", _Q: ""},
    "position": {
        _PTS: "point",
        _PS: "pose.position",
        _PCS: "pose.pose.position",
        _ODOM: "pose.pose.position",
    },
    "landed": {_U8: "data", _I8: "data", _BOOL: "data"},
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
    "commands": frozenset({"topic"}),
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
    """

    name: str
    topic: str
    frame: str = ""
    axis: str = "y"
    unit: str = "deg"
    offset_m: float = 0.0
    values: tuple[int, ...] = (1,)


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


# --- extraction -----------------------------------------------------------------------


def _path(msg: Any, path: str) -> Any:
    for part in path.split(".") if path else ():
        msg = getattr(msg, part)
    return msg


def _yaw_enu_deg(q: Any, frame: str) -> float:
    """Yaw, degrees CCW from east, of an orientation quaternion."""
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    yaw = math.degrees(math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    # NED yaw is clockwise from north; ENU yaw counter-clockwise from east.
    return yaw if frame == "enu" else 90.0 - yaw


def _pitch_deg(q: Any) -> float:
    """Pitch (Z-Y-X Euler angles), degrees, positive about the frame's +y."""
    w, x, y, z = float(q.w), float(q.x), float(q.y), float(q.z)
    return math.degrees(math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))))


def _value(spec: FieldSpec, typename: str, msg: Any) -> Any:
    """A field's value from one message, in hil's units and frames (see the module)."""
    part = _path(msg, FIELD_TYPES[spec.name][typename])
    if spec.name == "attitude":
        return _yaw_enu_deg(part, spec.frame)
    if spec.name == "velocity":
        # (x, y, up): the third component only for hil resim's logged descent.
        vx, vy, vz = float(part.x), float(part.y), float(part.z)
        return {"ned": (vy, vx, -vz), "frd": (vx, -vy, -vz)}.get(spec.frame, (vx, vy, vz))
    if spec.name == "position":
        x, y, z = float(part.x), float(part.y), float(part.z)
        return (y, x, -z) if spec.frame == "ned" else (x, y, z)
    if spec.name == "height":
        h = float(part)
        return (h if spec.frame == "up" else -h) - spec.offset_m
    if spec.name == "gimbal":
        if typename in (_QS, _Q):
            pitch = _pitch_deg(part)
        else:
            pitch = float(getattr(part, spec.axis))
            pitch = math.degrees(pitch) if spec.unit == "rad" else pitch
        return pitch if spec.frame == "frd" else -pitch
    return int(part) in spec.values


def _stamp(msg: Any, log_time_ns: int) -> int:
    header = getattr(msg, "header", None)
    if header is None:
        return log_time_ns
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


@dataclass(frozen=True, slots=True)
class TelemetryGap:
    """A stream's gap longer than ``max_gap_s``.

    Attributes:
        field: The field (``attitude``...).
        topic: Its topic.
        start_ns: Stamp of the sample before the gap (``end_ns`` of the last
            sample for a stream that stops before the last frame).
        end_ns: Stamp of the sample after it (or the last frame's stamp).
    """

    field: str
    topic: str
    start_ns: int
    end_ns: int

    @property
    def length_s(self) -> float:
        """The gap, s."""
        return (self.end_ns - self.start_ns) / 1e9


@dataclass
class _Stream:
    spec: FieldSpec
    stamps: list[int] = field(default_factory=list)
    values: list[Any] = field(default_factory=list)
    order: list[int] = field(default_factory=list)  # arrival, to break equal stamps


def _interp(name: str, a: Any, b: Any, f: float) -> Any:
    if name == "landed":
        return a
    if name in ("velocity", "position"):
        return tuple(p + (q - p) * f for p, q in zip(a, b, strict=True))
    if name == "attitude":
        d = (b - a + 180.0) % 360.0 - 180.0  # the shorter way round
        return (a + d * f + 180.0) % 360.0 - 180.0
    return a + (b - a) * f


class TelemetryTrack:
    """Every telemetry stream of a log, and the aircraft state at any stamp.

    Args:
        spec: The ``[telemetry]`` section.
    """

    def __init__(self, spec: TelemetrySpec) -> None:
        self.spec = spec
        self._gap_ns = round(spec.max_gap_s * 1e9)
        # The commands are compared, not interpolated (`hil.log.joy_setpoint`).
        self._streams = {name: _Stream(f) for name, f in spec.fields.items() if name != "commands"}
        self._state = [n for n in self._streams if n not in EXTRA_FIELDS]
        self._by_topic: dict[str, list[_Stream]] = {}
        for stream in self._streams.values():
            self._by_topic.setdefault(stream.spec.topic, []).append(stream)
        self._arrivals = 0
        self._sorted = False

    def topics(self) -> list[str]:
        """The topics to read."""
        return sorted(self._by_topic)

    def add(self, topic: str, typename: str, msg: Any, log_time_ns: int) -> None:
        """Take in one message of a telemetry topic."""
        stamp = _stamp(msg, log_time_ns)
        for stream in self._by_topic.get(topic, ()):
            stream.stamps.append(stamp)
            stream.values.append(_value(stream.spec, typename, msg))
            stream.order.append(self._arrivals)
        self._arrivals += 1
        self._sorted = False

    def _sort(self) -> None:
        if self._sorted:
            return
        for s in self._streams.values():
            rows = sorted(zip(s.stamps, s.order, s.values, strict=True), key=lambda r: r[:2])
            stamps: list[int] = []
            values: list[Any] = []
            for stamp, _, value in rows:
                if stamps and stamps[-1] == stamp:
                    values[-1] = value  # equal stamps: the last logged wins
                else:
                    stamps.append(stamp)
                    values.append(value)
            s.stamps, s.values, s.order = stamps, values, list(range(len(stamps)))
        self._sorted = True

    def _sample(self, name: str, t: int) -> tuple[Any, str]:
        """A stream's value at ``t``, or (None, why)."""
        s = self._streams[name]
        i = bisect.bisect_right(s.stamps, t)
        if i == 0:
            return None, "before"
        if s.stamps[i - 1] == t:
            return s.values[i - 1], ""
        if i == len(s.stamps):
            held = t - s.stamps[-1] <= self._gap_ns
            return (s.values[-1], "") if held else (None, "gap")
        t0, t1 = s.stamps[i - 1], s.stamps[i]
        if t1 - t0 > self._gap_ns:
            return None, "gap"
        return _interp(name, s.values[i - 1], s.values[i], (t - t0) / (t1 - t0)), ""

    def span_at(self, t: int) -> float:
        """The widest interval, s, that any stream interpolates over at ``t`` (0: exact)."""
        self._sort()
        widest = 0
        for s in (self._streams[n] for n in self._state):
            i = bisect.bisect_right(s.stamps, t)
            if 0 < i < len(s.stamps) and s.stamps[i - 1] != t:
                widest = max(widest, s.stamps[i] - s.stamps[i - 1])
        return widest / 1e9

    def at(self, t: int) -> tuple[Telemetry | None, str]:
        """The aircraft state at stamp ``t`` (the module's rule).

        Returns:
            The state, or None and why: ``before`` (a stream has not started) or
            ``gap`` (``t`` is in a gap longer than ``max_gap_s``).
        """
        self._sort()
        got: dict[str, Any] = {}
        why = ""
        for name in self._state:
            value, reason = self._sample(name, t)
            if value is None:
                why = "gap" if reason == "gap" or why == "gap" else reason
                continue
            got[name] = value
        if why:
            return None, why
        velocity = got["velocity"]
        if self.spec.fields["velocity"].frame in ("flu", "frd"):
            yaw, _ = self._sample("attitude", t)
            c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
            velocity = (c * velocity[0] - s * velocity[1], s * velocity[0] + c * velocity[1])
        return (
            Telemetry(
                height_m=float(got["height"]),
                gimbal_pitch_deg=float(got["gimbal"]),
                yaw_deg=float(got["attitude"]),
                velocity_mps=(float(velocity[0]), float(velocity[1])),
                landed=bool(got.get("landed", False)),
            ),
            "",
        )

    def has(self, name: str) -> bool:
        """Whether the section names a field (``position``...)."""
        return name in self._streams

    def count(self, name: str) -> int:
        """The samples a stream holds (distinct stamps)."""
        self._sort()
        return len(self._streams[name].stamps) if name in self._streams else 0

    def position_at(self, t: int) -> tuple[tuple[float, float, float] | None, str]:
        """The aircraft's world position (x, y, z) at ``t`` by the module's rule.

        Returns:
            The position, or None and why (``before``, ``gap``, ``none``: no stream).
        """
        self._sort()
        if "position" not in self._streams:
            return None, "none"
        value, why = self._sample("position", t)
        return (None, why) if value is None else (tuple(value), "")

    def world_velocity(self) -> list[tuple[int, float, float, float]]:
        """Every velocity sample as ``(stamp, east, north, up)``.

        A body-frame sample is turned with the yaw at its stamp (by the rule); one
        where the yaw is unknown is left out.
        """
        self._sort()
        s = self._streams["velocity"]
        body = s.spec.frame in ("flu", "frd")
        out = []
        for t, (vx, vy, vz) in zip(s.stamps, s.values, strict=True):
            if body:
                yaw, _ = self._sample("attitude", t)
                if yaw is None:
                    continue
                c, n = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
                vx, vy = c * vx - n * vy, n * vx + c * vy
            out.append((t, float(vx), float(vy), float(vz)))
        return out

    def gaps(self, until_ns: int | None = None, *, extra: bool = False) -> list[TelemetryGap]:
        """Every gap longer than ``max_gap_s``, by stamp (and a stream's early end).

        Args:
            until_ns: The last frame's stamp: a stream ending earlier has a gap to it.
            extra: Also the streams outside the controller's state (``position``).
        """
        self._sort()
        out = []
        names = list(self._streams) if extra else self._state
        for name, s in ((n, self._streams[n]) for n in names):
            pairs = list(zip(s.stamps, s.stamps[1:], strict=False))
            if until_ns is not None and s.stamps and until_ns > s.stamps[-1]:
                pairs.append((s.stamps[-1], until_ns))
            out += [
                TelemetryGap(name, s.spec.topic, a, b) for a, b in pairs if b - a > self._gap_ns
            ]
        return sorted(out, key=lambda g: (g.start_ns, g.field))
