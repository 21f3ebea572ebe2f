"""A landing recorded as a DJI aircraft records it, by the real ``rosbag record``.

hil simulates a landing (`simulate`, the loop of `hil.land.run_landing` with the
world sampled on its own 10 ms grid as well, so the truth is known at every
sample); rospy nodes in Debian's Python (`dji_wrapper_node.py`) publish it in real
time under the DJI Onboard SDK ROS wrapper's names, types and rates (3.x, the
subscription path of A3/N3/M600/M210: ``dji_sdk/src/modules/dji_sdk_node.cpp``
``initDataSubscribeFromFC`` and ``dji_sdk_node_publisher.cpp``), each message
stamped a moment (0 to `JITTER_MS`) after its instant, as the wrapper stamps with
``ros::Time::now()`` in its callback; the real ``rosbag record`` (LZ4 and bz2)
writes what it receives (`record_landing`).

The camera is published twice: raw ``sensor_msgs/Image`` (rgb8, the wrapper's
``main_camera_images``) and as ``image_transport``'s compressed topic
``main_camera_images/compressed`` (``sensor_msgs/CompressedImage``, JPEG, format
``rgb8; jpeg compressed bgr8``). The LZ4 bag records the raw topic, the bz2 bag the
compressed one; both record the telemetry, the controller's Joy setpoints and the
simulator's truth ``/sim/platform`` (the test's, not the aircraft's: stamped as the
frame it goes with, so resim can measure its track).
"""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from hil.capture import SceneCamera
from hil.core.camera import profile_by_name
from hil.core.schedule import (
    CAMERA_FPS,
    PROCESSED_FPS,
    decision_period_ns,
    frame_stamp_ns,
    newest_frame_index,
)
from hil.detect.registry import DEFAULT_DETECTOR, load_detector
from hil.land import controller_params
from hil.log.joy_setpoint import setpoint_axes
from hil.pipeline import Pipeline
from hil.policy.baseline import BaselinePolicy
from hil.sim.scenario import load_scenario
from hil.sim.world import MAX_STEP_NS, World, WorldState

from .support import ROS_PYTHON, ros_env

NODE = Path(__file__).with_name("dji_wrapper_node.py")
SCENARIO = Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "fixture-landing.toml"
CAMERA = "/dji_sdk/main_camera_images"
COMPRESSED = CAMERA + "/compressed"
JOY = "/dji_sdk/flight_control_setpoint_generic"
TELEMETRY = [
    "/dji_sdk/attitude",
    "/dji_sdk/velocity",
    "/dji_sdk/height_above_takeoff",
    "/dji_sdk/gimbal_angle",
    "/dji_sdk/flight_status",
    "/dji_sdk/local_position",
]
TRUTH = "/sim/platform"
#: The wrapper's stamp latency, drawn from 0 to this (dji_wrapper_node.py, "Stamps").
JITTER_MS = 4.0


@dataclass
class Timeline:
    """What the simulated landing gives the nodes to publish (plain Python, pickled).

    Attributes:
        samples: Every 10 ms from 0.3 s before the first frame (the start held):
            ``(t_ns, x, y, z, vx, vy, vz, yaw_deg, gimbal_pitch_deg, touched_down)``.
        frames: Every 30 FPS frame: ``(t_ns, index, platform_x, platform_y)``; its
            JPEG is ``jpegs[i]``, its rgb8 pixels row ``i`` of the raw file.
        jpegs: The frames' JPEG bytes.
        joys: Every decision tick: ``(t_ns, axes)``, the generic setpoint sent then.
        phases: Every decision tick: ``(t_ns, frame index, phase name)`` after its step.
        width: Image width.
        height: Image height.
        landed: Whether the simulated landing touched down inside the target.
    """

    samples: list[tuple[float, ...]] = field(default_factory=list)
    frames: list[tuple[int, int, float, float]] = field(default_factory=list)
    jpegs: list[bytes] = field(default_factory=list)
    joys: list[tuple[int, list[float]]] = field(default_factory=list)
    phases: list[tuple[int, int, str]] = field(default_factory=list)
    width: int = 0
    height: int = 0
    landed: bool = False


def _sample(state: WorldState) -> tuple[float, ...]:
    u = state.uav
    pitch = state.gimbal.pitch_deg
    return (state.t_ns, u.x, u.y, u.z, u.vx, u.vy, u.vz, u.yaw_deg, pitch, u.touched_down)


def simulate(raw_path: Path, seed: int | None = None, timeout_ns: int | None = None) -> Timeline:
    """Fly the fixture landing in process, keeping every 10 ms state and every frame.

    The loop is `hil.land.run_landing`'s (its order and timing); stopping the world
    on its own 10 ms grid as well changes nothing (its sub-steps end there anyway).

    Args:
        raw_path: Where the frames' rgb8 pixels go, one after another.
        seed: Overrides the scenario's seed.
        timeout_ns: Stop the flight here (default: the scenario's timeout).

    Returns:
        The timeline.
    """
    scenario = load_scenario(str(SCENARIO))
    seed = scenario.seed if seed is None else seed
    profile = profile_by_name(scenario.camera_profile)
    world = World(scenario, seed, camera_fps=CAMERA_FPS)
    camera = SceneCamera(profile, scenario.render, seed)
    pipeline = Pipeline(
        load_detector(DEFAULT_DETECTOR), BaselinePolicy(), controller_params(scenario), profile
    )
    period = decision_period_ns(PROCESSED_FPS)
    end_ns = scenario.timeout_ns if timeout_ns is None else timeout_ns
    out = Timeline(width=profile.width, height=profile.height)
    # The wrapper publishes before the camera starts: the aircraft holds its start.
    first = _sample(world.state)
    out.samples += [(t, *first[1:]) for t in range(-300 * 10**6, 10**6, MAX_STEP_NS)]

    def advance(t_ns: int) -> None:
        grid = (world.state.t_ns // MAX_STEP_NS + 1) * MAX_STEP_NS
        while grid <= t_ns:
            world.advance_to(grid)
            out.samples.append(_sample(world.state))
            grid += MAX_STEP_NS
        world.advance_to(t_ns)

    last = -1
    k = 0
    with raw_path.open("wb") as raw:
        while k * period <= end_ns and world.touchdown is None:
            t_k = k * period
            index = newest_frame_index(t_k, CAMERA_FPS)
            frame = None
            for n in range(last + 1, index + 1):
                advance(frame_stamp_ns(n, CAMERA_FPS))
                if world.touchdown is not None:
                    break
                state = world.state
                shot = camera.capture_state(n, frame_stamp_ns(n, CAMERA_FPS), state)
                pixels = cv2.imdecode(np.frombuffer(shot.data, np.uint8), cv2.IMREAD_COLOR)
                raw.write(cv2.cvtColor(pixels, cv2.COLOR_BGR2RGB).tobytes())
                out.jpegs.append(shot.data)
                out.frames.append((shot.stamp_ns, n, state.platform.x, state.platform.y))
                frame = shot
            last = index
            if world.touchdown is not None:
                break
            advance(t_k)
            if world.touchdown is not None or frame is None:
                break
            result = pipeline.step(frame)
            world.set_flight_command(result.output.flight)
            world.set_gimbal_command(result.output.gimbal)
            out.phases.append((t_k, frame.seq, pipeline.state.phase.name))
            axes = setpoint_axes(result.output.flight)
            if axes is not None:
                out.joys.append((t_k, [float(a) for a in axes]))
            k += 1
        # The wrapper goes on publishing a moment after touchdown.
        advance(world.state.t_ns + 300_000_000)
    touchdown = world.touchdown
    out.landed = bool(touchdown and touchdown.inside_target)
    return out


def record_landing(root: Path, timeline: Timeline, raw_path: Path) -> dict[str, Path]:
    """Publish the timeline with rospy nodes and record it with the real ``rosbag record``.

    Args:
        root: A folder for the bags.
        timeline: The simulated landing.
        raw_path: Its frames' pixels (`simulate`).

    Returns:
        ``{"lz4": raw-camera bag, "bz2": compressed-camera bag}``.
    """
    from .support import roscore

    plan = root / "timeline.pickle"
    plan.write_bytes(pickle.dumps(vars(timeline), protocol=4))
    bags = {"lz4": root / "dji_raw_lz4.bag", "bz2": root / "dji_compressed_bz2.bag"}
    common = [*TELEMETRY, JOY, TRUTH]
    with roscore() as uri:
        env = ros_env(uri)
        # Simulated time: the node's /clock drives rosbag record's receive times.
        subprocess.run(["rosparam", "set", "/use_sim_time", "true"], env=env, check=True)
        recorders = [
            subprocess.Popen(
                [
                    "rosbag",
                    "record",
                    f"--{kind}",
                    "--buffsize=2048",
                    "-O",
                    str(path),
                    *common,
                    CAMERA if kind == "lz4" else COMPRESSED,
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                start_new_session=True,
            )
            for kind, path in bags.items()
        ]
        try:
            node = subprocess.run(
                [ROS_PYTHON, str(NODE), str(plan), str(raw_path), "2", str(JITTER_MS), "0"],
                env=env,
                capture_output=True,
                text=True,
                timeout=300,
                check=False,
            )
            if node.returncode != 0:
                raise RuntimeError(f"dji_wrapper_node failed: {node.stderr[-2000:]}")
            time.sleep(1.0)  # the recorders write what they have received
        finally:
            for proc in recorders:
                os.killpg(proc.pid, signal.SIGINT)
            for proc in recorders:
                try:
                    proc.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
    for path in bags.values():
        if not path.is_file():
            raise RuntimeError(f"rosbag record wrote no {path.name}")
    return bags
