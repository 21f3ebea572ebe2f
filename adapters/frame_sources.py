"""Where the virtual camera's frames come from: a rendered UAV state, a log, a video.

`RenderSource` renders the UAV state it is given with `hil.capture.SceneCamera`, the
capture path ``hil land`` uses, over the platform of the scenario at the state's stamp
(`hil.sim.platform.PlatformTrack`: the same platform steps as the world's, from the
same random stream, so the pixels are those of ``hil land``). `LogSource` plays the
camera topic of a recording, `VideoSource` a video file; both yield `SourceFrame`s
ready to publish, pass after pass, and raise `CameraSourceError` (one line, naming the
``--source``) when the file cannot be played. The node's loops are in
`hil_adapters.virtual_camera`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil.errors import HilError

if TYPE_CHECKING:
    from hil.core.camera import CameraProfile
    from hil.log.reader import LogReader
    from hil.sim.scenario import Scenario

__all__ = [
    "DEFAULT_VIDEO_FPS",
    "CameraSourceError",
    "LogSource",
    "RenderSource",
    "SourceFrame",
    "VideoSource",
    "profile_info",
]

#: A video file's FPS when it states none (the live view's rate, docs/architecture.md §6).
DEFAULT_VIDEO_FPS = 30.0


class CameraSourceError(HilError):
    """A frame source that cannot be played: a missing or unreadable log or video.

    Attributes:
        source: The ``--source`` value (``log:PATH`` or ``video:PATH``).
        reason: What is wrong, one line.
    """

    def __init__(self, source: str, reason: str) -> None:
        self.source = source
        self.reason = " ".join(reason.split())
        super().__init__(f"--source {source}: {self.reason}")

    def __reduce__(self) -> tuple[type[CameraSourceError], tuple[str, str]]:
        # Two arguments, not the message: unpickled it is built as raised (§10).
        return (type(self), (self.source, self.reason))


class RenderSource:
    """UAV states rendered as ``hil land`` renders them, over the scenario's platform.

    Args:
        scenario: The scenario, with the run's seed (its camera, render settings and
            platform).
        quality: 0 raw bgr8, 1-100 JPEG.
    """

    def __init__(self, scenario: Scenario, quality: int) -> None:
        from hil import topics
        from hil.capture import SceneCamera
        from hil.core.camera import profile_by_name
        from hil.core.controller import Telemetry
        from hil.sim.platform import PlatformTrack
        from hil.sim.world import STREAM_PLATFORM, stream_rng

        self.profile = profile_by_name(scenario.camera_profile)
        self.quality = quality
        self.image_topic = topics.CAMERA_IMAGE if quality > 0 else topics.CAMERA_IMAGE_RAW
        self._camera = SceneCamera(self.profile, scenario.render, scenario.seed, quality)
        # The platform is scenery: a function of the scenario, seed and time.
        self._platform = PlatformTrack(
            scenario.platform, stream_rng(scenario.seed, STREAM_PLATFORM)
        )
        self._no_telemetry = Telemetry(height_m=0.0, gimbal_pitch_deg=0.0)

    @property
    def t_ns(self) -> int:
        """The stamp of the last frame rendered (0 before the first)."""
        return self._platform.t_ns

    def render(self, seq: int, stamp: int, state: Any) -> tuple[bytes, bytes]:
        """Render frame ``seq`` of a ``hil_msgs/UavState`` at its stamp.

        Args:
            seq: The frame number (the state's ``frame_seq``).
            stamp: Its stamp; not before `t_ns`.
            state: The decoded state message.

        Returns:
            The image message's CDR and its ``CameraInfo``'s.
        """
        from hil.capture import frame_message
        from hil.msgs import encode
        from hil.sim.target_box import PlatformPose

        platform = self._platform.advance_to(stamp)
        pos = state.position
        frame = self._camera.capture(
            seq,
            stamp,
            (float(pos.x), float(pos.y), float(pos.z)),
            float(state.yaw_deg),
            float(state.gimbal_pitch_deg),
            PlatformPose(platform.x, platform.y, platform.heading_deg),
            self._no_telemetry,
        )
        _, typename, msg = frame_message(frame)
        return encode(msg, typename), profile_info(self.profile, stamp)


@dataclass(frozen=True)
class SourceFrame:
    """One frame of a log or video, ready to publish.

    Attributes:
        due_ns: When to publish it, after the first frame (at rate 1).
        stamp_ns: Its ``header.stamp``.
        image: The image message's CDR.
        info: The ``CameraInfo`` CDR that goes with it.
    """

    due_ns: int
    stamp_ns: int
    image: bytes
    info: bytes


def profile_info(profile: CameraProfile, stamp_ns: int) -> bytes:
    """CDR of the ``CameraInfo`` of a pinhole profile at a stamp."""
    from hil import topics
    from hil.capture import camera_info_message
    from hil.msgs import encode

    info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
    return encode(camera_info_message(profile, stamp_ns), info_type)


class LogSource:
    """The camera topic of a recording, pass after pass.

    Args:
        text: The ``--source`` value, for messages.
        path: The log.
        topic_map: A topic map file naming its camera topics, or None.
        profile: The camera profile for ``CameraInfo`` where the log has none.

    Raises:
        CameraSourceError: Not a log, unreadable, or without a camera topic.
    """

    def __init__(
        self, text: str, path: Path, topic_map: Path | None, profile: CameraProfile
    ) -> None:
        from hil import topics
        from hil.core.camera import PROFILES
        from hil.log.errors import LogError
        from hil.log.reader import open_log
        from hil.log.topic_map import ROLE_TYPES, load_topic_map

        try:
            self.reader: LogReader = open_log(path)
        except LogError as exc:
            reason = str(exc)  # it names the log; the source names it already
            raise CameraSourceError(text, reason.removeprefix(f"{path}: ")) from None
        try:
            tmap = load_topic_map(topic_map)
        except BaseException:
            self.reader.close()
            raise
        camera = tmap.camera_topic(self.reader)
        if camera is None:
            self.reader.close()
            raise CameraSourceError(
                text,
                f"no camera topic (looked for {tmap.camera} and {tmap.camera_raw}, "
                f"as {' or '.join(ROLE_TYPES['camera'])}); the log has "
                f"{', '.join(sorted(self.reader.topics)) or 'no topics'}",
            )
        self.camera = camera
        self.typename = self.reader.topics[camera]
        raw = self.typename == topics.TOPIC_TYPES[topics.CAMERA_IMAGE_RAW]
        self.image_topic = topics.CAMERA_IMAGE_RAW if raw else topics.CAMERA_IMAGE
        info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
        has_info = self.reader.topics.get(tmap.camera_info) == info_type
        self.info_topic = tmap.camera_info if has_info else None
        recorded = tmap.camera_profile or self.reader.metadata.get("hil", {}).get("camera_profile")
        self.profile = PROFILES.get(recorded or "", profile)
        self.passes = 0

    def frames(self, loop: bool) -> Iterator[SourceFrame]:
        """Yield the camera frames in log order; again and again with ``loop``.

        Pass ``p`` is shifted (due time and stamp) by the length of the passes before
        it: the span of the camera's log times plus one mean frame period.
        """
        from hil import topics
        from hil.msgs import encode, header, stamp_ns

        info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
        wanted = [self.camera] + ([self.info_topic] if self.info_topic else [])
        origin: int | None = None  # the first frame's log time
        offset = 0
        while True:
            self.passes += 1
            count = 0
            first = last = 0
            info: Any = None
            for m in self.reader.messages(topics=wanted):
                if m.topic != self.camera:
                    info = m.decode()
                    continue
                msg = m.decode()
                if origin is None:
                    origin = m.log_time_ns
                if count == 0:
                    first = m.log_time_ns
                last = m.log_time_ns
                count += 1
                stamp = stamp_ns(msg.header) + offset
                data = m.data
                if offset:  # a later pass: the same frame, later
                    moved = dataclasses.replace(msg, header=header(stamp, msg.header.frame_id))
                    data = encode(moved, self.typename)
                if info is not None:
                    paired = dataclasses.replace(info, header=header(stamp, info.header.frame_id))
                    info_cdr = encode(paired, info_type)
                else:
                    info_cdr = profile_info(self.profile, stamp)
                yield SourceFrame(m.log_time_ns - origin + offset, stamp, data, info_cdr)
            if not loop or count == 0:
                return
            period = (last - first) // (count - 1) if count > 1 else 1_000_000_000 // 30
            offset += last - first + period

    def report(self) -> dict[str, Any]:
        """The source's part of the camera's report."""
        return {
            "log_topic": self.camera,
            "log_format": self.reader.format,
            "log_problems": self.reader.problem_count,
        }

    def close(self) -> None:
        """Close the log."""
        self.reader.close()


class VideoSource:
    """A video file through OpenCV's ``VideoCapture``, pass after pass.

    Args:
        text: The ``--source`` value, for messages.
        path: The video.
        quality: 0 raw bgr8, 1-100 JPEG.
        profile: The scenario's camera; its HFOV spans the video's width.

    Raises:
        CameraSourceError: The file is missing, or OpenCV cannot open it or read a
            frame from it.
    """

    def __init__(self, text: str, path: Path, quality: int, profile: CameraProfile) -> None:
        from hil import topics
        from hil.core.camera import CameraProfile

        self.text = text
        self.path = path
        self.quality = quality
        self.image_topic = topics.CAMERA_IMAGE if quality > 0 else topics.CAMERA_IMAGE_RAW
        if not path.is_file():
            raise CameraSourceError(
                text, "a folder, expected a video file" if path.is_dir() else "no such file"
            )
        capture, first = self._open()
        fps = float(capture.get(_cv2().CAP_PROP_FPS))
        capture.release()
        self.fps = fps if math.isfinite(fps) and 0 < fps <= 1000 else DEFAULT_VIDEO_FPS
        height, width = first.shape[:2]
        if width < 16 or height < 16:
            raise CameraSourceError(text, f"{width}x{height} frames, expected at least 16x16")
        # Square pixels: the scenario camera's focal length, scaled to the video's width.
        fx = (width / 2.0) / math.tan(math.radians(profile.hfov_deg) / 2.0)
        vfov = math.degrees(2.0 * math.atan((height / 2.0) / fx))
        self.profile = CameraProfile(f"{profile.name}@video", width, height, profile.hfov_deg, vfov)
        self.passes = 0

    def _open(self) -> tuple[Any, Any]:
        """Open the file and read its first frame."""
        cv2 = _cv2()
        capture = cv2.VideoCapture(str(self.path))
        if not capture.isOpened():
            raise CameraSourceError(self.text, "OpenCV cannot open it as a video")
        ok, first = capture.read()
        if not ok or first is None:
            capture.release()
            raise CameraSourceError(self.text, "OpenCV reads no frame from it")
        return capture, first

    def frames(self, loop: bool) -> Iterator[SourceFrame]:
        """Yield the file's frames, frame ``i`` stamped ``i / fps``; again with ``loop``."""
        import numpy as np

        from hil.capture import frame_message, frame_of_image
        from hil.core.controller import Telemetry
        from hil.msgs import encode

        cv2 = _cv2()
        no_telemetry = Telemetry(height_m=0.0, gimbal_pitch_deg=0.0)
        index = 0
        while True:
            self.passes += 1
            capture, image = self._open()
            count = 0
            try:
                while image is not None:
                    if image.ndim == 2:
                        image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
                    image = np.ascontiguousarray(image[:, :, :3], dtype=np.uint8)
                    stamp = round(index * 1e9 / self.fps)
                    frame = frame_of_image(index, stamp, no_telemetry, image, self.quality)
                    _, typename, msg = frame_message(frame)
                    yield SourceFrame(
                        stamp, stamp, encode(msg, typename), profile_info(self.profile, stamp)
                    )
                    index += 1
                    count += 1
                    ok, image = capture.read()
                    if not ok:
                        image = None
            finally:
                capture.release()
            if not loop or count == 0:
                return

    def report(self) -> dict[str, Any]:
        """The source's part of the camera's report."""
        return {"video_fps": self.fps, "width": self.profile.width, "height": self.profile.height}

    def close(self) -> None:
        """Nothing stays open between passes."""


def _cv2() -> Any:
    """OpenCV, with its own log lines off (an error here is one line of ours)."""
    import cv2

    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
    return cv2
