"""The camera's capture path: scene → render → encode → `Frame`, and frames on the wire.

Every camera frame that hil renders goes through `SceneCamera`: the closed loop of
`hil land` (`hil.land.run_landing`) and the virtual camera adapter; a video file's
frames take its last step, `frame_of_image` (the encode).
Every frame that reaches the pipeline from a topic or a log goes through
`frame_from_message`: the Jetson runner's subscription and `hil replay`. So the
three settings of the loop (in process, over Zenoh, replayed) see the same pixels
from the same scene and seed.

Random streams: each camera frame's render noise comes from a child of the scenario
seed's render stream keyed by the frame's index (`frame_rng`), so that neither the
render options nor rendering more frames moves any other draw. The scenery (ground
texture and the sensor-noise tile) uses the fixed `SCENERY_SEED`: every run flies
over the same ground, the texture is built once per process, and the noise still
differs per seed through the per-frame offsets drawn from the render stream.

With a JPEG quality of 1-100 a frame goes through the same JPEG encode (and, at the
pipeline's decode stage, decode) that it gets on the wire; with 0 it travels raw, as
on a ``sensor_msgs/Image`` topic.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hil import topics
from hil.core.camera import CameraProfile
from hil.core.controller import Telemetry
from hil.errors import HilError
from hil.msgs.cdr import header, new
from hil.pipeline import Frame
from hil.sim.codec import encode_frame
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.target_box import PlatformPose
from hil.sim.world import STREAM_RENDER, WorldState, telemetry_of

__all__ = [
    "IMAGE_FRAME_ID",
    "SCENERY_SEED",
    "FrameMessageError",
    "SceneCamera",
    "camera_info_message",
    "frame_from_message",
    "frame_message",
    "frame_of_image",
    "frame_rng",
]

#: Seed of the renderer's scenery (ground texture, noise tile), the same for every run.
SCENERY_SEED = 0
#: ``header.frame_id`` of the camera's images and CameraInfo.
IMAGE_FRAME_ID = "camera_optical"
#: Raw image encodings a frame may arrive in, and their channels.
_ENCODINGS = {"bgr8": 3, "rgb8": 3, "mono8": 1}


class FrameMessageError(HilError):
    """A camera message that holds no usable image (bad encoding or size)."""


def frame_rng(seed: int, index: int) -> np.random.Generator:
    """The render-noise generator of camera frame ``index``.

    One child of the seed's render stream per frame, so that a frame's noise does
    not depend on which other frames were rendered.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAM_RENDER, index)))


def frame_of_image(
    index: int, stamp_ns: int, telemetry: Telemetry, image: NDArray[np.uint8], quality: int
) -> Frame:
    """The encode step: a BGR image as the frame the camera sends.

    Args:
        index: Frame sequence number.
        stamp_ns: Capture stamp.
        telemetry: The aircraft state at the capture.
        image: (H, W, 3) BGR.
        quality: JPEG quality 1-100, or 0 to send the frame raw.

    Returns:
        A compressed frame (quality > 0) or a raw one.
    """
    if quality > 0:
        fmt, data = encode_frame(image, quality)
        return Frame(index, stamp_ns, telemetry, format=fmt, data=data)
    return Frame(index, stamp_ns, telemetry, image=image)


class SceneCamera:
    """The simulated gimbal camera: renders, encodes and stamps frames of a scenario.

    Args:
        profile: The camera.
        options: The scenario's render options.
        seed: The scenario seed (the per-frame render noise, `frame_rng`).
        quality: JPEG quality 1-100, 0 raw (default: ``options.jpeg_quality``).
    """

    def __init__(
        self,
        profile: CameraProfile,
        options: RenderOptions,
        seed: int,
        quality: int | None = None,
    ) -> None:
        self.profile = profile
        self.seed = seed
        self.quality = options.jpeg_quality if quality is None else quality
        self._renderer = Renderer(profile, options, SCENERY_SEED)

    def capture(
        self,
        index: int,
        stamp_ns: int,
        position: tuple[float, float, float],
        yaw_deg: float,
        gimbal_pitch_deg: float,
        platform: PlatformPose,
        telemetry: Telemetry,
    ) -> Frame:
        """Render frame ``index`` from a camera pose and encode it.

        Args:
            index: Frame sequence number (it picks the render noise).
            stamp_ns: Capture stamp.
            position: Camera centre, world metres.
            yaw_deg: Camera yaw, degrees CCW from +x.
            gimbal_pitch_deg: Gimbal pitch, 0 level, -90 down.
            platform: The platform's pose at the capture.
            telemetry: What the frame carries as the aircraft state.

        Returns:
            The frame as the camera sends it.
        """
        image = self._renderer.render(
            position, yaw_deg, gimbal_pitch_deg, platform, frame_rng(self.seed, index)
        )
        return frame_of_image(index, stamp_ns, telemetry, image, self.quality)

    def capture_state(self, index: int, stamp_ns: int, state: WorldState) -> Frame:
        """Render frame ``index`` from the world at its capture stamp (`capture`)."""
        uav, platform = state.uav, state.platform
        return self.capture(
            index,
            stamp_ns,
            (uav.x, uav.y, uav.z),
            uav.yaw_deg,
            state.gimbal.pitch_deg,
            PlatformPose(platform.x, platform.y, platform.heading_deg),
            telemetry_of(state),
        )


def frame_message(frame: Frame) -> tuple[str, str, Any]:
    """The frame as its topic carries it: raw ``Image`` (bgr8) or ``CompressedImage``.

    Returns:
        ``(topic, type name, message)``.
    """
    hdr = header(frame.stamp_ns, IMAGE_FRAME_ID)
    if frame.image is not None:
        h, w = frame.image.shape[:2]
        raw = topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
        msg = new(
            raw,
            header=hdr,
            height=h,
            width=w,
            encoding="bgr8",
            is_bigendian=0,
            step=3 * w,
            data=frame.image.tobytes(),
        )
        return topics.CAMERA_IMAGE_RAW, raw, msg
    compressed = topics.TOPIC_TYPES[topics.CAMERA_IMAGE]
    msg = new(compressed, header=hdr, format=frame.format, data=frame.data)
    return topics.CAMERA_IMAGE, compressed, msg


def camera_info_message(profile: CameraProfile, stamp_ns: int) -> Any:
    """``sensor_msgs/msg/CameraInfo`` of an ideal pinhole profile (no distortion)."""
    fx, fy, cx, cy = profile.fx, profile.fy, profile.cx, profile.cy
    return new(
        topics.TOPIC_TYPES[topics.CAMERA_INFO],
        header=header(stamp_ns, IMAGE_FRAME_ID),
        height=profile.height,
        width=profile.width,
        distortion_model="plumb_bob",
        d=[0.0] * 5,
        k=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
        r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
    )


def frame_from_message(
    typename: str, msg: Any, seq: int, stamp_ns: int, telemetry: Telemetry, where: str
) -> Frame:
    """The pipeline's `Frame` from a camera message off a topic or out of a log.

    Args:
        typename: ``sensor_msgs/msg/Image`` or ``sensor_msgs/msg/CompressedImage``.
        msg: The decoded message.
        seq: The frame's sequence number.
        stamp_ns: Its capture stamp.
        telemetry: The aircraft state that goes with it.
        where: Where it came from (a topic), for the error message.

    Returns:
        A raw frame (bgr8; rgb8 and mono8 are converted) or a compressed one (its
        bytes are decoded by the pipeline's decode stage).

    Raises:
        FrameMessageError: A raw image's encoding or size is not one it can hold.
    """
    if typename != topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]:
        return Frame(seq, stamp_ns, telemetry, format=str(msg.format), data=bytes(msg.data))
    enc = str(msg.encoding).lower()
    channels = _ENCODINGS.get(enc)
    if channels is None:
        raise FrameMessageError(
            f"{where}: image encoding {msg.encoding!r} is not one of bgr8, rgb8, mono8"
        )
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    buf = np.asarray(msg.data, dtype=np.uint8)
    if step < width * channels or buf.size != height * step:
        raise FrameMessageError(
            f"{where}: image of {buf.size} bytes does not hold "
            f"{height} rows of step {step} ({width} x {enc})"
        )
    img = buf.reshape(height, step)[:, : width * channels].reshape(height, width, channels)
    if enc != "bgr8":
        code = cv2.COLOR_RGB2BGR if enc == "rgb8" else cv2.COLOR_GRAY2BGR
        img = np.asarray(cv2.cvtColor(img, code), dtype=np.uint8)
    return Frame(seq, stamp_ns, telemetry, image=np.ascontiguousarray(img))
