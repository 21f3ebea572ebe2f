"""`hil budget --topic-map`'s rule for DJI's generic setpoints, property-tested.

Logs written with hil's own MCAP writer: frames (``CompressedImage``) stamped on a
camera clock and recorded on another, and Joy setpoints stamped with the capture
stamp of the frame they answer (docs/decisions.md, "A DJI bag's latency").
"""

from __future__ import annotations

from pathlib import Path
from tempfile import TemporaryDirectory

from hypothesis import given, settings
from hypothesis import strategies as st

from hil.budget import setpoint_latencies
from hil.log.reader import open_log
from hil.log.writer import McapWriter
from hil.msgs import encode, header, new

CAMERA, JOY = "/dji_sdk/main_camera_images/compressed", "/dji_sdk/flight_control_setpoint_generic"
IMAGE_T, JOY_T = "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/Joy"
MS = 1_000_000
PERIOD = 125 * MS
T0 = 10**9  # the first capture stamp: a zero stamp is an unset one (`setpoint_stamp`)


def _write(
    path: Path, offset: int, delays: list[int], answers: list[tuple[int, list[int]]]
) -> None:
    with McapWriter(path) as w:
        for i, d in enumerate(delays):
            img = new(
                IMAGE_T, header=header(T0 + i * PERIOD, "MAIN_CAMERA"), format="jpeg", data=b"\xff"
            )
            t = T0 + i * PERIOD + offset + d
            w.write_message(CAMERA, IMAGE_T, encode(img, IMAGE_T), t, t)
        for frame, arrivals in answers:
            for a in arrivals:
                joy = new(
                    JOY_T,
                    header=header(T0 + frame * PERIOD, ""),
                    axes=[0.0] * 4 + [75.0],
                    buttons=[],
                )
                t = T0 + frame * PERIOD + offset + a
                w.write_message(JOY, JOY_T, encode(joy, JOY_T), t, t)


@settings(max_examples=30, deadline=None)
@given(
    offset=st.integers(0, 10**12),
    delays=st.lists(st.integers(0, 50 * MS), min_size=1, max_size=8),
    data=st.data(),
)
def test_each_answered_frame_is_judged_once_from_its_capture_to_its_first_setpoint(
    offset, delays, data
):
    """Latency = first arrival − (capture + the soonest frame's delivery), one per frame,
    never below 0 (a setpoint can reach the recorder before its frame did)."""
    frames = data.draw(st.sets(st.integers(0, len(delays) - 1)), label="answered frames")
    answers = [
        (
            f,
            data.draw(
                st.lists(st.integers(0, 400 * MS), min_size=1, max_size=3), label=f"joys {f}"
            ),
        )
        for f in sorted(frames)
    ]
    with TemporaryDirectory() as tmp:
        log = Path(tmp) / "dji.mcap"
        _write(log, offset, delays, answers)
        with open_log(log) as reader:
            e2e, unmatched = setpoint_latencies(reader, CAMERA, JOY)
    floor = min(delays)
    assert unmatched == 0
    assert e2e == [max(0, min(arrivals) - floor) for _, arrivals in answers]
