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

What the runner takes in (the frame slot, the telemetry, their publishers) is
`hil_adapters.runner_inputs`; this module builds the pipeline and runs its loops.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import logging
import sys
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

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
from hil_adapters.runner_inputs import FRAME_TOPICS, RunnerInputs

from hil import topics
from hil.commands.options import (
    add_detector_argument,
    add_device_argument,
    add_geometry_argument,
    add_policy_argument,
)
from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.live import DEFAULT_ENDPOINT, FoxgloveSink, endpoint

if TYPE_CHECKING:
    from hil.bus import Publisher, ZenohTransport
    from hil.core.controller import Telemetry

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
    policy: str = DEFAULT_POLICY
    geometry: str = DEFAULT_GEOMETRY
    lockstep: bool = False
    detector: str = DEFAULT_DETECTOR
    device: str = "auto"
    foxglove: str | None = None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the runner's options to ``parser``."""
    add_common_arguments(parser)
    parser.add_argument("--fps", type=int, default=8, help="processed frames per second")
    add_policy_argument(parser)
    add_geometry_argument(parser)
    parser.add_argument("--lockstep", action="store_true", help="follow the /clock ticks")
    add_detector_argument(parser)
    add_device_argument(parser)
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
        device=args.device or RunnerConfig.device,  # none given: the node picks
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


class _Runner:
    """The runner node: built from its config, `open` on a session, one loop, `report`.

    Building loads the scenario, the detector, the policy and the pipeline (bad specs
    and an absent CUDA fail here, before Zenoh); `open` makes the publishers, the live
    view and the lockstep link and subscribes the inputs; `run_lockstep` or
    `run_timed` steps the pipeline until stopped.

    Args:
        config: The runner's settings.
    """

    def __init__(self, config: RunnerConfig) -> None:
        from hil.core.camera import profile_by_name
        from hil.core.schedule import decision_period_ns
        from hil.detect.registry import detector_device, detector_name, load_detector
        from hil.errors import UsageError
        from hil.land import controller_params
        from hil.outputs import Digest
        from hil.pipeline import Pipeline
        from hil.policy.network import MlpPolicy
        from hil.policy.registry import load_policy
        from hil.sim.scenario import load_scenario

        scenario = load_scenario(config.node.scenario)
        policy = load_policy(config.policy)
        profile = profile_by_name(scenario.camera_profile)
        detector = load_detector(config.detector, config.device)
        self.detect_device, self.detect_note = detector_device(detector)
        policy, self.device, self.device_note = network_device(policy, config.device)
        if config.device == "cuda" and isinstance(policy, MlpPolicy) and self.device != "cuda":
            raise UsageError(
                f"--device cuda: torch has no CUDA device for the policy ({self.device_note})"
            )
        self.pipeline = Pipeline(
            detector, policy, controller_params(scenario, config.geometry), profile
        )
        self.detector = detector_name(detector)
        _LOG.info("torch device %s (%s)", self.device, self.device_note)
        _LOG.info("detector %s on %s (%s)", self.detector, self.detect_device, self.detect_note)
        self.config = config
        self.scenario = scenario
        self.policy_name: str = policy.name
        self.inputs = RunnerInputs(config.node)
        self.digest = Digest()
        self.frames = self.lost_target = self.rejected = self.no_telemetry = 0
        self.silent_steps = 0
        self.transport_ns: list[int] = []
        self.e2e_ns: list[int] = []
        self.period = decision_period_ns(config.fps)
        self.pubs: dict[str, Publisher] = {}
        self.live: FoxgloveSink | None = None

    def open(self, bus: ZenohTransport, serving: contextlib.ExitStack) -> LockstepLink | None:
        """Serve Foxglove, publish, subscribe; return the lockstep link (None: timed)."""
        if self.config.foxglove is not None:
            host, port = endpoint(self.config.foxglove)
            self.live = serving.enter_context(FoxgloveSink(host, port, channels=topics.TOPIC_TYPES))
            _LOG.warning("Foxglove live view on ws://%s:%d", host, self.live.port)
        self.pubs.update(
            {
                topic: bus.publisher(topic, topics.TOPIC_TYPES[topic])
                for topic in (*topics.DIGEST_TOPICS, topics.STAGE_TIMING)
            }
        )
        if self.config.lockstep:
            from hil.sim.pipeline_timing import LoopSchedule

            scenario = self.scenario
            seed = scenario.seed if self.config.node.seed is None else self.config.node.seed
            self.inputs.schedule = LoopSchedule(scenario.pipeline, seed, scenario.timeout_ns)
            self.inputs.link = LockstepLink(
                bus, NODE, (topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION), self.config.node
            )
        for topic in FRAME_TOPICS:
            bus.subscribe(topic, topics.TOPIC_TYPES[topic], self.inputs.on_frame)
        bus.subscribe(topics.UAV_STATE, topics.TOPIC_TYPES[topics.UAV_STATE], self.inputs.on_state)
        return self.inputs.link

    def process(
        self,
        seq: int,
        stamp: int,
        telemetry: Telemetry,
        typename: str,
        msg: Any,
        published_wall: int,
        arrival_wall: int,
    ) -> int:
        """Step the pipeline on one frame, publish its outputs; return how many (digest)."""
        from hil.capture import frame_from_message
        from hil.msgs import encode
        from hil.outputs import timing_message
        from hil.pipeline import StageTime

        frame = frame_from_message(typename, msg, seq, stamp, telemetry, topics.CAMERA_IMAGE)
        result = self.pipeline.step(frame)
        transport = arrival_wall - published_wall
        first = result.timings[0].start_ns
        timed = dataclasses.replace(
            result,
            timings=(StageTime("transport", first - transport, transport), *result.timings),
        )
        outputs = self.digest.add_step(result)
        for topic, _, cdr in outputs:
            self.pubs[topic].publish(cdr, wall_ns())
        if self.live is not None:
            show(self.live, result, outputs, typename, msg, published_wall, arrival_wall)
        self.e2e_ns.append(wall_ns() - published_wall)
        self.transport_ns.append(transport)
        timing_type = topics.TOPIC_TYPES[topics.STAGE_TIMING]
        self.pubs[topics.STAGE_TIMING].publish(
            encode(timing_message(timed), timing_type), wall_ns()
        )
        self.frames += 1
        self.lost_target += result.output.target_lost
        self.rejected += result.output.bbox_rejected
        return len(outputs)

    def report_silent(self, stamp: int, telemetry: Telemetry) -> None:
        """No frame for a while: step without one (hover), publish the decision."""
        from hil.core.schedule import CAMERA_FPS, newest_frame_index

        seq = newest_frame_index(stamp, CAMERA_FPS)
        result = self.pipeline.step_without_frame(seq, stamp, telemetry)
        for topic, _, cdr in self.digest.add_step(result):
            self.pubs[topic].publish(cdr, wall_ns())
        if self.silent_steps == 0:
            _LOG.warning("no camera frame: %s", result.output.phase.name)
        self.silent_steps += 1

    def run_lockstep(self, link: LockstepLink, stopped: threading.Event) -> None:
        """Lockstep: tick k's frame once the bridge has advanced to t_k, until stopped."""
        inputs = self.inputs
        k = 0
        while not stopped.is_set():
            link.poll_ready()

            def due(lk: LockstepLink = link, k: int = k) -> bool:
                adv = lk.acks.find("dji_bridge", ("advanced",), k)
                return adv is not None and inputs.has_step(adv.frame)

            if not link.wait(due, 0.1):
                continue
            adv = link.acks.find("dji_bridge", ("advanced",), k)
            assert adv is not None
            n = adv.frame
            (stamp, typename, msg, published_wall, arrival_wall), telemetry = inputs.take_step(n)
            count = self.process(n, stamp, telemetry, typename, msg, published_wall, arrival_wall)
            link.ack("step", k, n, outputs=count)
            link.acks.forget_before(k + 1)
            k += 1

    def run_timed(self, stopped: threading.Event) -> None:
        """Free running: every decision period, the waiting frame, until stopped."""
        period = self.period
        while not stopped.is_set():
            now = time.monotonic_ns()
            tick = (now // period + 1) * period
            if stopped.wait((tick - now) / 1e9):
                break
            offered, pending, landed, history, last_frame = self.inputs.poll(period)
            if landed:
                continue  # touchdown: nothing left to decide
            if offered is None or pending is None or pending[0] is not offered:
                silent = last_frame is not None and (
                    time.monotonic_ns() - last_frame > _SILENT_PERIODS * period
                )
                if silent and history:
                    self.report_silent(*history[-1])
                continue
            _, typename, (msg, published_wall, arrival_wall) = pending
            older = [t for s, t in history if s <= offered.stamp_ns]
            if not older:
                self.no_telemetry += 1
                continue
            telemetry = older[-1]
            self.process(
                offered.seq,
                offered.stamp_ns,
                telemetry,
                typename,
                msg,
                published_wall,
                arrival_wall,
            )

    def report(self, bus: ZenohTransport) -> dict[str, Any]:
        """The runner's report, after its loop."""
        inputs = self.inputs
        with inputs.lock:
            sched = inputs.sched
            received = inputs.received
            landed = inputs.landed
        link = inputs.link
        return {
            "node": NODE,
            "digest": self.digest.hexdigest(),
            "frames_processed": self.frames,
            "target_lost_frames": self.lost_target,
            "bbox_rejected": self.rejected,
            "final_phase": "LANDED" if landed else self.pipeline.state.phase.name,
            "policy": self.policy_name,
            "geometry": self.config.geometry,
            "device": self.device,
            "device_note": self.device_note,
            "detector": self.detector,
            "detector_device": self.detect_device,
            "detector_device_note": self.detect_note,
            "frames_received": received,
            "frames_superseded": sched.superseded,
            "frames_late": sched.late,
            "frames_without_telemetry": self.no_telemetry,
            "camera_silent_steps": self.silent_steps,
            "states_ignored": inputs.states_ignored,
            "frames_ignored": inputs.frames_ignored,
            "published": bus.sent(),
            **({} if link is None else link.ignored()),
            "frames_lost": inputs.lost_frames(),
            "transport": percentiles_ms(self.transport_ns),
            "frame_to_command": percentiles_ms(self.e2e_ns),
        }


def main(config: RunnerConfig, stop: threading.Event | None = None) -> int:
    """Run the runner until stopped (SIGINT/SIGTERM or ``stop``).

    Args:
        config: The settings.
        stop: An event that stops it (for tests running it in a thread).

    Returns:
        0 after a clean stop.
    """
    from hil.bus import ZenohTransport

    runner = _Runner(config)
    with (
        stop_on_signals(stop) as stopped,
        ZenohTransport(config.node.zenoh, node=NODE, gid_key=config.node.gid_key) as bus,
        contextlib.ExitStack() as serving,
    ):
        link = runner.open(bus, serving)
        if link is not None:
            runner.run_lockstep(link, stopped)
        else:
            runner.run_timed(stopped)
    write_report(config.node.report, runner.report(bus))
    return 0


def cli(argv: list[str] | None = None, prog: str = "hil node jetson-runner") -> int:
    """The command line: ``hil node jetson-runner [options]``."""
    return int(run_cli(prog, add_arguments, config_from_args, main, argv))


if __name__ == "__main__":
    sys.exit(cli())
