"""The Jetson runner's work for one processed frame, as one deterministic step.

frame bytes → decode → detect → geometry + policy (the pure controller) → commands.

The same `Pipeline` runs in process (``hil land``), behind Zenoh (the Jetson runner
adapter) and open loop over a recorded log (replay). Its decisions depend only on
the frame and telemetry it is given; the wall clock is read only to measure each
stage's latency, which goes to `StepResult.timings` and never back into a decision
(docs/architecture.md §4).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from hil.core.camera import CameraProfile
from hil.core.controller import (
    ControllerInput,
    ControllerOutput,
    ControllerParams,
    ControllerState,
    Telemetry,
    controller_step,
    initial_state,
)
from hil.core.geometry import BBox
from hil.detect.protocol import Detection, Detector
from hil.policy.protocol import Policy
from hil.sim.codec import decode_frame

__all__ = ["STAGES", "Frame", "Pipeline", "StageTime", "StepResult"]

#: The measured stages, in order.
STAGES: tuple[str, ...] = ("decode", "detect", "control")


@dataclass(frozen=True, slots=True)
class Frame:
    """One camera frame as it arrives at the runner.

    A frame comes either raw (``image``, a ``sensor_msgs/Image`` bgr8 on the wire)
    or compressed (``format`` and ``data`` of a ``sensor_msgs/CompressedImage``);
    the decode stage turns the second into the first.

    Attributes:
        seq: Camera frame sequence number.
        stamp_ns: Capture stamp, stream time.
        telemetry: Aircraft state at the capture stamp.
        image: The raw (H, W, 3) BGR frame, or None when compressed.
        format: ``CompressedImage.format`` (``jpeg`` or ``png``) when compressed.
        data: The compressed bytes.
    """

    seq: int
    stamp_ns: int
    telemetry: Telemetry
    image: NDArray[np.uint8] | None = None
    format: str = ""
    data: bytes = b""


@dataclass(frozen=True, slots=True)
class StageTime:
    """Wall-clock time of one stage (``perf_counter_ns`` of the runner's host)."""

    name: str
    start_ns: int
    duration_ns: int


@dataclass(frozen=True, slots=True)
class StepResult:
    """Everything one processed frame produced.

    Attributes:
        frame_seq: Sequence number of the frame.
        stamp_ns: Its capture stamp.
        detection: What the detector found.
        output: The controller's decision.
        timings: Wall-clock latency of each stage, in `STAGES` order.
    """

    frame_seq: int
    stamp_ns: int
    detection: Detection
    output: ControllerOutput
    timings: tuple[StageTime, ...]


class Pipeline:
    """Frame in, commands out; keeps the controller state between frames."""

    def __init__(
        self,
        detector: Detector,
        policy: Policy,
        params: ControllerParams,
        profile: CameraProfile,
        clock: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        self.detector = detector
        self.policy = policy
        # The policy says what it reads; the controller builds that observation.
        kind = getattr(policy, "observation_kind", params.observation)
        # And whether its branches are a correction around the platform's velocity.
        ff = bool(getattr(policy, "feed_forward", params.tracking_feed_forward))
        if (kind, ff) != (params.observation, params.tracking_feed_forward):
            params = replace(params, observation=kind, tracking_feed_forward=ff)
        self.params = params
        self.profile = profile
        self._clock = clock
        self._state: ControllerState = initial_state()

    @property
    def state(self) -> ControllerState:
        """The controller state after the last frame."""
        return self._state

    def step_without_frame(self, seq: int, stamp_ns: int, telemetry: Telemetry) -> StepResult:
        """Step the controller when no frame came at all (the camera fell silent).

        The controller takes its target-lost path without searching: it hovers
        (`hil.core.controller.ControllerInput.camera`). No stage is timed.

        Args:
            seq: The camera frame due at ``stamp_ns``.
            stamp_ns: The decision's stamp (the telemetry's).
            telemetry: The newest aircraft state.
        """
        inputs = ControllerInput(stamp_ns, None, telemetry, camera=False)
        self._state, output = controller_step(
            self._state, inputs, self.params, self.profile, self.policy.act
        )
        return StepResult(seq, stamp_ns, Detection.not_found(), output, ())

    def step(self, frame: Frame) -> StepResult:
        """Process one frame.

        Args:
            frame: The newest frame and its telemetry.

        Returns:
            The detection, decision and stage timings.

        Raises:
            FrameDecodeError: The frame bytes do not decode.
        """
        clock = self._clock
        t0 = clock()
        image = frame.image if frame.image is not None else decode_frame(frame.format, frame.data)
        t1 = clock()
        detection = self.detector.detect(image)
        t2 = clock()
        bbox = (
            BBox(detection.xmin, detection.ymin, detection.xmax, detection.ymax)
            if detection.found
            else None
        )
        row = detection.centre_row if detection.found else None
        inputs = ControllerInput(frame.stamp_ns, bbox, frame.telemetry, centre_row=row)
        self._state, output = controller_step(
            self._state, inputs, self.params, self.profile, self.policy.act
        )
        t3 = clock()
        timings = (
            StageTime("decode", t0, t1 - t0),
            StageTime("detect", t1, t2 - t1),
            StageTime("control", t2, t3 - t2),
        )
        return StepResult(frame.seq, frame.stamp_ns, detection, output, timings)
