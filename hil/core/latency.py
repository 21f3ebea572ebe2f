"""The pipeline's latencies in the closed loop: which frame each decision takes, and when.

A camera frame ``n`` is captured at ``c_n`` (`hil.core.schedule.frame_stamp_ns`),
reaches the runner at ``a_n = c_n + camera_n`` unless it is dropped, and the runner
processes at most one frame at a time and at most one per period window (the
`scheduler_poll` rule). A decision starts at the earliest instant ``s`` that is

- no earlier than the previous decision's end (the pipeline is busy until then),
- in a later period window than the previous start,
- no earlier than the arrival of some frame newer than the last one processed,

and takes the newest frame (highest sequence number) that has arrived by ``s``: a
frame that arrives while the pipeline is busy replaces the one waiting. Its command
is decided at ``s + process_n`` and acts on the aircraft at ``decided + command_n``,
but never before the previous command acts: the command link delivers in order, and a
command overtaken in that queue acts at the same instant as the one behind it and is
replaced at once (docs/decisions.md). With every latency 0 and no drops this is the
plain schedule: decision ``k`` at ``k · period`` on the newest frame captured by then.

Pure: the per-frame latencies come in as a function of the frame number (the sim
draws them from the run's seed, `hil.sim.pipeline_model`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hil.core.schedule import frame_stamp_ns, newest_frame_index

__all__ = [
    "NO_LATENCY",
    "Decision",
    "FrameTiming",
    "next_decision",
]


@dataclass(frozen=True, slots=True)
class FrameTiming:
    """The latencies one camera frame would meet, ns (each >= 0).

    Attributes:
        dropped: The frame never reaches the runner.
        camera_ns: Capture → the frame at the runner (the live-view link).
        process_ns: The frame at the runner → its command decided.
        command_ns: Decided → the command acting on the aircraft.
    """

    dropped: bool = False
    camera_ns: int = 0
    process_ns: int = 0
    command_ns: int = 0


#: The timing of every frame when a scenario sets no ``[pipeline]`` knob.
NO_LATENCY = FrameTiming()


@dataclass(frozen=True, slots=True)
class Decision:
    """One processed frame and the instants of its way through the loop, ns.

    Attributes:
        seq: The camera frame processed.
        capture_ns: Its capture stamp.
        arrival_ns: When it reached the runner.
        start_ns: When the pipeline took it.
        decided_ns: When its command was decided.
        act_ns: When its command acts on the aircraft.
    """

    seq: int
    capture_ns: int
    arrival_ns: int
    start_ns: int
    decided_ns: int
    act_ns: int


def next_decision(
    prev: Decision | None,
    timing: Callable[[int], FrameTiming],
    camera_fps: int,
    period_ns: int,
    horizon_ns: int,
) -> Decision | None:
    """The decision after ``prev`` (the first when None), or None past the horizon.

    Args:
        prev: The previous decision, or None for the first.
        timing: The latencies of camera frame ``n``; must not drop every frame.
        camera_fps: The camera's frame rate.
        period_ns: The processing period.
        horizon_ns: No decision starts after this instant (the run's timeout).

    Returns:
        The decision, or None when it would start after ``horizon_ns``.
    """
    if prev is None:
        earliest, last_seq, last_act = 0, -1, 0
    else:
        window_end = (prev.start_ns // period_ns + 1) * period_ns
        earliest, last_seq, last_act = max(prev.decided_ns, window_end), prev.seq, prev.act_ns
    # The first arrival of a frame newer than the last processed: frames arrive no
    # earlier than their capture, so the search stops at the first capture past it.
    first_arrival: int | None = None
    n = last_seq + 1
    while first_arrival is None or frame_stamp_ns(n, camera_fps) < first_arrival:
        capture = frame_stamp_ns(n, camera_fps)
        if capture > horizon_ns and first_arrival is None:
            return None
        t = timing(n)
        if not t.dropped:
            arrival = capture + t.camera_ns
            first_arrival = arrival if first_arrival is None else min(first_arrival, arrival)
        n += 1
    start = max(earliest, first_arrival)
    if start > horizon_ns:
        return None
    # The newest frame that has arrived by the start: the slot keeps the highest seq.
    for m in range(newest_frame_index(start, camera_fps), last_seq, -1):
        t = timing(m)
        capture = frame_stamp_ns(m, camera_fps)
        if not t.dropped and capture + t.camera_ns <= start:
            decided = start + t.process_ns
            act = max(decided + t.command_ns, last_act)
            return Decision(m, capture, capture + t.camera_ns, start, decided, act)
    raise AssertionError("a frame arrived by the start")  # first_arrival <= start
