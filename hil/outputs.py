"""The pipeline's outputs as ROS 2 messages, and the determinism digest over them.

Per processed frame the pipeline emits, in this order, a Detection, a
TargetEstimate, a FlightControl and a GimbalRotation, each stamped with the frame's
capture stamp and carrying its sequence number (docs/architecture.md §3). The digest is the
sha256 over their CDR bytes in that stream order (docs/architecture.md §4); StageTiming is
published beside them but left out of the digest because it holds wall-clock
measurements.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, Any

from hil import topics
from hil.msgs.cdr import encode, header, new

if TYPE_CHECKING:  # only annotations: the bridge records states without the pipeline
    from hil.pipeline import StepResult

__all__ = ["Digest", "output_messages", "timing_message"]

#: ``header.frame_id`` of the pipeline's outputs.
FRAME_ID = "camera_optical"


def output_messages(result: StepResult) -> list[tuple[str, str, Any]]:
    """Return ``(topic, typename, message)`` for each output of one frame, in order.

    Args:
        result: One pipeline step.

    Returns:
        The Detection, TargetEstimate, FlightControl and GimbalRotation messages.
    """
    hdr = header(result.stamp_ns, FRAME_ID)
    seq = result.frame_seq
    det = result.detection
    out = result.output
    est = out.estimate
    flight = out.flight
    msgs: list[tuple[str, Any]] = [
        (
            topics.DETECTION,
            new(
                topics.TOPIC_TYPES[topics.DETECTION],
                header=hdr,
                frame_seq=seq,
                found=det.found,
                xmin=det.xmin,
                ymin=det.ymin,
                xmax=det.xmax,
                ymax=det.ymax,
                confidence=det.confidence,
            ),
        ),
        (
            topics.TARGET_ESTIMATE,
            new(
                topics.TOPIC_TYPES[topics.TARGET_ESTIMATE],
                header=hdr,
                frame_seq=seq,
                valid=est is not None,
                theta_deg=est.theta_deg if est else 0.0,
                phi_deg=est.phi_deg if est else 0.0,
                omega_deg=est.omega_deg if est else 0.0,
                d1_m=est.d1_m if est else 0.0,
                d2_m=est.d2_m if est else 0.0,
                h_m=est.h_m if est else 0.0,
                platform_speed_mps=est.platform_speed_mps if est else 0.0,
            ),
        ),
        (
            topics.FLIGHT_CONTROL,
            new(
                topics.TOPIC_TYPES[topics.FLIGHT_CONTROL],
                header=hdr,
                frame_seq=seq,
                pitch=flight.pitch,
                roll=flight.roll,
                yaw=flight.yaw,
                vertical_throttle=flight.vertical_throttle,
                roll_pitch_mode=int(flight.roll_pitch_mode),
                yaw_mode=int(flight.yaw_mode),
                vertical_mode=int(flight.vertical_mode),
                coordinate_system=int(flight.coordinate_system),
                land=flight.land,
                phase=int(out.phase),
            ),
        ),
        (
            topics.GIMBAL_ROTATION,
            new(
                topics.TOPIC_TYPES[topics.GIMBAL_ROTATION],
                header=hdr,
                frame_seq=seq,
                mode=int(out.gimbal.mode),
                pitch=out.gimbal.pitch,
            ),
        ),
    ]
    return [(topic, topics.TOPIC_TYPES[topic], msg) for topic, msg in msgs]


def timing_message(result: StepResult) -> Any:
    """Return the StageTiming message of one frame (wall-clock, not digested)."""
    return new(
        topics.TOPIC_TYPES[topics.STAGE_TIMING],
        header=header(result.stamp_ns, FRAME_ID),
        frame_seq=result.frame_seq,
        capture_ns=result.stamp_ns,
        stage=[t.name for t in result.timings],
        start_ns=[t.start_ns for t in result.timings],
        duration_ns=[t.duration_ns for t in result.timings],
    )


class Digest:
    """sha256 over output messages' CDR bytes, in stream order."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()
        self.count = 0

    def update(self, cdr: bytes) -> None:
        """Add one message's CDR bytes (with the encapsulation header)."""
        self._hash.update(cdr)
        self.count += 1

    def add_step(self, result: StepResult) -> list[tuple[str, str, bytes]]:
        """Encode one frame's outputs, add them, and return ``(topic, type, cdr)``."""
        encoded = [(t, ty, encode(m, ty)) for t, ty, m in output_messages(result)]
        for _, _, cdr in encoded:
            self.update(cdr)
        return encoded

    def hexdigest(self) -> str:
        """Return the digest so far as 64 hex characters."""
        return self._hash.hexdigest()
