"""What ``hil resim`` reads of a log: states, detections, commands, camera, platform.

From a hil-native log (``hil land --record``, ``hil up --record``): the aircraft's
``hil_msgs/msg/UavState`` (`topics.UAV_STATE`), the runner's detections
(`topics.DETECTION`) and flight commands (`topics.FLIGHT_CONTROL`), the camera's
``CameraInfo`` (its focal lengths and size make the camera model; without one the
``hil`` metadata's ``camera_profile``, else the default profile), and, when asked
for, a platform pose topic (``geometry_msgs/PoseStamped``, ``PoseWithCovariance-
Stamped``, ``PointStamped`` or ``nav_msgs/Odometry``, ROS 1 or ROS 2 names). Stamps
are the messages' ``header.stamp``. A command is stamped with its frame's capture and
takes effect at the runner's next decision tick, the first multiple of 125 ms of stream
time at or after the capture (`hil.core.schedule`): exactly its log time in a
``hil land`` recording, and the tick the bridge applies it at in ``hil up --lockstep``,
whose log times are the wall clock's.

The simulator's truth (`hil.record.PLATFORM_TRUTH`) is read apart, only to measure
the reconstruction's error; the reconstruction never sees it, nor the scenario in
the metadata.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil import topics
from hil.core.camera import MAVIC_AIR_LIVE, PROFILES, CameraProfile
from hil.core.geometry import BBox
from hil.core.schedule import PROCESSED_FPS, decision_period_ns
from hil.log.reader import open_log
from hil.log.topic_map import PRESETS
from hil.msgs.cdr import stamp_ns
from hil.record import PLATFORM_TRUTH
from hil.resim.errors import ResimError
from hil.resim.track import Sighting
from hil.resim.wind import CommandSample, StateSample

__all__ = [
    "POSE_TYPES",
    "LogData",
    "UavSample",
    "check_platform_topic",
    "command_of",
    "detection_box",
    "finish",
    "pose_xy",
    "profile_of_info",
    "read_log",
    "ros2_name",
]

#: Platform pose types ``--platform-topic`` takes, with the path to the position.
POSE_TYPES: dict[str, str] = {
    "geometry_msgs/msg/PoseStamped": "pose.position",
    "geometry_msgs/msg/PoseWithCovarianceStamped": "pose.pose.position",
    "geometry_msgs/msg/PointStamped": "point",
    "nav_msgs/msg/Odometry": "pose.pose.position",
}


@dataclass(frozen=True, slots=True)
class UavSample:
    """One logged aircraft state.

    Attributes:
        t_ns: Stamp.
        position: World (x, y, z), m.
        velocity: World (vx, vy, vz), m/s.
        yaw_deg: Yaw, CCW from east.
        gimbal_pitch_deg: Gimbal pitch.
        landed: On the ground.
        land_requested: The land flag has latched.
    """

    t_ns: int
    position: tuple[float, float, float]
    velocity: tuple[float, float, float]
    yaw_deg: float
    gimbal_pitch_deg: float
    landed: bool
    land_requested: bool


@dataclass(frozen=True, slots=True)
class Sources:
    """Where a re-simulation took the aircraft's place and the detections from.

    Attributes:
        aircraft: ``uav_state`` (hil's ``UavState``), ``position`` (a topic map's
            position stream) or ``velocity`` (its velocity stream integrated).
        aircraft_topic: The topic it came from.
        detections: ``recorded`` (the log's) or ``detected`` (run over its frames).
        detector: The detector run, when ``detected``.
    """

    aircraft: str = "uav_state"
    aircraft_topic: str = topics.UAV_STATE
    detections: str = "recorded"
    detector: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``reconstruction`` keys of ``hil-resim`` (docs/json.md)."""
        return {
            "aircraft_source": self.aircraft,
            "aircraft_topic": self.aircraft_topic,
            "detections_source": self.detections,
            "detections_detector": self.detector,
        }


@dataclass(slots=True)
class LogData:
    """What a re-simulation needs of a log.

    Attributes:
        path: The log.
        states: Aircraft states by stamp.
        sightings: Processed frames (a state and a detection at the same stamp).
        detections: Detections found (a box), of all detection messages.
        commands: Flight commands, by when they took effect.
        profile: The camera model.
        profile_source: Where it came from (``camera_info``, ``metadata``, ``default``).
        platform_poses: ``(t_ns, x, y)`` of the platform topic, when one was named.
        truth: ``(t_ns, x, y)`` of the simulator's truth, when the log has it.
        speed_mps: The controller's speed from the metadata (None: not recorded).
        state_jitter_s: How far a state's stamp may be off its instant, s (std; 0 on
            hil's stream time; a field log's from its own stamps).
        command_jitter_s: The same for the commands' stamps, s.
        notes: What was assumed.
        sources: Where the aircraft's place and the detections came from.
    """

    path: str
    states: list[UavSample] = field(default_factory=list)
    sightings: list[Sighting] = field(default_factory=list)
    detections: int = 0
    commands: list[CommandSample] = field(default_factory=list)
    profile: CameraProfile = MAVIC_AIR_LIVE
    profile_source: str = "default"
    platform_poses: list[tuple[int, float, float]] = field(default_factory=list)
    truth: list[tuple[int, float, float]] = field(default_factory=list)
    speed_mps: float | None = None
    state_jitter_s: float = 0.0
    command_jitter_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    sources: Sources = field(default_factory=Sources)

    def state_samples(self) -> list[StateSample]:
        """The states as the wind estimate takes them."""
        return [
            StateSample(s.t_ns, s.velocity[0], s.velocity[1], s.yaw_deg, s.landed)
            for s in self.states
        ]


def profile_of_info(msg: Any, where: str) -> CameraProfile:
    """A pinhole profile with CameraInfo's size and focal lengths (principal point W/2, H/2).

    Args:
        msg: The ``sensor_msgs/CameraInfo``.
        where: The log and topic, for the error.

    Returns:
        A built-in profile when one matches, else one made from the message.

    Raises:
        ResimError: A size or focal length that makes no camera (zero, negative, NaN).
    """
    width, height = int(msg.width), int(msg.height)
    k = [float(v) for v in msg.k]
    fx, fy = (k[0], k[4]) if len(k) >= 5 else (math.nan, math.nan)
    if width <= 0 or height <= 0 or not all(math.isfinite(f) and f > 0 for f in (fx, fy)):
        raise ResimError(
            f"{where}: CameraInfo makes no camera: expected width, height > 0 and focal "
            f"lengths k[0], k[4] > 0, found {width}x{height}, fx {fx!r}, fy {fy!r}"
        )
    for p in PROFILES.values():
        if (p.width, p.height) == (width, height) and math.isclose(p.fx, fx, rel_tol=1e-6):
            return p
    hfov = math.degrees(2 * math.atan(width / 2 / fx))
    vfov = math.degrees(2 * math.atan(height / 2 / fy))
    return CameraProfile("camera_info", width, height, hfov, vfov)


def pose_xy(msg: Any, typename: str) -> tuple[float, float]:
    """The x, y of a platform pose message (one of `POSE_TYPES`, ROS 1 or ROS 2 name)."""
    for name in POSE_TYPES[ros2_name(typename)].split("."):
        msg = getattr(msg, name)
    return float(msg.x), float(msg.y)


def check_platform_topic(path: str | Path, have: dict[str, str], topic: str) -> None:
    """Raise unless ``--platform-topic`` names a pose topic of the log.

    Args:
        path: The log.
        have: Its topics and their types.
        topic: The topic named.

    Raises:
        ResimError: The topic is missing or not one of `POSE_TYPES`.
    """
    if topic not in have:
        raise ResimError(
            f"{path}: --platform-topic {topic!r} is not in the log; it has {sorted(have)}"
        )
    if ros2_name(have[topic]) not in POSE_TYPES:
        raise ResimError(
            f"{path}: --platform-topic {topic!r} is {have[topic]}, "
            f"expected one of {', '.join(POSE_TYPES)}"
        )


def detection_box(d: Any) -> BBox | None:
    """A ``hil_msgs/Detection``'s box, None when nothing was found or the box is empty."""
    if not d.found:
        return None
    box = BBox(float(d.xmin), float(d.ymin), float(d.xmax), float(d.ymax))
    # `not a < b` is also true of NaN: a box that is not finite is no box.
    return box if box.xmax > box.xmin and box.ymax > box.ymin else None


def command_of(d: Any, period_ns: int) -> CommandSample:
    """A ``hil_msgs/FlightControl`` as the wind estimate takes it: at its decision tick.

    Args:
        d: The command.
        period_ns: The decision period; the command takes effect at the first
            multiple of it at or after its stamp (module docstring).

    Returns:
        The command sample.
    """
    return CommandSample(
        -(-stamp_ns(d.header) // period_ns) * period_ns,
        float(d.roll),
        float(d.pitch),
        velocity=int(d.roll_pitch_mode) == 1,
        body=int(d.coordinate_system) == 1,
    )


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _one_per_stamp(
    samples: list[tuple[int, float, float]],
) -> list[tuple[int, float, float]]:
    """Sorted, finite, one sample per stamp (the last logged): interpolation divides by gaps."""
    return sorted({t: (t, x, y) for t, x, y in samples if _finite(x, y)}.values())


def finish(data: LogData) -> None:
    """What both readers do last: drop what is not finite, one sample per stamp.

    A state (and its sighting) with a value that is not finite is left out and noted:
    a NaN would reach the written path. Truth and platform poses keep one finite
    sample per stamp.

    Args:
        data: The data read, changed in place.
    """
    good = [
        s for s in data.states if _finite(*s.position, *s.velocity, s.yaw_deg, s.gimbal_pitch_deg)
    ]
    if len(good) < len(data.states):
        data.notes.append(
            f"aircraft: {len(data.states) - len(good)} states with a value that is not "
            "finite left out"
        )
        kept = {s.t_ns for s in good}
        data.sightings = [s for s in data.sightings if s.stamp_ns in kept]
    data.states = sorted(good, key=lambda s: s.t_ns)
    data.truth = _one_per_stamp(data.truth)
    data.platform_poses = _one_per_stamp(data.platform_poses)


def ros2_name(typename: str) -> str:
    """``pkg/Name`` (ROS 1) as ``pkg/msg/Name``."""
    pkg, _, name = typename.partition("/")
    return typename if "/msg/" in typename else f"{pkg}/msg/{name}"


def read_log(path: str | Path, platform_topic: str | None = None) -> LogData:
    """Read what a re-simulation needs.

    Args:
        path: An MCAP file, ROS 1 bag or ROS 2 bag folder.
        platform_topic: A platform pose topic to reconstruct from instead of the
            detections.

    Returns:
        The data.

    Raises:
        ResimError: No aircraft state, an unknown or unfit platform topic.
        LogError: Not a readable log.
    """
    if not Path(path).exists():
        raise ResimError(f"{path}: no such log")
    data = LogData(path=str(path))
    with open_log(path) as reader:
        have = reader.topics
        if topics.UAV_STATE not in have:
            raise ResimError(
                f"{path}: no aircraft state {topics.UAV_STATE!r} (hil_msgs/msg/UavState); "
                f"a field log needs --topic-map MAP.toml or a preset ({', '.join(PRESETS)}); "
                f"the log has {sorted(have)}"
            )
        if platform_topic is not None:
            check_platform_topic(path, have, platform_topic)
        boxes: dict[int, BBox | None] = {}
        wanted = [topics.UAV_STATE, topics.DETECTION, topics.FLIGHT_CONTROL, topics.CAMERA_INFO]
        wanted += [PLATFORM_TRUTH] + ([platform_topic] if platform_topic else [])
        info = None
        raw_commands: list[Any] = []
        for msg in reader.messages(topics=[t for t in wanted if t in have]):
            d = msg.decode()
            if msg.topic == topics.UAV_STATE:
                s = stamp_ns(d.header)
                data.states.append(
                    UavSample(
                        s,
                        (float(d.position.x), float(d.position.y), float(d.position.z)),
                        (float(d.velocity.x), float(d.velocity.y), float(d.velocity.z)),
                        float(d.yaw_deg),
                        float(d.gimbal_pitch_deg),
                        bool(d.landed),
                        bool(d.land_requested),
                    )
                )
            elif msg.topic == topics.DETECTION:
                boxes[stamp_ns(d.header)] = detection_box(d)
            elif msg.topic == topics.FLIGHT_CONTROL:
                raw_commands.append(d)
            elif msg.topic == topics.CAMERA_INFO and info is None:
                info = d
            elif msg.topic == PLATFORM_TRUTH and msg.topic != platform_topic:
                data.truth.append((stamp_ns(d.header), float(d.point.x), float(d.point.y)))
            if platform_topic is not None and msg.topic == platform_topic:
                data.platform_poses.append((stamp_ns(d.header), *pose_xy(d, msg.typename)))
        meta = reader.metadata.get("hil", {})
    data.states.sort(key=lambda s: s.t_ns)
    period = decision_period_ns(PROCESSED_FPS)
    data.commands = [command_of(d, period) for d in raw_commands]
    if info is not None:
        where = f"{path}: {topics.CAMERA_INFO}"
        data.profile, data.profile_source = profile_of_info(info, where), "camera_info"
    elif meta.get("camera_profile") in PROFILES:
        data.profile, data.profile_source = PROFILES[meta["camera_profile"]], "metadata"
    else:
        data.notes.append(
            f"camera: no CameraInfo and no recorded profile, using {MAVIC_AIR_LIVE.name}"
        )
    by_stamp = {s.t_ns: s for s in data.states}
    data.detections = sum(b is not None for b in boxes.values())
    for stamp, box in sorted(boxes.items()):
        state = by_stamp.get(stamp)
        if state is None:
            continue  # a detection needs the aircraft's pose at its frame's capture
        data.sightings.append(
            Sighting(stamp, state.position, state.yaw_deg, state.gimbal_pitch_deg, box)
        )
    try:
        speed = float(meta["speed_mps"])
        data.speed_mps = speed if math.isfinite(speed) and speed > 0 else None
    except (KeyError, ValueError):
        data.speed_mps = None
    finish(data)
    return data
