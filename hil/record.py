"""Recording a closed-loop run: every stream of it, as ROS 2 messages, into MCAP.

Per processed frame the recorder writes, stamped in stream time:

* the camera frame as the pipeline received it — ``sensor_msgs/msg/CompressedImage``
  on `topics.CAMERA_IMAGE` when the scenario sends JPEG, ``sensor_msgs/msg/Image``
  (bgr8) on `topics.CAMERA_IMAGE_RAW` when it sends raw frames — and its
  ``CameraInfo``;
* the aircraft state the pipeline was given (``hil_msgs/msg/UavState``, with the
  frame's sequence number), so that a replay feeds the pipeline the same telemetry;
* the pipeline's outputs (detection, target estimate, flight and gimbal commands),
  the stage timings and a Foxglove ``ImageAnnotations`` box over the image;
* the simulator's truth of where the platform is (`PLATFORM_TRUTH`,
  ``geometry_msgs/msg/PointStamped`` in the ``map`` frame, beside the aircraft's
  ``UavState``), for a top-down plot of the two; no node publishes it.

Times follow rosbag2: ``publish_time`` is when the sender stamped the message (the
frame's capture stamp for camera and state, the decision tick for outputs) and
``log_time`` when the recorder received it — in process, the same stream times,
told as wall-clock instants: the scenario's ``[run] start_time`` plus stream time,
so that Foxglove's timeline shows a date. The messages' own ``header.stamp`` stays
stream time, the simulation's clock from 0 (as ROS's ``use_sim_time``): the digest
is over those bytes, so the start time never changes it.
"""

from __future__ import annotations

import datetime
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from hil import __version__, topics
from hil.core.camera import CameraProfile, profile_by_name
from hil.defaults import DEFAULT_DETECTOR
from hil.msgs.cdr import encode, header, new
from hil.msgs.typestore import POINT2, POINTS_ANNOTATION, TEXT_ANNOTATION
from hil.outputs import FRAME_ID, output_messages, timing_message

if TYPE_CHECKING:
    from hil.detect.protocol import Detector
    from hil.log.writer import McapWriter
    from hil.pipeline import Frame, StepResult
    from hil.policy.protocol import Policy
    from hil.results import LandingResult
    from hil.sim.scenario import Scenario
    from hil.sim.world import World, WorldState

__all__ = [
    "PLATFORM_TRUTH",
    "PLATFORM_TRUTH_TYPE",
    "RECORDED_TOPICS",
    "LandingRecorder",
    "MessageSink",
    "annotation_message",
    "box_annotation",
    "fly_recorded",
    "landing_metadata",
    "recording_metadata",
    "uav_state_message",
]


#: The platform's true position, as the simulator knows it (recorded, never on the bus).
PLATFORM_TRUTH = "/sim/platform"
PLATFORM_TRUTH_TYPE = "geometry_msgs/msg/PointStamped"
#: Every topic a `LandingRecorder` may write, with its type.
RECORDED_TOPICS: dict[str, str] = {**topics.TOPIC_TYPES, PLATFORM_TRUTH: PLATFORM_TRUTH_TYPE}


class MessageSink(Protocol):
    """Where recorded messages go (an MCAP writer, or a test's list)."""

    def write_message(
        self, topic: str, typename: str, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        """Write one CDR message."""
        ...


def uav_state_message(state: WorldState, frame_seq: int, stamp_ns: int) -> Any:
    """The aircraft state the pipeline was given for frame ``frame_seq``."""
    uav = state.uav
    return new(
        topics.TOPIC_TYPES[topics.UAV_STATE],
        header=header(stamp_ns, "map"),
        frame_seq=frame_seq,
        position={"x": uav.x, "y": uav.y, "z": uav.z},
        velocity={"x": uav.vx, "y": uav.vy, "z": uav.vz},
        yaw_deg=uav.yaw_deg,
        gimbal_pitch_deg=state.gimbal.pitch_deg,
        altitude_m=uav.z,
        flying=not uav.touched_down,
        landed=uav.touched_down,
        hovering_timeout=not uav.command_fresh,
        land_requested=uav.landing,
    )


def annotation_message(result: StepResult) -> Any:
    """A Foxglove box (and label) over the detection, for the image panel."""
    return box_annotation(result.stamp_ns, result.detection, result.output.phase.name)


def box_annotation(stamp_ns: int, det: Any, label: str) -> Any:
    """A Foxglove box over a detection (a `Detection` or a decoded ``hil_msgs`` one).

    Args:
        stamp_ns: The frame's capture stamp.
        det: Has ``found``, ``xmin``, ``ymin``, ``xmax``, ``ymax`` and ``confidence``.
        label: Shown after the confidence (the controller's phase).

    Returns:
        The ``foxglove_msgs/msg/ImageAnnotations`` message.
    """
    from hil.capture import IMAGE_FRAME_ID  # the renderer's module: only where frames are

    stamp = header(stamp_ns, IMAGE_FRAME_ID).stamp
    points = []
    texts = []
    if det.found:
        corners = [
            (det.xmin, det.ymin),
            (det.xmax, det.ymin),
            (det.xmax, det.ymax),
            (det.xmin, det.ymax),
        ]
        colour = {"r": 0.1, "g": 1.0, "b": 0.2, "a": 1.0}
        points.append(
            {
                "timestamp": stamp,
                "type": 2,  # LINE_LOOP
                "points": [new(POINT2, x=x, y=y) for x, y in corners],
                "outline_color": colour,
                "outline_colors": [],
                "fill_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.0},
                "thickness": 3.0,
            }
        )
        texts.append(
            {
                "timestamp": stamp,
                "position": {"x": det.xmin, "y": max(0.0, det.ymin - 8.0)},
                "text": f"{det.confidence:.2f} {label}".rstrip(),
                "font_size": 18.0,
                "text_color": colour,
                "background_color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 0.6},
            }
        )
    typestore_name = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    return _annotations(typestore_name, points, texts)


def _annotations(typename: str, points: list[dict[str, Any]], texts: list[dict[str, Any]]) -> Any:
    """Build ImageAnnotations from plain dicts (nested messages via `new`)."""
    return new(
        typename,
        circles=[],
        points=[new(POINTS_ANNOTATION, **p) for p in points],
        texts=[new(TEXT_ANNOTATION, **t) for t in texts],
    )


#: The outputs that act on the aircraft (logged when they act).
_COMMAND_TOPICS = frozenset({topics.FLIGHT_CONTROL, topics.GIMBAL_ROTATION})


class LandingRecorder:
    """Writes every stream of a closed-loop run to a `MessageSink`.

    Use as ``run_landing(..., on_frame=recorder.record)``; to record the whole
    30 FPS camera stream, not just the processed frames, make it with
    ``all_frames=True`` and pass ``on_camera=recorder.record_camera`` as well.
    """

    def __init__(
        self,
        sink: MessageSink,
        profile: CameraProfile,
        *,
        all_frames: bool = False,
        start_time_ns: int = 0,
    ) -> None:
        """Record into ``sink``.

        Args:
            sink: Where the messages go.
            profile: The camera's profile (for ``CameraInfo``).
            all_frames: The caller also passes every camera frame to `record_camera`.
            start_time_ns: The instant (ns since the Unix epoch) of stream time 0,
                added to every log and publish time (``Scenario.start_time_ns``).
        """
        self.sink = sink
        self.profile = profile
        self.all_frames = all_frames
        self.start_time_ns = start_time_ns
        self.messages = 0

    def _put(self, topic: str, typename: str, msg: Any, log_ns: int, pub_ns: int) -> None:
        start = self.start_time_ns
        data = encode(msg, typename)
        self.sink.write_message(topic, typename, data, start + log_ns, start + pub_ns)
        self.messages += 1

    def record_camera(self, frame: Frame, captured: WorldState) -> None:
        """Record one camera frame with its CameraInfo and the state at its capture."""
        from hil.capture import camera_info_message, frame_message

        stamp = frame.stamp_ns
        topic, typename, msg = frame_message(frame)
        self._put(topic, typename, msg, stamp, stamp)
        info = camera_info_message(self.profile, stamp)
        self._put(topics.CAMERA_INFO, topics.TOPIC_TYPES[topics.CAMERA_INFO], info, stamp, stamp)
        state = uav_state_message(captured, frame.seq, stamp)
        self._put(topics.UAV_STATE, topics.TOPIC_TYPES[topics.UAV_STATE], state, stamp, stamp)
        plat = captured.platform
        truth = new(
            PLATFORM_TRUTH_TYPE,
            header=header(stamp, "map"),
            point={"x": plat.x, "y": plat.y, "z": 0.0},
        )
        self._put(PLATFORM_TRUTH, PLATFORM_TRUTH_TYPE, truth, stamp, stamp)

    def record(
        self,
        frame: Frame,
        captured: WorldState,
        result: StepResult,
        t_ns: int,
        act_ns: int | None = None,
    ) -> None:
        """Record one processed frame: its inputs at capture, its outputs at ``t_ns``.

        The flight and gimbal commands are logged at ``act_ns``, when they act on
        the aircraft: with ``[pipeline]`` latencies a command's log time less its
        header stamp (the frame's capture) is its whole way through the loop.

        Args:
            frame: The frame as the pipeline received it.
            captured: The world at the frame's capture stamp.
            result: The pipeline's step.
            t_ns: The instant the outputs were decided.
            act_ns: The instant the commands act (default ``t_ns``).
        """
        act = t_ns if act_ns is None else act_ns
        stamp = frame.stamp_ns
        if not self.all_frames:  # else record_camera has written it already
            self.record_camera(frame, captured)
        for out_topic, out_type, out_msg in output_messages(result):
            when = act if out_topic in _COMMAND_TOPICS else t_ns
            self._put(out_topic, out_type, out_msg, when, when)
        timing_type = topics.TOPIC_TYPES[topics.STAGE_TIMING]
        self._put(topics.STAGE_TIMING, timing_type, timing_message(result), t_ns, t_ns)
        ann_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
        self._put(topics.IMAGE_ANNOTATIONS, ann_type, annotation_message(result), stamp, stamp)


def recording_metadata(
    scenario_name: str,
    scenario_source: str,
    seed: int,
    policy: str,
    geometry: str,
    speed_mps: float,
    camera_profile: str,
    detector: str = DEFAULT_DETECTOR,
    detector_device: str = "cpu",
    start_time_ns: int = 0,
) -> dict[str, str]:
    """The ``hil`` metadata record of a recording; replay reads the settings back.

    ``scenario_source`` is where the scenario can be found again: a built-in's name
    or the path as the user gave it, never resolved to this machine's absolute path.
    ``detector`` is the detector's spec (`hil.detect.registry`), which replay loads
    again; ``detector_device`` where it ran (the stage timings do not say it).
    ``start_time_ns`` is the log time of stream time 0 (`LandingRecorder`), also
    written as an ISO 8601 ``start_time``.
    """
    epoch = datetime.datetime(1970, 1, 1, tzinfo=datetime.UTC)
    start = epoch + datetime.timedelta(microseconds=start_time_ns // 1000)
    return {
        "harness": "hil",
        "version": __version__,
        "scenario": scenario_name,
        "scenario_source": scenario_source,
        "seed": str(seed),
        "policy": policy,
        "geometry": geometry,
        "speed_mps": repr(speed_mps),
        "camera_profile": camera_profile,
        "frame_id": FRAME_ID,
        "detector": detector,
        "detector_device": detector_device,
        "start_time_ns": str(start_time_ns),
        "start_time": start.isoformat().replace("+00:00", "Z"),
    }


def landing_metadata(
    scenario: Scenario,
    source: str,
    seed: int | None,
    policy: Policy,
    detector: Detector,
    geometry: str,
) -> dict[str, str]:
    """`recording_metadata` of a landing about to be flown (`fly_recorded`).

    Args:
        scenario: The scenario.
        source: Where it came from, as given (a built-in's name or the path).
        seed: Overrides the scenario's seed.
        policy: The policy in the slot.
        detector: The detector.
        geometry: ``linear`` or ``exact``.

    Returns:
        The ``hil`` metadata record.
    """
    from hil.detect.registry import detector_device, detector_name

    return recording_metadata(
        scenario.name,
        source,
        scenario.seed if seed is None else seed,
        policy.name,
        geometry,
        scenario.uav.speed_mps,
        scenario.camera_profile,
        detector_name(detector),
        detector_device(detector)[0],
        start_time_ns=scenario.start_time_ns,
    )


def fly_recorded(
    scenario: Scenario,
    seed: int | None,
    policy: Policy,
    detector: Detector,
    *,
    geometry: str,
    writer: McapWriter | None = None,
    live: MessageSink | None = None,
    all_frames: bool = False,
    on_step: Callable[[StepResult, World], None] | None = None,
) -> LandingResult:
    """Fly one landing (`hil.land.run_landing`) with every stream recorded, served or both.

    Recording only reads what the loop produces: the result and its digest are those
    of the same landing flown without it.

    Args:
        scenario: The scenario.
        seed: Overrides the scenario's seed.
        policy: The policy in the slot.
        detector: The detector.
        geometry: ``linear`` or ``exact``.
        writer: The recording (opened with `landing_metadata`); it also gets the
            result, as the ``hil.result`` metadata record.
        live: A live view (`hil.live.FoxgloveSink`).
        all_frames: Record every 30 FPS camera frame, not only the processed ones.
        on_step: `run_landing`'s ``on_step``.

    Returns:
        The landing's result.
    """
    from hil.land import run_landing
    from hil.live import TeeSink

    recorder = LandingRecorder(
        TeeSink([writer, live]),
        profile_by_name(scenario.camera_profile),
        all_frames=all_frames,
        start_time_ns=scenario.start_time_ns,
    )
    result = run_landing(
        scenario,
        seed,
        policy,
        geometry=geometry,
        detector=detector,
        on_step=on_step,
        on_frame=recorder.record,
        on_camera=recorder.record_camera if all_frames else None,
    )
    if writer is not None:
        writer.write_metadata("hil.result", {k: str(v) for k, v in result.to_json().items()})
    return result
