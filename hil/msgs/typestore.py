"""The typestore: ROS 2 Jazzy's standard types plus hil_msgs and foxglove_msgs.

One `rosbags` typestore serves the whole process. It starts from rosbags' ROS 2
Jazzy store and registers the ``.msg`` files shipped in ``hil/msgs/definitions``
(``hil_msgs`` and the ``foxglove_msgs`` types that Jazzy's store lacks). The same
store gives the schema text written to MCAP logs (`msgdef`), the RIHS01 type hash
(`rihs01`) and the DDS type name (`dds_type_name`) used in rmw_zenoh key
expressions.
"""

from __future__ import annotations

import functools
import re
import threading
from importlib.resources import files
from typing import TYPE_CHECKING

from rosbags.typesys import Stores, get_types_from_msg
from rosbags.typesys import get_typestore as _rosbags_typestore

from hil.msgs.errors import UnknownTypeError

if TYPE_CHECKING:
    from rosbags.interfaces.typing import Typesdict
    from rosbags.typesys.store import Typestore

__all__ = [
    "CAMERA_INFO",
    "CIRCLE_ANNOTATION",
    "CLOCK",
    "COLOR",
    "COMPRESSED_IMAGE",
    "DETECTION",
    "DURATION",
    "FLIGHT_CONTROL",
    "FOXGLOVE_TYPES",
    "GIMBAL_ROTATION",
    "HEADER",
    "HIL_TYPES",
    "IMAGE",
    "IMAGE_ANNOTATIONS",
    "POINT",
    "POINT2",
    "POINTS_ANNOTATION",
    "STAGE_TIMING",
    "TARGET_ESTIMATE",
    "TEXT_ANNOTATION",
    "TIME",
    "UAV_STATE",
    "VECTOR3",
    "dds_type_name",
    "get_typestore",
    "has_type",
    "msgdef",
    "rihs01",
    "typename_from_dds",
]

# hil's own messages (hil/msgs/definitions/hil_msgs/msg).
DETECTION = "hil_msgs/msg/Detection"
TARGET_ESTIMATE = "hil_msgs/msg/TargetEstimate"
FLIGHT_CONTROL = "hil_msgs/msg/FlightControl"
GIMBAL_ROTATION = "hil_msgs/msg/GimbalRotation"
UAV_STATE = "hil_msgs/msg/UavState"
STAGE_TIMING = "hil_msgs/msg/StageTiming"

# Standard ROS 2 types (rosbags' Jazzy store).
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
CLOCK = "rosgraph_msgs/msg/Clock"
HEADER = "std_msgs/msg/Header"
TIME = "builtin_interfaces/msg/Time"
DURATION = "builtin_interfaces/msg/Duration"
POINT = "geometry_msgs/msg/Point"
VECTOR3 = "geometry_msgs/msg/Vector3"

# Foxglove's image overlay (hil/msgs/definitions/foxglove_msgs/msg).
IMAGE_ANNOTATIONS = "foxglove_msgs/msg/ImageAnnotations"
CIRCLE_ANNOTATION = "foxglove_msgs/msg/CircleAnnotation"
POINTS_ANNOTATION = "foxglove_msgs/msg/PointsAnnotation"
TEXT_ANNOTATION = "foxglove_msgs/msg/TextAnnotation"
POINT2 = "foxglove_msgs/msg/Point2"
COLOR = "foxglove_msgs/msg/Color"

#: Every hil_msgs type, in a fixed order.
HIL_TYPES: tuple[str, ...] = (
    DETECTION,
    TARGET_ESTIMATE,
    FLIGHT_CONTROL,
    GIMBAL_ROTATION,
    UAV_STATE,
    STAGE_TIMING,
)

#: The foxglove_msgs types hil registers.
FOXGLOVE_TYPES: tuple[str, ...] = (
    IMAGE_ANNOTATIONS,
    CIRCLE_ANNOTATION,
    POINTS_ANNOTATION,
    TEXT_ANNOTATION,
    POINT2,
    COLOR,
)

_LOCK = threading.Lock()
_STORE: Typestore | None = None

# ROS 2 interface names: package/msg/Name (REP 144 package, CamelCase type).
_TYPENAME = re.compile(r"^([a-z][a-z0-9_]*)/(msg|srv|action)/([A-Z][A-Za-z0-9_]*)$")
_DDS_NAME = re.compile(r"^([a-z][a-z0-9_]*)::(msg|srv|action)::dds_::([A-Z][A-Za-z0-9_]*)_$")


def _shipped_types() -> Typesdict:
    """Parse every ``.msg`` file under ``hil/msgs/definitions``.

    Returns:
        The parse trees, keyed by type name (``package/msg/Name``).
    """
    types: Typesdict = {}
    root = files("hil.msgs").joinpath("definitions")
    # Sorted so that registration order, and so the generated code, never varies.
    for package in sorted(root.iterdir(), key=lambda p: p.name):
        msgdir = package.joinpath("msg")
        if not msgdir.is_dir():
            continue
        for path in sorted(msgdir.iterdir(), key=lambda p: p.name):
            if path.name.endswith(".msg"):
                name = f"{package.name}/msg/{path.name.removesuffix('.msg')}"
                types.update(get_types_from_msg(path.read_text(encoding="utf-8"), name))
    return types


def get_typestore() -> Typestore:
    """Return the process-wide typestore (built on first use, then cached).

    Returns:
        rosbags' ROS 2 Jazzy store with hil_msgs and foxglove_msgs registered.
    """
    global _STORE  # one store per process, built lazily
    if _STORE is None:
        # Locked: two threads building two stores would hand out two sets of classes.
        with _LOCK:
            if _STORE is None:
                store = _rosbags_typestore(Stores.ROS2_JAZZY)
                shipped = _shipped_types()
                # Jazzy may one day carry some of these; rosbags refuses only a
                # conflicting definition, so register only what is missing.
                store.register({k: v for k, v in shipped.items() if k not in store.fielddefs})
                _STORE = store
    return _STORE


def has_type(typename: str) -> bool:
    """Return whether the typestore knows ``typename`` (e.g. ``std_msgs/msg/Header``)."""
    return typename in get_typestore().fielddefs


def _require(typename: str) -> Typestore:
    """Return the typestore, or raise `UnknownTypeError` if it lacks ``typename``."""
    store = get_typestore()
    if typename not in store.fielddefs:
        raise UnknownTypeError(typename)
    return store


@functools.cache
def msgdef(typename: str) -> str:
    """Return the ``ros2msg`` schema text of a type, dependencies concatenated.

    The layout is rosbag2's: the type's own fields, then for each dependency a
    line of 80 ``=``, ``MSG: package/Name`` and its fields. This is what an MCAP
    schema record with encoding ``ros2msg`` holds.

    Args:
        typename: A registered type, e.g. ``hil_msgs/msg/Detection``.

    Returns:
        The schema text.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
    """
    text, _ = _require(typename).generate_msgdef(typename, ros_version=2)
    return str(text)


@functools.cache
def rihs01(typename: str) -> str:
    """Return the REP 2016 type hash, ``RIHS01_`` and 64 hex digits.

    Args:
        typename: A registered type.

    Returns:
        The hash, as rmw_zenoh puts it in key expressions and rosbag2 in metadata.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
    """
    return str(_require(typename).hash_rihs01(typename))


def dds_type_name(typename: str) -> str:
    """Return the DDS type name that rmw_zenoh puts in key expressions.

    Example: ``sensor_msgs/msg/CompressedImage`` gives
    ``sensor_msgs::msg::dds_::CompressedImage_``.

    Args:
        typename: A registered type.

    Returns:
        The DDS type name.

    Raises:
        UnknownTypeError: The typestore does not know ``typename``.
    """
    _require(typename)
    match = _TYPENAME.match(typename)
    if match is None:
        raise UnknownTypeError(typename)
    package, kind, name = match.groups()
    return f"{package}::{kind}::dds_::{name}_"


def typename_from_dds(dds_name: str) -> str:
    """Return the ROS 2 type name of a DDS type name; the inverse of `dds_type_name`.

    Args:
        dds_name: E.g. ``sensor_msgs::msg::dds_::CompressedImage_``.

    Returns:
        E.g. ``sensor_msgs/msg/CompressedImage``.

    Raises:
        UnknownTypeError: ``dds_name`` is not a DDS type name of a registered type.
    """
    match = _DDS_NAME.match(dds_name)
    if match is None:
        raise UnknownTypeError(dds_name)
    package, kind, name = match.groups()
    typename = f"{package}/{kind}/{name}"
    _require(typename)
    return typename
