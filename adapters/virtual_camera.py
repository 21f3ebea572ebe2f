"""Virtual camera: renders the UAV state it receives and publishes the frames.

Subscribes ``/uav/state``; renders the newest state with `hil.capture.SceneCamera`,
the capture path ``hil land`` uses (never a stale state when a newer one waits; one
slot, no queue). Frame ``n`` is the state with ``frame_seq = n``: it is stamped with
that state's stamp (its capture stamp, stream time) and drawn with the render noise
of `hil.capture.frame_rng`, so it has the pixels that ``hil land`` renders for frame
``n`` of the same state. The
platform is scenery: a function of the scenario, seed and time, so the camera
steps it itself (`hil.sim.platform.PlatformTrack`: the world's platform steps, on the
same random stream as the bridge's world).

Encoding follows the scenario's ``[render] jpeg_quality`` as in process: 1-100 publish
``sensor_msgs/CompressedImage`` (JPEG) on ``/camera/image/compressed``, 0 publish raw
``sensor_msgs/Image`` (bgr8) on ``/camera/image``; ``--jpeg-quality`` overrides it.
``/camera/camera_info`` goes with every frame. The attachment's sequence number is
``n + 1`` (rmw_zenoh counts from 1), so a frame the camera never rendered (its state
superseded in the one-slot inbox while a frame was being drawn) is a gap at the
subscriber; the report's ``frames_skipped`` counts those frame numbers (between the
first and the last frame published; in lockstep only decision frames count), so that a
subscriber's gaps minus ``frames_skipped`` is what the transport lost (`hil.up`). The
attachment's source timestamp is the host's real-time clock at publication. Live,
the frames and camera info drop on a subscriber's link that cannot take them (DROP
congestion control, `hil.node_specs.congestion`): a slow recorder loses frames and
never holds the camera back; in lockstep they block.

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

The frame sources (rendered, log, video) are `hil_adapters.frame_sources`; this module
holds the node: its options, the render loop and the playback loop.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil_adapters.common import (
    READY_TIMEOUT,
    LockstepLink,
    NodeConfig,
    add_common_arguments,
    check_bound,
    common_from_args,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)
from hil_adapters.frame_sources import CameraSourceError, LogSource, RenderSource, VideoSource

from hil.commands.options import add_topic_map_argument
from hil.node_specs import congestion, node_spec

if TYPE_CHECKING:
    from hil.bus import Publisher, Sample, ZenohTransport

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
    add_topic_map_argument(parser, use="log: ", file_only=True)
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
    rate_bound = node_spec("virtual_camera").option("rate").bound  # the launch file's
    assert rate_bound is not None
    rate = check_bound("--rate", 1.0 if args.rate is None else args.rate, rate_bound)
    ready = 30.0 if args.ready_timeout is None else args.ready_timeout
    ready_timeout = check_bound("--ready-timeout", ready, READY_TIMEOUT)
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
    """The newest state received, for the render loop; in lockstep, every one in order.

    Lockstep offers only the decision frames, and each must be rendered: with a
    ``[pipeline]`` camera latency the bridge publishes the next decision's frame
    before the runner has taken the current one.
    """

    def __init__(self, keep_all: bool = False) -> None:
        self._cond = threading.Condition()
        self._value: tuple[int, int, Any] | None = None
        self._queue: deque[tuple[int, int, Any]] = deque()
        self._keep_all = keep_all
        self.superseded = 0

    def offer(self, seq: int, stamp: int, msg: Any) -> None:
        with self._cond:
            if self._keep_all:
                self._queue.append((seq, stamp, msg))
            else:
                if self._value is not None:
                    self.superseded += 1
                if self._value is None or seq > self._value[0]:
                    self._value = (seq, stamp, msg)
            self._cond.notify()

    def take(self, timeout_s: float) -> tuple[int, int, Any] | None:
        with self._cond:
            if self._value is None and not self._queue:
                self._cond.wait(timeout_s)
            if self._queue:
                return self._queue.popleft()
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


class _RenderNode:
    """``--source render``: the newest UAV state received, rendered and published.

    Built from the config (the scenario, its renderer and platform), then `run` on an
    open session until stopped, then `report`.

    Args:
        config: The camera's settings.
    """

    def __init__(self, config: CameraConfig) -> None:
        from hil import topics
        from hil.bus.command_gate import PublisherLock
        from hil.sim.pipeline_timing import LoopSchedule
        from hil.sim.scenario import load_scenario

        scenario = load_scenario(config.node.scenario)
        if config.node.seed is not None:
            scenario = scenario.with_seed(config.node.seed)
        # Lockstep renders the frames hil land's decisions take (the [pipeline] knobs').
        self.schedule = LoopSchedule(scenario.pipeline, scenario.seed, scenario.timeout_ns)
        quality = (
            scenario.render.jpeg_quality if config.jpeg_quality is None else config.jpeg_quality
        )
        self.config = config
        self.quality = quality
        self.source = RenderSource(scenario, quality)
        self.slot = _Slot(keep_all=config.lockstep)
        self.link: LockstepLink | None = None
        # Only the bridge's state is rendered (its key, or the first publisher heard).
        self._state_lock = PublisherLock(config.node.peer_gid("dji_bridge", topics.UAV_STATE))
        self._state_guard = threading.Lock()
        self._state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
        self.ignored = self.rendered = self.stale = self.skipped = 0
        self._last_seq = -1

    def _on_state(self, sample: Sample) -> None:
        from hil.msgs import decode, stamp_ns

        att = sample.attachment
        now = time.monotonic_ns()
        with self._state_guard:
            if att is None or not self._state_lock.believes(att.gid, now):
                self.ignored += 1  # a state not from the bridge never reaches the image
                return
            self._state_lock.admit(att.gid, now)
        msg = decode(sample.data, self._state_type)
        if self.config.lockstep and not self.schedule.is_decision_frame(int(msg.frame_seq)):
            return  # hil land renders only the frames the runner takes
        self.slot.offer(int(msg.frame_seq), stamp_ns(msg.header), msg)

    def _admit(self, seq: int, stamp: int) -> bool:
        """Whether to render state ``seq``; count it stale, or the frames it skips."""
        if seq <= self._last_seq or stamp < self.source.t_ns:
            self.stale += 1  # the bridge restarted or a state came out of order
            return False
        if self._last_seq >= 0:
            lockstep = self.config.lockstep
            self.skipped += sum(
                not lockstep or self.schedule.is_decision_frame(n)
                for n in range(self._last_seq + 1, seq)
            )
        self._last_seq = seq
        return True

    def run(self, bus: ZenohTransport, stopped: threading.Event) -> None:
        """Publish, subscribe, and render each newest state until ``stopped``."""
        from hil import topics
        from hil.bus import Attachment

        image_topic = self.source.image_topic
        image_pub, info_pub = _publishers(bus, image_topic, lockstep=self.config.lockstep)
        bus.subscribe(topics.UAV_STATE, self._state_type, self._on_state)
        if self.config.lockstep:
            self.link = LockstepLink(bus, NODE, (image_topic,), self.config.node)
        link = self.link
        while not stopped.is_set():
            if link is not None:
                link.poll_ready()
            taken = self.slot.take(0.1)
            if taken is None:
                continue
            seq, stamp, msg = taken
            if not self._admit(seq, stamp):
                continue
            image, info = self.source.render(seq, stamp, msg)
            image_pub.put(image, Attachment(seq + 1, wall_ns(), image_pub.gid))
            info_pub.put(info, Attachment(seq + 1, wall_ns(), info_pub.gid))
            self.rendered += 1
            if link is not None:
                link.ack("frame", frame=seq)

    def report(self, bus: ZenohTransport) -> dict[str, Any]:
        """The camera's report after `run`."""
        return {
            "node": NODE,
            "frames_published": self.rendered,
            "states_superseded": self.slot.superseded,
            "states_stale": self.stale,
            "states_ignored": self.ignored,
            "published": bus.sent(),
            **({} if self.link is None else self.link.ignored()),
            "frames_skipped": self.skipped,
            "topic": self.source.image_topic,
            "jpeg_quality": self.quality,
            "source": "render",
        }


def _render(config: CameraConfig, stop: threading.Event | None) -> int:
    """``--source render``: render the newest UAV state received, until stopped."""
    from hil.bus import ZenohTransport

    node = _RenderNode(config)
    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
    ):
        node.run(bus, stopped)
    write_report(config.node.report, node.report(bus))
    return 0


def _open_source(config: CameraConfig) -> tuple[LogSource | VideoSource, int | None]:
    """The log or video of ``--source``, and the JPEG quality it encodes at (None: a log's)."""
    from hil.core.camera import profile_by_name
    from hil.sim.scenario import load_scenario

    scenario = load_scenario(config.node.scenario)
    profile = profile_by_name(scenario.camera_profile)
    text = config.source_text
    assert config.source_path is not None  # parse_source gives one for log and video
    if config.source == "log":
        return LogSource(text, config.source_path, config.topic_map, profile), None
    quality = scenario.render.jpeg_quality if config.jpeg_quality is None else config.jpeg_quality
    return VideoSource(text, config.source_path, quality, profile), quality


@dataclass
class _Played:
    """What a playback did, for the report."""

    published: int = 0
    max_lag_ns: int = 0
    ended: bool = False


def _publishers(
    bus: ZenohTransport, image_topic: str, *, lockstep: bool
) -> tuple[Publisher, Publisher]:
    """The image and camera-info publishers, with the catalog's congestion policy.

    Live, both drop on a congested link (`hil.node_specs.congestion`): a subscriber
    that cannot keep up loses frames (counted as lost) and never holds the camera
    back; the camera info goes beside every image, so it must not block either.
    """
    from hil import topics

    image, info = (
        bus.publisher(
            topic, topics.TOPIC_TYPES[topic], congestion=congestion(NODE, topic, lockstep=lockstep)
        )
        for topic in (image_topic, topics.CAMERA_INFO)
    )
    return image, info


def _play_frames(
    bus: ZenohTransport,
    source: LogSource | VideoSource,
    config: CameraConfig,
    stopped: threading.Event,
) -> _Played:
    """Wait for a subscriber, then publish the source's frames at their timing."""
    from hil.bus import Attachment

    played = _Played()
    image_pub, info_pub = _publishers(bus, source.image_topic, lockstep=False)
    deadline = time.monotonic() + config.ready_timeout_s
    while not image_pub.matched() and not stopped.is_set():
        if time.monotonic() >= deadline:
            _LOG.warning("no subscriber to %s; playing anyway", source.image_topic)
            break
        stopped.wait(0.01)
    t0 = time.monotonic_ns()
    for frame in source.frames(config.loop):
        due = t0 + round(frame.due_ns / config.rate)
        delay = due - time.monotonic_ns()
        if stopped.is_set() or (delay > 0 and stopped.wait(delay / 1e9)):
            break
        played.max_lag_ns = max(played.max_lag_ns, time.monotonic_ns() - due)
        seq = played.published + 1  # rmw_zenoh counts from 1: frame n is seq n + 1
        image_pub.put(frame.image, Attachment(seq, wall_ns(), image_pub.gid))
        info_pub.put(frame.info, Attachment(seq, wall_ns(), info_pub.gid))
        played.published += 1
    else:
        played.ended = True
        _LOG.info("%s: end of source after %d frames", config.source_text, played.published)
    return played


def _play(config: CameraConfig, stop: threading.Event | None) -> int:
    """``--source log:PATH`` / ``video:PATH``: publish the frames at their timing."""
    from hil.bus import ZenohTransport

    source, quality = _open_source(config)
    try:
        with (
            stop_on_signals(stop) as stopped,
            ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
        ):
            played = _play_frames(bus, source, config, stopped)
    finally:
        source.close()
    write_report(
        config.node.report,
        {
            "node": NODE,
            "source": config.source_text,
            "frames_published": played.published,
            "passes": source.passes,
            "ended": played.ended,
            "rate": config.rate,
            "topic": source.image_topic,
            "jpeg_quality": quality,
            "max_lag_ms": played.max_lag_ns / 1e6,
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
