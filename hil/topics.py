"""Topic names and their message types: the arrows of docs/architecture.md §1.

Names follow ROS 2 conventions (leading slash here; the rmw_zenoh key drops it).
Every message on them carries ``header.stamp`` in stream time and the camera
``frame_seq`` it descends from.
"""

from __future__ import annotations

__all__ = [
    "CAMERA_IMAGE",
    "CAMERA_IMAGE_RAW",
    "CAMERA_INFO",
    "CLOCK",
    "CLOCK_ACK",
    "DETECTION",
    "DIGEST_TOPICS",
    "FLIGHT_CONTROL",
    "GIMBAL_ROTATION",
    "IMAGE_ANNOTATIONS",
    "STAGE_TIMING",
    "TARGET_ESTIMATE",
    "TOPIC_TYPES",
    "TOUCHDOWN",
    "UAV_STATE",
]

CAMERA_IMAGE = "/camera/image/compressed"
CAMERA_IMAGE_RAW = "/camera/image"
CAMERA_INFO = "/camera/camera_info"
UAV_STATE = "/uav/state"
DETECTION = "/hil/detection"
TARGET_ESTIMATE = "/hil/target_estimate"
FLIGHT_CONTROL = "/dji/flight_control"
GIMBAL_ROTATION = "/dji/gimbal_rotation"
STAGE_TIMING = "/hil/stage_timing"
IMAGE_ANNOTATIONS = "/hil/annotations"

#: The run's own topics, beside the pipeline's streams (no ``frame_seq``; not in
#: `TOPIC_TYPES`, which the live view serves): the launcher's lockstep clock, the
#: nodes' acks of its ticks (`hil.bus.clock`), the bridge's end-of-run touchdown report.
CLOCK = "/clock"
CLOCK_ACK = "/hil/clock_ack"
TOUCHDOWN = "/hil/touchdown"
#: ``hil up``'s own heartbeat, which it hears to tell its own lag from a node's stall
#: (`hil.up.hearing.SelfBeat`); a ``--record`` log carries it, as every topic.
LAUNCHER_BEAT = "/hil/launcher_beat"

TOPIC_TYPES: dict[str, str] = {
    CAMERA_IMAGE: "sensor_msgs/msg/CompressedImage",
    CAMERA_IMAGE_RAW: "sensor_msgs/msg/Image",
    CAMERA_INFO: "sensor_msgs/msg/CameraInfo",
    UAV_STATE: "hil_msgs/msg/UavState",
    DETECTION: "hil_msgs/msg/Detection",
    TARGET_ESTIMATE: "hil_msgs/msg/TargetEstimate",
    FLIGHT_CONTROL: "hil_msgs/msg/FlightControl",
    GIMBAL_ROTATION: "hil_msgs/msg/GimbalRotation",
    STAGE_TIMING: "hil_msgs/msg/StageTiming",
    IMAGE_ANNOTATIONS: "foxglove_msgs/msg/ImageAnnotations",
}

#: The pipeline's outputs that the determinism digest covers, in the order they are
#: emitted per processed frame. Stage timings are wall-clock measurements and are
#: left out on purpose (docs/architecture.md §4: measured, never part of the deterministic stream).
DIGEST_TOPICS: tuple[str, ...] = (DETECTION, TARGET_ESTIMATE, FLIGHT_CONTROL, GIMBAL_ROTATION)
