"""Frame timing: the 30 FPS camera clock and the 8 FPS processing clock.

Stream time is int nanoseconds. Camera frame ``n`` is captured at
``floor(n · 1e9 / camera_fps)`` and decision ``k`` happens at ``k · period``; at each
decision the pipeline takes the newest frame captured at or before it (docs/architecture.md §5),
so frames in between are skipped, never queued.

For a runner on a real clock (frames arriving over a network, late or out of
order), `scheduler_offer` and `scheduler_poll` keep the same rule: one slot holding
the newest frame, at most one frame processed per period window.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = [
    "CAMERA_FPS",
    "NS_PER_S",
    "PROCESSED_FPS",
    "OfferedFrame",
    "SchedulerState",
    "decision_period_ns",
    "frame_stamp_ns",
    "newest_frame_index",
    "scheduler_offer",
    "scheduler_poll",
]

NS_PER_S = 1_000_000_000
#: The Mavic Air's live view: 30 frames per second.
CAMERA_FPS = 30
#: The controller's processing rate (the paper's): 8 frames per second, one per 125 ms.
PROCESSED_FPS = 8


def frame_stamp_ns(index: int, fps: int) -> int:
    """Capture stamp of camera frame ``index`` at ``fps`` frames per second."""
    return (index * NS_PER_S) // fps


def newest_frame_index(t_ns: int, fps: int) -> int:
    """Index of the newest frame whose capture stamp is ``<= t_ns`` (t_ns >= 0).

    ``floor(n·1e9/fps) <= t``  ⟺  ``n·1e9 < fps·(t + 1)``, so the answer is the
    largest ``n`` below ``fps·(t + 1) / 1e9``.
    """
    if t_ns < 0:
        raise ValueError(f"t_ns={t_ns}, expected >= 0")
    return (fps * (t_ns + 1) - 1) // NS_PER_S


def decision_period_ns(processed_fps: int) -> int:
    """The processing period; 8 FPS gives exactly 125 ms."""
    if processed_fps <= 0:
        raise ValueError(f"processed_fps={processed_fps}, expected > 0")
    return NS_PER_S // processed_fps


@dataclass(frozen=True, slots=True)
class OfferedFrame:
    """A frame that reached the runner.

    Attributes:
        seq: Camera sequence number (increasing with capture time).
        stamp_ns: Capture stamp.
        arrival_ns: When it reached the runner (the runner's clock).
    """

    seq: int
    stamp_ns: int
    arrival_ns: int


@dataclass(frozen=True, slots=True)
class SchedulerState:
    """The runner's frame slot: at most one frame waits, the newest.

    Attributes:
        pending: The newest frame not yet processed, or None.
        last_seq: Sequence number of the last processed frame (-1: none yet).
        last_window: Index of the period window of the last processing (-1: none).
        superseded: Frames replaced by a newer one before they could be processed.
        late: Frames that arrived after a newer one had been processed; they are
            never processed (out of order) and count as deadline misses.
    """

    pending: OfferedFrame | None = None
    last_seq: int = -1
    last_window: int = -1
    superseded: int = 0
    late: int = 0


def scheduler_offer(state: SchedulerState, frame: OfferedFrame) -> SchedulerState:
    """A frame arrives: keep it if it is the newest, count it otherwise."""
    if frame.seq <= state.last_seq:
        return replace(state, late=state.late + 1)
    if state.pending is None:
        return replace(state, pending=frame)
    if frame.seq > state.pending.seq:
        return replace(state, pending=frame, superseded=state.superseded + 1)
    return replace(state, superseded=state.superseded + 1)


def scheduler_poll(
    state: SchedulerState, now_ns: int, period_ns: int
) -> tuple[SchedulerState, OfferedFrame | None]:
    """Take the waiting frame if this period window has not processed one yet.

    Windows are ``[k·period, (k+1)·period)`` of the runner's clock: at most one frame
    is processed per window, always the newest that has arrived, never one older
    than a frame already processed. Memory is one frame, whatever arrives.
    """
    window = now_ns // period_ns
    if state.pending is None or window <= state.last_window:
        return state, None
    frame = state.pending
    return replace(state, pending=None, last_seq=frame.seq, last_window=window), frame
