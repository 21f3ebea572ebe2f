"""ROS 2 message definitions, typestore and CDR encode/decode.

hil's streams are ROS 2 messages in CDR (docs/architecture.md §3): standard types where they
exist (``sensor_msgs/msg/CompressedImage``, ``sensor_msgs/msg/CameraInfo``,
``rosgraph_msgs/msg/Clock``), ``hil_msgs/msg/*`` for the controller's own data and
``foxglove_msgs/msg/ImageAnnotations`` for the bounding-box overlay. The ``.msg``
texts live in ``hil/msgs/definitions``; `get_typestore` registers them on top of
rosbags' ROS 2 Jazzy store.

Example:
    >>> from hil.msgs import DETECTION, decode, encode, header, new
    >>> msg = new(DETECTION, header=header(1_000, "camera"), frame_seq=7, found=True)
    >>> decode(encode(msg, DETECTION), DETECTION).frame_seq
    7
"""

from __future__ import annotations

from hil.msgs.cdr import (
    ENCAPSULATION_CDR_LE,
    decode,
    encode,
    header,
    new,
    stamp_ns,
    time_msg,
    time_ns,
)
from hil.msgs.errors import MessageDecodeError, MessageEncodeError, MsgError, UnknownTypeError
from hil.msgs.typestore import (
    CAMERA_INFO,
    CIRCLE_ANNOTATION,
    CLOCK,
    COLOR,
    COMPRESSED_IMAGE,
    DETECTION,
    DURATION,
    FLIGHT_CONTROL,
    FOXGLOVE_TYPES,
    GIMBAL_ROTATION,
    HEADER,
    HIL_TYPES,
    IMAGE,
    IMAGE_ANNOTATIONS,
    POINT,
    POINT2,
    POINTS_ANNOTATION,
    STAGE_TIMING,
    TARGET_ESTIMATE,
    TEXT_ANNOTATION,
    TIME,
    UAV_STATE,
    VECTOR3,
    dds_type_name,
    get_typestore,
    has_type,
    msgdef,
    rihs01,
    typename_from_dds,
)

__all__ = [
    "CAMERA_INFO",
    "CIRCLE_ANNOTATION",
    "CLOCK",
    "COLOR",
    "COMPRESSED_IMAGE",
    "DETECTION",
    "DURATION",
    "ENCAPSULATION_CDR_LE",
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
    "MessageDecodeError",
    "MessageEncodeError",
    "MsgError",
    "UnknownTypeError",
    "dds_type_name",
    "decode",
    "encode",
    "get_typestore",
    "has_type",
    "header",
    "msgdef",
    "new",
    "rihs01",
    "stamp_ns",
    "time_msg",
    "time_ns",
    "typename_from_dds",
]
