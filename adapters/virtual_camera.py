"""Virtual camera: renders the UAV state it receives and publishes the frames.

Subscribes ``/uav/state``; renders the newest state with `hil.sim.render.Renderer`
(never a stale one when a newer one waits; one slot, no queue). Frame ``n`` is the
state with ``frame_seq = n``: it is stamped with that state's stamp (its capture
stamp, stream time) and drawn with the render noise of `hil.land.frame_rng`, so it
has the pixels that ``hil land`` renders for frame ``n`` of the same state. The
platform is scenery: a function of the scenario, seed and time, so the camera
integrates it itself (the same `hil.sim.world.World` streams as the bridge's).

Encoding follows the scenario's ``[render] jpeg_quality`` as in process: 1-100 publish
``sensor_msgs/CompressedImage`` (JPEG) on ``/camera/image/compressed``, 0 publish raw
``sensor_msgs/Image`` (bgr8) on ``/camera/image``; ``--jpeg-quality`` overrides it.
``/camera/camera_info`` goes with every frame. The attachment's sequence number is
``n + 1`` (rmw_zenoh counts from 1), so a frame the camera never rendered is a gap,
counted as lost; its source timestamp is the host's real-time clock at publication.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
from dataclasses import dataclass
from typing import Any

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

__all__ = ["NODE", "CameraConfig", "add_arguments", "cli", "config_from_args", "main"]

#: The ROS 2 node name announced over liveliness.
NODE = "virtual_camera"

_LOG = logging.getLogger("hil_adapters.virtual_camera")


@dataclass(frozen=True)
class CameraConfig:
    """The camera's settings.

    Attributes:
        node: Shared node settings.
        jpeg_quality: 0 raw, 1-100 JPEG; None: the scenario's.
        lockstep: Take part in the lockstep protocol (`hil.bus.clock`): render only
            the decision frames (those ``hil land`` renders) and ack each.
    """

    node: NodeConfig
    jpeg_quality: int | None = None
    lockstep: bool = False


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the camera's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument("--jpeg-quality", type=int, default=None, help="0 raw, 1-100 JPEG")
    parser.add_argument("--lockstep", action="store_true", help="follow the /clock ticks")


def config_from_args(args: argparse.Namespace) -> CameraConfig:
    """Build the config from parsed options."""
    from hil.errors import UsageError

    if args.jpeg_quality is not None and not 0 <= args.jpeg_quality <= 100:
        raise UsageError(f"--jpeg-quality: expected 0-100, found {args.jpeg_quality}")
    return CameraConfig(
        node=common_from_args(args), jpeg_quality=args.jpeg_quality, lockstep=args.lockstep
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
    """Run the camera until stopped (SIGINT/SIGTERM or ``stop``).

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop.
    """
    from hil import topics
    from hil.bus import Attachment, Sample, ZenohTransport
    from hil.bus.clock import is_decision_frame
    from hil.core.camera import profile_by_name
    from hil.core.controller import Telemetry
    from hil.land import SCENERY_SEED, frame_rng
    from hil.msgs import decode, encode, stamp_ns
    from hil.pipeline import Frame
    from hil.record import camera_info_message, frame_message
    from hil.sim.codec import encode_frame
    from hil.sim.render import PlatformPose, Renderer
    from hil.sim.scenario import load_scenario
    from hil.sim.world import World

    scenario = load_scenario(config.node.scenario)
    seed = scenario.seed if config.node.seed is None else config.node.seed
    quality = scenario.render.jpeg_quality if config.jpeg_quality is None else config.jpeg_quality
    profile = profile_by_name(scenario.camera_profile)
    renderer = Renderer(profile, scenario.render, SCENERY_SEED)
    scenery = World(scenario, seed)  # only its platform is used
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]
    image_topic = topics.CAMERA_IMAGE if quality > 0 else topics.CAMERA_IMAGE_RAW
    info_type = topics.TOPIC_TYPES[topics.CAMERA_INFO]
    slot = _Slot()
    no_telemetry = Telemetry(height_m=0.0, gimbal_pitch_deg=0.0)

    def on_state(sample: Sample) -> None:
        msg = decode(sample.data, state_type)
        if config.lockstep and not is_decision_frame(int(msg.frame_seq)):
            return  # hil land renders only the frames the runner takes
        slot.offer(int(msg.frame_seq), stamp_ns(msg.header), msg)

    rendered = 0
    stale = 0
    last_seq = -1
    with stop_on_signals(stop) as stopped, ZenohTransport(config.node.zenoh, node=NODE) as bus:
        image_pub = bus.publisher(image_topic, topics.TOPIC_TYPES[image_topic])
        info_pub = bus.publisher(topics.CAMERA_INFO, info_type)
        bus.subscribe(topics.UAV_STATE, state_type, on_state)
        link = LockstepLink(bus, NODE, (image_topic,)) if config.lockstep else None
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
            last_seq = seq
            scenery.advance_to(stamp)
            platform = scenery.state.platform
            pos = msg.position
            image = renderer.render(
                (float(pos.x), float(pos.y), float(pos.z)),
                float(msg.yaw_deg),
                float(msg.gimbal_pitch_deg),
                PlatformPose(platform.x, platform.y, platform.heading_deg),
                frame_rng(seed, seq),
            )
            if quality > 0:
                fmt, data = encode_frame(image, quality)
                frame = Frame(seq, stamp, no_telemetry, format=fmt, data=data)
            else:
                frame = Frame(seq, stamp, no_telemetry, image=image)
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
            "topic": image_topic,
            "jpeg_quality": quality,
        },
    )
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node virtual-camera") -> int:
    """The command line: ``hil node virtual-camera [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
