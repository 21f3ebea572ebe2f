"""Virtual camera: renders the UAV state it receives and publishes the frames.

Subscribes ``/uav/state``; renders the newest state with `hil.capture.SceneCamera`,
the capture path ``hil land`` uses (never a stale state when a newer one waits; one
slot, no queue). Frame ``n`` is the state with ``frame_seq = n``: it is stamped with
that state's stamp (its capture stamp, stream time) and drawn with the render noise
of `hil.capture.frame_rng`, so it has the pixels that ``hil land`` renders for frame
``n`` of the same state. The
platform is scenery: a function of the scenario, seed and time, so the camera
integrates it itself (the same `hil.sim.world.World` streams as the bridge's).

Encoding follows the scenario's ``[render] jpeg_quality`` as in process: 1-100 publish
``sensor_msgs/CompressedImage`` (JPEG) on ``/camera/image/compressed``, 0 publish raw
``sensor_msgs/Image`` (bgr8) on ``/camera/image``; ``--jpeg-quality`` overrides it.
``/camera/camera_info`` goes with every frame. The attachment's sequence number is
``n + 1`` (rmw_zenoh counts from 1), so a frame the camera never rendered (its state
superseded in the one-slot inbox while a frame was being drawn) is a gap at the
subscriber; the report's ``frames_skipped`` counts those frame numbers (between the
first and the last frame published; in lockstep only decision frames count), so that a
subscriber's gaps minus ``frames_skipped`` is what the transport lost (`hil.up`). The
attachment's source timestamp is the host's real-time clock at publication.

``--source`` picks where the frames come from (default ``render``, the above):

* ``log:PATH`` — the camera topic of a recording (MCAP, ROS 1 bag or ROS 2 bag, read
  with `hil.log.reader.open_log`; the camera topic of `hil.log.topic_map.TopicMap`,
  ``--topic-map FILE`` for a field log's names), at its recorded timing (log time;
  ``--rate`` plays it faster or slower). Frames go out as recorded: same type
  (``CompressedImage`` on ``/camera/image/compressed``, ``Image`` on ``/camera/image``),
  same bytes and stamps; each with the log's newest ``CameraInfo`` restamped to the
  frame (the scenario's camera profile where the log has none).
* ``video:PATH`` — a video file through OpenCV's ``VideoCapture``, at the file's FPS
  (30 where it states none), frame ``i`` stamped ``i / fps``, encoded as the render
  path encodes (raw bgr8, or JPEG at ``--jpeg-quality`` / the scenario's quality),
  with a pinhole ``CameraInfo`` of the scenario's camera HFOV over the video's size.

Both wait (up to ``--ready-timeout``) for a subscriber to the image topic, then play.
At the end of the source the camera stops publishing and exits 0, or starts again
with ``--loop`` (stamps keep increasing: each pass is shifted by the length of the
one before it). A missing or unreadable file is one ``error:`` line naming it, exit 2,
before anything is published.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_adapters.common import (
    LockstepLink,
    NodeConfig,
    add_common_arguments,
    common_from_args,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)

from hil.errors import HilError

if TYPE_CHECKING:
    from hil.core.camera import CameraProfile
    from hil.log.reader import LogReader

__all__ = [
    "NODE",
    "SOURCE_KINDS",
    "CameraConfig",
    "CameraSourceError",
    "add_arguments",
    "cli",
    "config_from_args",
    "main",
    "parse_source",
]

#: The ROS 2 node name announced over liveliness.
NODE = "virtual_camera"

_LOG = logging.getLogger("hil_adapters.virtual_camera")

#: What ``--source`` takes: ``render``, ``log:PATH``, ``video:PATH``.
SOURCE_KINDS = ("render", "log", "video")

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


@dataclass(frozen=True)
class CameraConfig:
    """The camera's settings.

    Attributes:
        node: Shared node settings.
        jpeg_quality: 0 raw, 1-100 JPEG; None: the scenario's.
        lockstep: Take part in the lockstep protocol (`hil.bus.clock`): render only
            the decision frames (those ``hil land`` renders) and ack each.
        source: ``render``, ``log`` or ``video``.
        source_path: The log or video (None for ``render``).
        rate: Play a log or video at this multiple of its own timing.
        loop: Start a log or video again at its end instead of exiting.
        topic_map: A topic map naming a log's camera topics (`hil.log.topic_map`).
        ready_timeout_s: How long a log or video waits for a subscriber.
    """

    node: NodeConfig
    jpeg_quality: int | None = None
    lockstep: bool = False
    source: str = "render"
    source_path: Path | None = None
    rate: float = 1.0
    loop: bool = False
    topic_map: Path | None = None
    ready_timeout_s: float = 30.0

    @property
    def source_text(self) -> str:
        """The source as ``--source`` spells it."""
        return self.source if self.source_path is None else f"{self.source}:{self.source_path}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the camera's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument("--jpeg-quality", type=int, default=None, help="0 raw, 1-100 JPEG")
    parser.add_argument("--lockstep", action="store_true", help="follow the /clock ticks")
    parser.add_argument(
        "--source",
        default="render",
        metavar="render|log:PATH|video:PATH",
        help="render the UAV state (default), or play a log's camera topic or a video file",
    )
    parser.add_argument(
        "--rate", type=float, default=None, help="log/video: multiple of its own timing"
    )
    parser.add_argument("--loop", action="store_true", help="log/video: start again at its end")
    parser.add_argument(
        "--topic-map",
        type=Path,
        default=None,
        metavar="FILE.toml",
        help="log: TOML naming the log's topics (as hil replay --topic-map)",
    )
    parser.add_argument(
        "--ready-timeout", type=float, default=None, metavar="S", help="log/video: wait (30)"
    )


def parse_source(text: str) -> tuple[str, Path | None]:
    """Split a ``--source`` value into its kind and path.

    Args:
        text: ``render``, ``log:PATH`` or ``video:PATH``.

    Returns:
        ``(kind, path)``; the path is None for ``render``.

    Raises:
        UsageError: Another kind, a path given to ``render``, or no path.
    """
    from hil.errors import UsageError

    kind, sep, path = text.partition(":")
    if kind not in SOURCE_KINDS or (kind == "render") == bool(sep):
        raise UsageError(f"--source: expected render, log:PATH or video:PATH, found {text!r}")
    if kind == "render":
        return kind, None
    if not path:
        raise UsageError(f"--source {text}: expected a path after '{kind}:'")
    return kind, Path(path)


def config_from_args(args: argparse.Namespace) -> CameraConfig:
    """Build the config from parsed options."""
    from hil.errors import UsageError

    if args.jpeg_quality is not None and not 0 <= args.jpeg_quality <= 100:
        raise UsageError(f"--jpeg-quality: expected 0-100, found {args.jpeg_quality}")
    kind, path = parse_source(args.source)
    played = (
        ("--rate", args.rate is not None),
        ("--loop", args.loop),
        ("--topic-map", args.topic_map is not None),
    )  # --ready-timeout is taken (and unused) with render: a launcher may pass it to all
    if kind == "render":
        for option, given in played:
            if given:
                raise UsageError(f"{option}: only with --source log:PATH or video:PATH")
    else:
        if args.lockstep:
            raise UsageError(
                f"--lockstep: the lockstep camera renders the UAV state, found --source {kind}"
            )
        if kind == "log" and args.jpeg_quality is not None:
            raise UsageError("--jpeg-quality: a log's frames are published as recorded")
        if kind == "video" and args.topic_map is not None:
            raise UsageError("--topic-map: only with --source log:PATH")
    rate = 1.0 if args.rate is None else args.rate
    if not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"--rate: expected a number > 0, found {args.rate}")
    ready_timeout = 30.0 if args.ready_timeout is None else args.ready_timeout
    if not ready_timeout >= 0:
        raise UsageError(f"--ready-timeout: expected >= 0, found {args.ready_timeout}")
    return CameraConfig(
        node=common_from_args(args, "camera"),
        jpeg_quality=args.jpeg_quality,
        lockstep=args.lockstep,
        source=kind,
        source_path=path,
        rate=rate,
        loop=args.loop,
        topic_map=args.topic_map,
        ready_timeout_s=ready_timeout,
    )


class _Slot:
    """The newest state received, for the render loop."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._value: tuple[int, int, Any] | None = None
        self.superseded = 0

    def offer(self, seq: int, stamp: int, msg: Any) -> None:
        with self._cond:
            if self._value is not None:
                self.superseded += 1
            if self._value is None or seq > self._value[0]:
                self._value = (seq, stamp, msg)
            self._cond.notify()

    def take(self, timeout_s: float) -> tuple[int, int, Any] | None:
        with self._cond:
            if self._value is None:
                self._cond.wait(timeout_s)
            value, self._value = self._value, None
            return value


def main(config: CameraConfig, stop: threading.Event | None = None) -> int:
    """Run the camera until stopped (SIGINT/SIGTERM or ``stop``) or its source ends.

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop or at the end of a log or video.

    Raises:
        CameraSourceError: The log or video cannot be opened or read (before anything
            is published).
    """
    if config.source == "render":
        return _render(config, stop)
    return _play(config, stop)


def _render(config: CameraConfig, stop: threading.Event | None) -> int:
    """``--source render``: render the newest UAV state received, until stopped."""
    from hil import topics
    from hil.bus import Attachment, Sample, ZenohTransport
    from hil.bus.clock import is_decision_frame
    from hil.bus.command_gate import PublisherLock
    from hil.capture import SceneCamera, camera_info_message, frame_message
    from hil.core.camera import profile_by_name
    from hil.core.controller import Telemetry
    from hil.msgs import decode, encode, stamp_ns
    from hil.sim.scenario import load_scenario
    from hil.sim.target_box import PlatformPose
    from hil.sim.world import World

    scenario = load_scenario(config.node.scenario)
    seed = scenario.seed if config.node.seed is None else config.node.seed
    quality = scenario.render.jpeg_quality if config.jpeg_quality is None else config.jpeg_quality
    profile = profile_by_name(scenario.camera_profile)
    camera = SceneCamera(profile, scenario.render, seed, quality)
    scenery = World(scenario, seed)  # only its platform is used
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    image_topic = topics.CAMERA_IMAGE if quality > 0 else topics.CAMERA_IMAGE_RAW
    info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
    slot = _Slot()
    no_telemetry = Telemetry(height_m=0.0, gimbal_pitch_deg=0.0)

    # Only the bridge's state is rendered (its key, or the first publisher heard).
    state_lock = PublisherLock(config.node.peer_gid("dji_bridge", topics.UAV_STATE))
    state_guard = threading.Lock()
    ignored = [0]

    def on_state(sample: Sample) -> None:
        att = sample.attachment
        now = time.monotonic_ns()
        with state_guard:
            if att is None or not state_lock.believes(att.gid, now):
                ignored[0] += 1  # a state not from the bridge never reaches the image
                return
            state_lock.admit(att.gid, now)
        msg = decode(sample.data, state_type)
        if config.lockstep and not is_decision_frame(int(msg.frame_seq)):
            return  # hil land renders only the frames the runner takes
        slot.offer(int(msg.frame_seq), stamp_ns(msg.header), msg)

    rendered = 0
    stale = 0
    skipped = 0
    last_seq = -1
    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
    ):
        image_pub = bus.publisher(image_topic, topics.TOPIC_TYPES[image_topic])
        info_pub = bus.publisher(topics.CAMERA_INFO, info_type)
        bus.subscribe(topics.UAV_STATE, state_type, on_state)
        link = LockstepLink(bus, NODE, (image_topic,), config.node) if config.lockstep else None
        while not stopped.is_set():
            if link is not None:
                link.poll_ready()
            taken = slot.take(0.1)
            if taken is None:
                continue
            seq, stamp, msg = taken
            if seq <= last_seq or stamp < scenery.t_ns:
                stale += 1  # the bridge restarted or a state came out of order
                continue
            if last_seq >= 0:
                skipped += sum(
                    not config.lockstep or is_decision_frame(n) for n in range(last_seq + 1, seq)
                )
            last_seq = seq
            scenery.advance_to(stamp)
            platform = scenery.state.platform
            pos = msg.position
            frame = camera.capture(
                seq,
                stamp,
                (float(pos.x), float(pos.y), float(pos.z)),
                float(msg.yaw_deg),
                float(msg.gimbal_pitch_deg),
                PlatformPose(platform.x, platform.y, platform.heading_deg),
                no_telemetry,
            )
            _, typename, fmsg = frame_message(frame)
            cdr = encode(fmsg, typename)
            info = encode(camera_info_message(profile, stamp), info_type)
            image_pub.put(cdr, Attachment(seq + 1, wall_ns(), image_pub.gid))
            info_pub.put(info, Attachment(seq + 1, wall_ns(), info_pub.gid))
            rendered += 1
            if link is not None:
                link.ack("frame", frame=seq)
    write_report(
        config.node.report,
        {
            "node": NODE,
            "frames_published": rendered,
            "states_superseded": slot.superseded,
            "states_stale": stale,
            "states_ignored": ignored[0],
            "published": bus.sent(),
            **({} if link is None else link.ignored()),
            "frames_skipped": skipped,
            "topic": image_topic,
            "jpeg_quality": quality,
            "source": "render",
        },
    )
    return 0


@dataclass(frozen=True)
class _SourceFrame:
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


def _profile_info(profile: CameraProfile, stamp_ns: int) -> bytes:
    """CDR of the ``CameraInfo`` of a pinhole profile at a stamp."""
    from hil import topics
    from hil.capture import camera_info_message
    from hil.msgs import encode

    info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
    return encode(camera_info_message(profile, stamp_ns), info_type)


class _LogSource:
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

    def frames(self, loop: bool) -> Iterator[_SourceFrame]:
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
                    info_cdr = _profile_info(self.profile, stamp)
                yield _SourceFrame(m.log_time_ns - origin + offset, stamp, data, info_cdr)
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


class _VideoSource:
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

    def frames(self, loop: bool) -> Iterator[_SourceFrame]:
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
                    yield _SourceFrame(
                        stamp, stamp, encode(msg, typename), _profile_info(self.profile, stamp)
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


def _play(config: CameraConfig, stop: threading.Event | None) -> int:
    """``--source log:PATH`` / ``video:PATH``: publish the frames at their timing."""
    from hil import topics
    from hil.bus import Attachment, ZenohTransport
    from hil.core.camera import profile_by_name
    from hil.sim.scenario import load_scenario

    scenario = load_scenario(config.node.scenario)
    profile = profile_by_name(scenario.camera_profile)
    text = config.source_text
    assert config.source_path is not None  # parse_source gives one for log and video
    source: _LogSource | _VideoSource
    if config.source == "log":
        source = _LogSource(text, config.source_path, config.topic_map, profile)
        quality: int | None = None
    else:
        quality = (
            scenario.render.jpeg_quality if config.jpeg_quality is None else config.jpeg_quality
        )
        source = _VideoSource(text, config.source_path, quality, profile)
    image_type = topics.TOPIC_TYPES[source.image_topic]
    info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
    published = 0
    max_lag_ns = 0
    ended = False
    try:
        with (
            stop_on_signals(stop) as stopped,
            ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
        ):
            image_pub = bus.publisher(source.image_topic, image_type)
            info_pub = bus.publisher(topics.CAMERA_INFO, info_type)
            deadline = time.monotonic() + config.ready_timeout_s
            while not image_pub.matched() and not stopped.is_set():
                if time.monotonic() >= deadline:
                    _LOG.warning("no subscriber to %s; playing anyway", source.image_topic)
                    break
                stopped.wait(0.01)
            t0 = time.monotonic_ns()
            frames = source.frames(config.loop)
            for frame in frames:
                due = t0 + round(frame.due_ns / config.rate)
                delay = due - time.monotonic_ns()
                if stopped.is_set() or (delay > 0 and stopped.wait(delay / 1e9)):
                    break
                max_lag_ns = max(max_lag_ns, time.monotonic_ns() - due)
                seq = published + 1  # rmw_zenoh counts from 1: frame n is seq n + 1
                image_pub.put(frame.image, Attachment(seq, wall_ns(), image_pub.gid))
                info_pub.put(frame.info, Attachment(seq, wall_ns(), info_pub.gid))
                published += 1
            else:
                ended = True
                _LOG.info("%s: end of source after %d frames", text, published)
    finally:
        source.close()
    write_report(
        config.node.report,
        {
            "node": NODE,
            "source": text,
            "frames_published": published,
            "passes": source.passes,
            "ended": ended,
            "rate": config.rate,
            "topic": source.image_topic,
            "jpeg_quality": quality,
            "max_lag_ms": max_lag_ns / 1e6,
            "published": bus.sent(),
            **source.report(),
        },
    )
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node virtual-camera") -> int:
    """The command line: ``hil node virtual-camera [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
