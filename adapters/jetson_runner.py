"""Jetson runner: the 8 FPS pipeline on the newest camera frame.

Subscribes the camera (``/camera/image/compressed`` and ``/camera/image``) and
``/uav/state``. Frames go into one slot (`hil.core.schedule.scheduler_offer`): a newer
frame replaces a waiting one, a frame older than one already processed is counted as
late and dropped. Every 125 ms of the runner's monotonic clock
(`hil.core.schedule.scheduler_poll`) it runs `hil.pipeline.Pipeline.step` on the
waiting frame with the newest telemetry stamped at or before the frame's stamp, and
publishes the detection, target estimate, flight and gimbal commands
(`hil.outputs.output_messages`) and the stage timings, with a ``transport`` stage
first: arrival minus the frame's publication time (the attachment's source
timestamp, the host's real-time clock, so the figure is meaningful when camera and
runner share a host or a synchronised clock).

The frame sequence number is the attachment's minus one (the camera sends ``n + 1``).
When no frame has arrived for `_SILENT_PERIODS` decision periods (375 ms at 8 FPS:
the camera fell silent) the runner does not go quiet: every period it steps the
controller without a frame (`hil.pipeline.Pipeline.step_without_frame`) with the
newest telemetry, so the controller hovers: the target-lost path without the search,
which cannot see without frames (docs/architecture.md §5; never fly blind), and
publishes that decision, with ``frame_seq`` the camera frame due at the
telemetry's stamp. Those steps publish no stage timing (there is no frame to time)
and are counted apart (``camera_silent_steps``). Once a state says the aircraft has
landed it stops processing. At exit it writes a
report: the digest over its outputs in publication order, frames processed, the
torch device of its neural-network part (`network_device`), and the detector with
the device it ran on (``detector``, ``detector_device``: the stage timings name the
stages only, docs/decisions.md). ``--detector`` is a `hil.detect.registry` spec;
``--device`` (``auto``, ``cpu``, ``cuda``) picks an ONNX detector's execution
provider (`hil.detect.device`: ``cuda`` where it is absent is one error line, exit 2;
``auto`` falls back to the CPU and says so) and the policy network's torch device.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

from hil_adapters.common import (
    LockstepLink,
    NodeConfig,
    add_common_arguments,
    common_from_args,
    percentiles_ms,
    run_cli,
    stop_on_signals,
    wall_ns,
    write_report,
)

from hil import topics
from hil.commands.options import GEOMETRY_HELP
from hil.live import DEFAULT_ENDPOINT, FoxgloveSink, endpoint

__all__ = [
    "NODE",
    "RunnerConfig",
    "add_arguments",
    "cli",
    "config_from_args",
    "main",
    "network_device",
]

#: The ROS 2 node name announced over liveliness.
NODE = "jetson_runner"

_LOG = logging.getLogger("hil_adapters.jetson_runner")

#: Telemetry samples kept to pair with frames (3 s at 30 Hz).
_TELEMETRY_KEPT = 90

#: No frame for this many decision periods means the camera is silent: report the
#: target lost (three periods: 375 ms at 8 FPS, before the bridge's 0.5 s hover timeout).
_SILENT_PERIODS = 3


@dataclass(frozen=True)
class RunnerConfig:
    """The runner's settings.

    Attributes:
        node: Shared node settings.
        fps: Processed frames per second (8: one per 125 ms).
        policy: Policy spec (`hil.policy.registry.load_policy`).
        geometry: ``linear`` or ``exact``.
        detector: Detector spec (`hil.detect.registry.load_detector`).
        device: ``auto``, ``cpu`` or ``cuda``: the detector's execution provider and
            the policy network's torch device.
        lockstep: Take part in the lockstep protocol (`hil.bus.clock`): step on the
            frame the bridge's ``advanced`` ack names, with that frame's state, instead
            of on a 125 ms timer.
        foxglove: ``HOST:PORT`` to serve what the runner sees and decides to Foxglove
            (`hil.live`), or None.
    """

    node: NodeConfig
    fps: int = 8
    policy: str = "baseline"
    geometry: str = "linear"
    lockstep: bool = False
    detector: str = "hsv"
    device: str = "auto"
    foxglove: str | None = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the runner's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument("--fps", type=int, default=8, help="processed frames per second")
    parser.add_argument(
        "--policy", default="baseline", help="baseline (default), ppo, ppo-float or a policy file"
    )
    parser.add_argument(
        "--geometry", choices=("linear", "exact"), default="linear", help=GEOMETRY_HELP
    )
    parser.add_argument("--lockstep", action="store_true", help="follow the /clock ticks")
    parser.add_argument("--detector", default="hsv", metavar="SPEC", help="hsv, cnn or PATH.onnx")
    parser.add_argument(
        "--device",
        choices=("auto", "cpu", "cuda"),
        default="auto",
        help="where the detector and the policy network run",
    )
    parser.add_argument(
        "--foxglove",
        nargs="?",
        const=DEFAULT_ENDPOINT,
        metavar="HOST:PORT",
        help="serve each processed frame, its outputs and the box live to Foxglove "
        f"(default {DEFAULT_ENDPOINT})",
    )


def config_from_args(args: argparse.Namespace) -> RunnerConfig:
    """Build the config from parsed options."""
    from hil.errors import UsageError

    if not 1 <= args.fps <= 1000:
        raise UsageError(f"--fps: expected 1-1000, found {args.fps}")
    if args.lockstep and args.fps != 8:
        raise UsageError(f"--lockstep: the clock ticks at 8 FPS, found --fps {args.fps}")
    if args.foxglove is not None:
        endpoint(args.foxglove)  # a bad one is one line before the node starts
    return RunnerConfig(
        node=common_from_args(args, "runner"),
        fps=args.fps,
        policy=args.policy,
        geometry=args.geometry,
        lockstep=args.lockstep,
        detector=args.detector,
        device=args.device,
        foxglove=args.foxglove,
    )


def network_device(policy: Any, requested: str = "auto") -> tuple[Any, str, str]:
    """Put a network policy on the torch device, and say which.

    A float MLP (`hil.policy.network.MlpPolicy`) goes to torch on the picked device
    when that is a GPU (`hil.policy.torch_policy`); on a CPU the numpy policy is kept
    (same math, faster for one observation). int8 policies run in integer numpy
    (bit-exact anywhere), ONNX ones in onnxruntime on the CPU. Torch is imported only
    for a network policy: importing it costs the runner about 190 MB.

    Args:
        policy: The loaded policy.
        requested: ``auto``, ``cpu`` or ``cuda``.

    Returns:
        ``(policy to run, device, note)``; device ``none`` for a policy without a
        network (the baseline).
    """
    from hil.policy.network import MlpPolicy

    inner = getattr(policy, "policy", policy)  # DisabledBranches wraps the network
    if not hasattr(inner, "observation_kind"):  # only network policies declare one
        return policy, "none", "the policy has no neural-network part"
    from hil.policy.torch_policy import TorchMlpPolicy, pick_device

    device, note = pick_device(requested)
    if isinstance(policy, MlpPolicy) and device == "cuda":
        return TorchMlpPolicy(policy.params, device, policy.name), device, note
    runtime = "numpy" if hasattr(inner, "params") else "onnxruntime"
    return policy, device, f"{note}; runs in {runtime} on the CPU"


def show(
    live: Any,
    result: Any,
    outputs: list[tuple[str, str, bytes]],
    typename: str,
    msg: Any,
    published_wall: int,
    arrival_wall: int,
) -> None:
    """Serve one processed frame live: the frame, its outputs and the box over it."""
    from hil.msgs.cdr import encode
    from hil.record import annotation_message

    topic = topics.CAMERA_IMAGE if typename.endswith("CompressedImage") else topics.CAMERA_IMAGE_RAW
    live.write_message(topic, typename, encode(msg, typename), arrival_wall, published_wall)
    now = wall_ns()
    for out_topic, out_type, cdr in outputs:
        live.write_message(out_topic, out_type, cdr, now, now)
    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    box = encode(annotation_message(result), box_type)
    live.write_message(topics.IMAGE_ANNOTATIONS, box_type, box, now, now)


class _Inputs:
    """The frame slot and the recent telemetry, filled on Zenoh threads."""

    def __init__(self) -> None:
        from hil.core.schedule import SchedulerState

        self.lock = threading.Lock()
        self.sched = SchedulerState()
        self.pending: tuple[Any, str, Any] | None = None  # (offered, typename, msg, ...)
        self.telemetry: deque[tuple[int, Any]] = deque(maxlen=_TELEMETRY_KEPT)
        self.landed = False
        self.last_frame_ns: int | None = None  # monotonic arrival of the newest frame
        self.received = 0
        self.bad = 0


def main(config: RunnerConfig, stop: threading.Event | None = None) -> int:
    """Run the runner until stopped (SIGINT/SIGTERM or ``stop``).

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop.
    """
    from hil import topics
    from hil.bus import LossCounter, Sample, ZenohTransport
    from hil.bus.clock import is_decision_frame
    from hil.bus.command_gate import PublisherLock
    from hil.capture import frame_from_message
    from hil.core.camera import profile_by_name
    from hil.core.controller import Telemetry
    from hil.core.schedule import (
        CAMERA_FPS,
        OfferedFrame,
        decision_period_ns,
        newest_frame_index,
        scheduler_offer,
        scheduler_poll,
    )
    from hil.detect.registry import detector_device, detector_name, load_detector
    from hil.errors import UsageError
    from hil.land import controller_params
    from hil.msgs import decode, encode, stamp_ns
    from hil.outputs import Digest, timing_message
    from hil.pipeline import Pipeline, StageTime
    from hil.policy.network import MlpPolicy
    from hil.policy.registry import load_policy
    from hil.sim.scenario import load_scenario

    scenario = load_scenario(config.node.scenario)
    policy = load_policy(config.policy)
    profile = profile_by_name(scenario.camera_profile)
    detector = load_detector(config.detector, config.device)
    detect_device, detect_note = detector_device(detector)
    policy, device, device_note = network_device(policy, config.device)
    if config.device == "cuda" and isinstance(policy, MlpPolicy) and device != "cuda":
        raise UsageError(f"--device cuda: torch has no CUDA device for the policy ({device_note})")
    pipeline = Pipeline(detector, policy, controller_params(scenario, config.geometry), profile)
    _LOG.info("torch device %s (%s)", device, device_note)
    _LOG.info("detector %s on %s (%s)", detector_name(detector), detect_device, detect_note)
    inputs = _Inputs()
    loss = LossCounter()
    state_type = topics.TOPIC_TYPES[topics.UAV_STATE]

    # Lockstep inputs, by frame index: frames and the telemetry of their capture.
    ls_frames: dict[int, tuple[int, str, Any, int, int]] = {}
    ls_states: dict[int, Telemetry] = {}
    link: LockstepLink | None = None
    ls_seen: set[int] = set()

    def on_frame(sample: Sample) -> None:
        arrival_wall, arrival_mono = wall_ns(), time.monotonic_ns()
        nonlocal frames_ignored
        att = sample.attachment
        if att is None:
            inputs.bad += 1
            return
        lock = frame_locks[sample.topic]
        with inputs.lock:
            if not lock.believes(att.gid, arrival_mono):
                frames_ignored += 1  # not the camera: never seen by the pipeline
                return
            lock.admit(att.gid, arrival_mono)
        msg = decode(sample.data, sample.typename)
        if link is not None:
            with link.cond:
                loss.observe(att)
                inputs.received += 1
                entry = (stamp_ns(msg.header), sample.typename, msg, att.timestamp_ns, arrival_wall)
                ls_frames[att.seq - 1] = entry
                ls_seen.add(att.seq - 1)
                link.cond.notify_all()
            return
        offered = OfferedFrame(att.seq - 1, stamp_ns(msg.header), arrival_mono)
        with inputs.lock:
            inputs.last_frame_ns = arrival_mono
            loss.observe(att)
            inputs.received += 1
            inputs.sched = scheduler_offer(inputs.sched, offered)
            if inputs.sched.pending is offered:
                inputs.pending = (offered, sample.typename, (msg, att.timestamp_ns, arrival_wall))

    def on_state(sample: Sample) -> None:
        nonlocal states_ignored
        att = sample.attachment
        now = time.monotonic_ns()
        with inputs.lock:
            if att is None or not state_lock.believes(att.gid, now):
                states_ignored += 1  # not the bridge: never telemetry, never "landed"
                return
            state_lock.admit(att.gid, now)
        msg = decode(sample.data, state_type)
        telemetry = Telemetry(
            height_m=float(msg.position.z),
            gimbal_pitch_deg=float(msg.gimbal_pitch_deg),
            yaw_deg=float(msg.yaw_deg),
            velocity_mps=(float(msg.velocity.x), float(msg.velocity.y)),
        )
        if link is not None:
            with link.cond:
                ls_states[int(msg.frame_seq)] = telemetry
                link.cond.notify_all()
            return
        with inputs.lock:
            inputs.telemetry.append((stamp_ns(msg.header), telemetry))
            inputs.landed = inputs.landed or bool(msg.landed)

    # Without a peer's key: its first publisher heard (learned again after 1 s of silence).
    state_lock = PublisherLock(config.node.peer_gid("dji_bridge", topics.UAV_STATE))
    frame_topics = (topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW)
    frame_locks = {
        t: PublisherLock(config.node.peer_gid("virtual_camera", t)) for t in frame_topics
    }
    states_ignored = frames_ignored = 0
    digest = Digest()
    frames = lost_target = rejected = no_telemetry = silent_steps = 0
    transport_ns: list[int] = []
    e2e_ns: list[int] = []
    period = decision_period_ns(config.fps)
    landed = False
    timing_type = topics.TOPIC_TYPES[topics.STAGE_TIMING]
    pubs: dict[str, Any] = {}

    def process(
        seq: int,
        stamp: int,
        telemetry: Telemetry,
        typename: str,
        msg: Any,
        published_wall: int,
        arrival_wall: int,
    ) -> int:
        """Step the pipeline on one frame, publish its outputs; return how many (digest)."""
        nonlocal frames, lost_target, rejected
        frame = frame_from_message(typename, msg, seq, stamp, telemetry, topics.CAMERA_IMAGE)
        result = pipeline.step(frame)
        transport = arrival_wall - published_wall
        first = result.timings[0].start_ns
        timed = dataclasses.replace(
            result,
            timings=(StageTime("transport", first - transport, transport), *result.timings),
        )
        outputs = digest.add_step(result)
        for topic, _, cdr in outputs:
            pubs[topic].publish(cdr, wall_ns())
        if live is not None:
            show(live, result, outputs, typename, msg, published_wall, arrival_wall)
        e2e_ns.append(wall_ns() - published_wall)
        transport_ns.append(transport)
        pubs[topics.STAGE_TIMING].publish(encode(timing_message(timed), timing_type), wall_ns())
        frames += 1
        lost_target += result.output.target_lost
        rejected += result.output.bbox_rejected
        return len(outputs)

    def report_silent(stamp: int, telemetry: Telemetry) -> None:
        """No frame for a while: step without one (hover), publish the decision."""
        nonlocal silent_steps
        seq = newest_frame_index(stamp, CAMERA_FPS)
        result = pipeline.step_without_frame(seq, stamp, telemetry)
        for topic, _, cdr in digest.add_step(result):
            pubs[topic].publish(cdr, wall_ns())
        if silent_steps == 0:
            _LOG.warning("no camera frame: %s", result.output.phase.name)
        silent_steps += 1

    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
        contextlib.ExitStack() as serving,
    ):
        live = None
        if config.foxglove is not None:
            host, port = endpoint(config.foxglove)
            live = serving.enter_context(FoxgloveSink(host, port, channels=topics.TOPIC_TYPES))
            _LOG.warning("Foxglove live view on ws://%s:%d", host, live.port)
        pubs.update(
            {
                topic: bus.publisher(topic, topics.TOPIC_TYPES[topic])
                for topic in (*topics.DIGEST_TOPICS, topics.STAGE_TIMING)
            }
        )
        if config.lockstep:
            link = LockstepLink(
                bus, NODE, (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION), config.node
            )
        for topic in frame_topics:
            bus.subscribe(topic, topics.TOPIC_TYPES[topic], on_frame)
        bus.subscribe(topics.UAV_STATE, state_type, on_state)
        k = 0
        while link is not None and not stopped.is_set():
            # Lockstep: tick k's frame once the bridge has advanced to t_k.
            link.poll_ready()

            def due(lk: LockstepLink = link, k: int = k) -> bool:
                adv = lk.acks.find("dji_bridge", ("advanced",), k)
                return adv is not None and adv.frame in ls_frames and adv.frame in ls_states

            if not link.wait(due, 0.1):
                continue
            adv = link.acks.find("dji_bridge", ("advanced",), k)
            assert adv is not None
            n = adv.frame
            with link.cond:
                stamp, typename, msg, published_wall, arrival_wall = ls_frames[n]
                telemetry = ls_states[n]
                for old in [i for i in ls_frames if i <= n]:
                    del ls_frames[old]
                for old in [i for i in ls_states if i <= n]:
                    del ls_states[old]
            count = process(n, stamp, telemetry, typename, msg, published_wall, arrival_wall)
            link.ack("step", k, n, outputs=count)
            link.acks.forget_before(k + 1)
            k += 1
        while link is None and not stopped.is_set():
            now = time.monotonic_ns()
            tick = (now // period + 1) * period
            if stopped.wait((tick - now) / 1e9):
                break
            with inputs.lock:
                inputs.sched, offered = scheduler_poll(inputs.sched, time.monotonic_ns(), period)
                pending, inputs.pending = inputs.pending, None
                landed = inputs.landed
                history = list(inputs.telemetry)
                last_frame = inputs.last_frame_ns
            if landed:
                continue  # touchdown: nothing left to decide
            if offered is None or pending is None or pending[0] is not offered:
                silent = last_frame is not None and (
                    time.monotonic_ns() - last_frame > _SILENT_PERIODS * period
                )
                if silent and history:
                    report_silent(*history[-1])
                continue
            _, typename, (msg, published_wall, arrival_wall) = pending
            older = [t for s, t in history if s <= offered.stamp_ns]
            if not older:
                no_telemetry += 1
                continue
            telemetry = older[-1]
            process(
                offered.seq,
                offered.stamp_ns,
                telemetry,
                typename,
                msg,
                published_wall,
                arrival_wall,
            )
    with inputs.lock:
        sched = inputs.sched
        received = inputs.received
        landed = inputs.landed
    lost_frames = loss.lost_total
    if config.lockstep and ls_seen:
        # The lockstep camera renders only the decision frames: the others are gaps by design.
        lost_frames -= sum(not is_decision_frame(n) for n in range(max(ls_seen) + 1))
    write_report(
        config.node.report,
        {
            "node": NODE,
            "digest": digest.hexdigest(),
            "frames_processed": frames,
            "target_lost_frames": lost_target,
            "bbox_rejected": rejected,
            "final_phase": "LANDED" if landed else pipeline.state.phase.name,
            "policy": policy.name,
            "geometry": config.geometry,
            "device": device,
            "device_note": device_note,
            "detector": detector_name(detector),
            "detector_device": detect_device,
            "detector_device_note": detect_note,
            "frames_received": received,
            "frames_superseded": sched.superseded,
            "frames_late": sched.late,
            "frames_without_telemetry": no_telemetry,
            "camera_silent_steps": silent_steps,
            "states_ignored": states_ignored,
            "frames_ignored": frames_ignored,
            "published": bus.sent(),
            **({} if link is None else link.ignored()),
            "frames_lost": lost_frames,
            "transport": percentiles_ms(transport_ns),
            "frame_to_command": percentiles_ms(e2e_ns),
        },
    )
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node jetson-runner") -> int:
    """The command line: ``hil node jetson-runner [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
