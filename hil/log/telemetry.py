"""Aircraft state from standard ROS messages, at any frame's stamp: `TelemetryTrack`.

hil's own logs carry the state as one ``hil_msgs/msg/UavState``; an aircraft's log
carries it as whatever its flight-controller wrapper publishes, one quantity per
topic, each at its own rate. A topic map's ``[telemetry]`` section
(`hil.log.telemetry_spec`) says where each quantity is and in which units and frame;
this module reads those streams into hil's units and frames and gives the state at
a stamp. A message with a header is placed at its ``header.stamp``; one without
(``std_msgs/Float32``, ``UInt8``, a bare ``Quaternion``) at its log time.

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
from dataclasses import dataclass, field
from typing import Any

from hil.core.controller import Telemetry
from hil.log.telemetry_spec import (
    EXTRA_FIELDS,
    FIELD_TYPES,
    QUATERNION_TYPES,
    FieldSpec,
    TelemetrySpec,
)

__all__ = ["TelemetryGap", "TelemetryTrack"]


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
        if typename in QUATERNION_TYPES:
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
            if name in self.spec.optional and not self._streams[name].stamps:
                continue  # a preset's landed topic the log did not record: never landed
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

    def stamps(self, name: str) -> list[int]:
        """A stream's stamps, sorted (distinct); [] for a field the section lacks."""
        self._sort()
        return list(self._streams[name].stamps) if name in self._streams else []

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
