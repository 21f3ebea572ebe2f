"""Topic maps: which topics of a field log are the camera, telemetry and commands.

Field logs name their topics as their recorder did. A small TOML file maps them
onto the roles the replay needs::

    [topics]
    camera = "/dji/camera/compressed"    # CompressedImage or raw sensor_msgs/msg/Image
    camera_raw = "/dji/camera/image"     # raw frames, used when `camera` is absent
    camera_info = "/dji/camera/camera_info"
    telemetry = "/dji/state"             # hil_msgs/msg/UavState
    flight_control = "/dji/flight_control"
    gimbal = "/dji/gimbal_rotation"
    detection = "/hil/detection"         # recorded outputs to compare with
    estimate = "/hil/target_estimate"

    [camera]
    profile = "mavic-air-live"

Every key is optional; the defaults are hil's own topic names (`hil.topics`).
`check_topic_map` checks a map against a log: the camera and telemetry must be
there, and so must every topic the file names explicitly.

A log whose aircraft state is in standard ROS messages (one quantity per topic, as
a flight controller's wrapper publishes it) gives a ``[telemetry]`` section instead
of ``topics.telemetry``: field by field, with units and frames said
(`hil.log.telemetry_spec`). `PRESETS` are maps shipped with hil (``hil/log/presets``,
listed by `hil.log.topic_presets`): ``dji-osdk`` (the DJI Onboard SDK ROS wrapper's
subscription path), ``dji-osdk-broadcast`` (its M100 broadcast path),
``dji-osdk-ros4`` (OSDK-ROS 4.x), ``mavros`` and ``mavros-gimbal-v2`` (PX4 or
ArduPilot through MAVROS) and ``hil`` (hil's own logs, the defaults); ``--topic-map
NAME`` takes one. A camera named ``/cam`` is also found as image_transport's
``/cam/compressed`` (`compressed_topic`).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil import topics as hil_topics
from hil.log.errors import TopicMapError
from hil.log.telemetry_spec import TelemetrySpec, check_spec, telemetry_from_mapping
from hil.log.topic_presets import PRESETS, preset_text
from hil.msgs.typestore import (
    CAMERA_INFO,
    COMPRESSED_IMAGE,
    DETECTION,
    FLIGHT_CONTROL,
    GIMBAL_ROTATION,
    IMAGE,
    TARGET_ESTIMATE,
    UAV_STATE,
)

if TYPE_CHECKING:
    from hil.log.reader import LogReader

__all__ = [
    "PRESETS",
    "ROLE_TYPES",
    "TopicMap",
    "check_topic_map",
    "compressed_topic",
    "how_to_map",
    "load_topic_map",
    "preset_text",
]

DEFAULT_SOURCE = "<default topic map>"

#: The message types each role accepts.
ROLE_TYPES: dict[str, tuple[str, ...]] = {
    "camera": (COMPRESSED_IMAGE, IMAGE),
    "camera_raw": (IMAGE, COMPRESSED_IMAGE),
    "camera_info": (CAMERA_INFO,),
    "telemetry": (UAV_STATE,),
    "flight_control": (FLIGHT_CONTROL,),
    "gimbal": (GIMBAL_ROTATION,),
    "detection": (DETECTION,),
    "estimate": (TARGET_ESTIMATE,),
}

#: Roles a replay cannot do without.
REQUIRED_ROLES: tuple[str, ...] = ("camera", "telemetry")

# Raw frames are recorded on their own topic; a log may carry either.
_CAMERA_RAW = getattr(hil_topics, "CAMERA_IMAGE_RAW", "/camera/image")

#: The camera profile when the map names none.
DEFAULT_PROFILE = "mavic-air-live"


@dataclass(frozen=True)
class TopicMap:
    """Which topic plays which role; defaults are hil's own topic names.

    Attributes:
        camera: Camera frames (``CompressedImage`` or raw ``Image``).
        camera_raw: Where to look for frames when ``camera`` is not in the log.
        camera_info: Camera calibration (``CameraInfo``).
        telemetry: Aircraft and gimbal state (``hil_msgs/msg/UavState``).
        flight_control: Recorded flight commands, compared with the replay's.
        gimbal: Recorded gimbal commands, compared with the replay's.
        detection: Recorded detections, compared with the replay's.
        estimate: Recorded target estimates, compared with the replay's.
        camera_profile: ``[camera] profile``, a `hil.core.camera.PROFILES` name,
            or None to keep the caller's default.
        source: The file it was loaded from (for messages).
        explicit: The roles the file set.
        telemetry_spec: The ``[telemetry]`` section, or None: the state is then
            the ``telemetry`` topic's ``UavState``.
    """

    camera: str = hil_topics.CAMERA_IMAGE
    camera_raw: str = _CAMERA_RAW
    camera_info: str = hil_topics.CAMERA_INFO
    telemetry: str = hil_topics.UAV_STATE
    flight_control: str = hil_topics.FLIGHT_CONTROL
    gimbal: str = hil_topics.GIMBAL_ROTATION
    detection: str = hil_topics.DETECTION
    estimate: str = hil_topics.TARGET_ESTIMATE
    camera_profile: str | None = None
    source: str = DEFAULT_SOURCE
    explicit: frozenset[str] = field(default_factory=frozenset)
    telemetry_spec: TelemetrySpec | None = None

    @property
    def profile(self) -> str:
        """The camera profile name: ``[camera] profile``, else `DEFAULT_PROFILE`."""
        return self.camera_profile or DEFAULT_PROFILE

    def roles(self) -> dict[str, str]:
        """Return role → topic for every role."""
        return {role: getattr(self, role) for role in ROLE_TYPES}

    def camera_topic(self, reader: LogReader) -> str | None:
        """Return the log's camera topic: ``camera``, its ``/compressed``, ``camera_raw``."""
        for topic in (self.camera, compressed_topic(self.camera), self.camera_raw):
            if reader.topics.get(topic) in ROLE_TYPES["camera"]:
                return topic
        return None

    def no_camera(self, log_path: object, reader: LogReader) -> str:
        """The one line for a log without a camera topic (replay's and resim's error)."""
        return (
            f"{log_path}: no camera topic (looked for {self.camera!r} and "
            f"{self.camera_raw!r}); the log has {sorted(reader.topics)}"
        )


def compressed_topic(camera: str) -> str:
    """image_transport's compressed topic of a camera: ``<camera>/compressed``.

    A recording of image_transport's ``compressed`` transport carries the camera
    named ``/cam`` as ``sensor_msgs/CompressedImage`` (JPEG or PNG) on
    ``/cam/compressed``; a map naming the camera finds either.
    """
    return camera if camera.endswith("/compressed") else f"{camera.rstrip('/')}/compressed"


def topic_map_from_mapping(data: Mapping[str, Any], source: str = DEFAULT_SOURCE) -> TopicMap:
    """Build a `TopicMap` from parsed TOML.

    Args:
        data: The parsed document.
        source: Where it came from, for messages.

    Returns:
        The map.

    Raises:
        TopicMapError: An unknown table or key, or a value that is not a topic name.
    """
    unknown = set(data) - {"topics", "camera", "telemetry"}
    if unknown:
        key = sorted(unknown)[0]
        raise TopicMapError(
            source, key, "only the tables [topics], [camera] and [telemetry]", repr(key)
        )
    values: dict[str, Any] = {}
    table = data.get("topics", {})
    if not isinstance(table, Mapping):
        raise TopicMapError(source, "topics", "a table", repr(table))
    for key, value in table.items():
        if key not in ROLE_TYPES:
            raise TopicMapError(
                source, f"topics.{key}", f"one of {', '.join(ROLE_TYPES)}", f"unknown key {key!r}"
            )
        if not isinstance(value, str) or not value.strip() or value != value.strip():
            raise TopicMapError(
                source, f"topics.{key}", "a topic name such as '/camera/image'", repr(value)
            )
        values[key] = value
    camera = data.get("camera", {})
    if not isinstance(camera, Mapping):
        raise TopicMapError(source, "camera", "a table", repr(camera))
    for key, value in camera.items():
        if key != "profile":
            raise TopicMapError(source, f"camera.{key}", "only 'profile'", f"unknown key {key!r}")
        from hil.core.camera import PROFILES

        if value not in PROFILES:
            raise TopicMapError(
                source, "camera.profile", f"one of {', '.join(sorted(PROFILES))}", repr(value)
            )
        values["camera_profile"] = value
    section = data.get("telemetry")
    if section is not None:
        if not isinstance(section, Mapping):
            raise TopicMapError(source, "telemetry", "a table", repr(section))
        if "telemetry" in values:
            raise TopicMapError(
                source,
                "topics.telemetry",
                "either topics.telemetry (a UavState topic) or a [telemetry] section",
                "both",
            )
        values["telemetry_spec"] = telemetry_from_mapping(section, source)
    explicit = frozenset(k for k in values if k in ROLE_TYPES)
    return TopicMap(**values, source=source, explicit=explicit)


def how_to_map() -> str:
    """One line: the presets, and how to write a map (for a log without hil's topics)."""
    return (
        f"give --topic-map with a preset ({', '.join(PRESETS)}) or a TOML file naming the "
        "log's camera topic ([topics] camera) and its aircraft state ([topics] telemetry, "
        "a hil_msgs/msg/UavState topic, or a [telemetry] section of standard messages: "
        "see docs/field-logs.md)"
    )


def load_topic_map(path: str | Path | None) -> TopicMap:
    """Load a topic map file; None gives the default map.

    Args:
        path: The TOML file, or None.

    Returns:
        The map.

    Raises:
        TopicMapError: The file is not TOML or has a bad key or value.
        OSError: The file cannot be read.
    """
    if path is None:
        return TopicMap()
    from hil.errors import SourceError
    from hil.tomlfile import parse_toml, read_toml_bytes

    source = str(path)
    if source in PRESETS and not Path(path).is_file():  # a map is a file; "hil" is also a folder
        data = parse_toml(preset_text(source), f"preset {source}", SourceError)
        # A preset is not the user's file: its roles are defaults, not demands.
        tm = topic_map_from_mapping(data, f"preset {source}")
        section = tm.telemetry_spec
        if section is not None:  # a field log may not have recorded these
            section = replace(section, optional=frozenset({"commands", "position", "landed"}))
        return replace(tm, explicit=frozenset(), telemetry_spec=section)
    if not Path(path).is_file():
        # A name that is no preset and no file: say both, not just "no such file".
        raise TopicMapError(
            source,
            "--topic-map",
            f"a preset ({', '.join(PRESETS)}) or a topic map file",
            "a folder" if Path(path).is_dir() else "no such preset or file",
        )
    try:
        # hil's TOML limits (size, depth, integer digits) hold here too.
        text = read_toml_bytes(path, SourceError).decode("utf-8")
        data = parse_toml(text, source, SourceError)
    except UnicodeDecodeError as exc:
        raise TopicMapError(source, "(file)", "a TOML document", str(exc)) from None
    except SourceError as exc:
        raise TopicMapError(source, "(file)", exc.expected, exc.found_text) from None
    return topic_map_from_mapping(data, source)


def check_topic_map(
    tm: TopicMap, reader: LogReader, *, required: Collection[str] = REQUIRED_ROLES
) -> TopicMap:
    """Check a topic map against a log; resolve the camera topic when not given.

    A role must be in the log when it is required or the map's file names it;
    every role that is in the log must have one of the role's types. When the
    ``camera`` topic is not in the log but its image_transport ``/compressed`` topic
    is (`compressed_topic`), that is the camera; else, when the file does not name
    the camera and ``camera_raw`` is in the log, that one.

    Args:
        tm: The map.
        reader: The open log.
        required: Roles the log must have.

    Returns:
        The map, with the camera topic resolved.

    Raises:
        TopicMapError: A needed topic is missing (the message lists the log's
            topics) or has a type the role cannot use.
    """
    have = reader.topics
    if tm.telemetry_spec is not None:
        required = [r for r in required if r != "telemetry"]
    packed = compressed_topic(tm.camera)
    if tm.camera not in have and have.get(packed) == COMPRESSED_IMAGE:
        tm = replace(tm, camera=packed)  # image_transport's compressed transport
    if (
        "camera" not in tm.explicit
        and tm.camera not in have
        and have.get(tm.camera_raw) in ROLE_TYPES["camera"]
    ):
        tm = replace(tm, camera=tm.camera_raw)
    source = f"{tm.source} with log {reader.path}"
    listing = ", ".join(f"{t} ({have[t]})" for t in sorted(have)) or "no topics"
    for role, topic in tm.roles().items():
        if role == "camera_raw" and role not in tm.explicit:
            continue  # only a fallback
        if role == "telemetry" and tm.telemetry_spec is not None:
            continue  # the [telemetry] section says where the state is
        if topic not in have:
            if role in required or role in tm.explicit:
                hint = f"; {how_to_map()}" if tm.source == DEFAULT_SOURCE else ""
                raise TopicMapError(
                    source,
                    f"topics.{role}",
                    f"topic {topic} in the log",
                    f"it is missing; the log has {listing}{hint}",
                )
            continue
        if have[topic] not in ROLE_TYPES[role]:
            raise TopicMapError(
                source,
                f"topics.{role}",
                f"{topic} of type {' or '.join(ROLE_TYPES[role])}",
                f"type {have[topic] or '(none)'}",
            )
    if tm.telemetry_spec is not None:
        check_spec(tm.telemetry_spec, have, source)
    return tm
