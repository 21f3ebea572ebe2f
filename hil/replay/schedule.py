"""Which frames a replay processes when the log names none: the runner's tick grid.

A log without recorded outputs is scheduled as the runner would: every 125 ms of
stream time (from the first frame) the newest frame captured by then. Also the
window test and the dropped-frame gaps a replay reports.
"""

from __future__ import annotations

import itertools
from typing import Generic, TypeVar

from hil.core.schedule import decision_period_ns

__all__ = ["TickSchedule", "frame_gaps", "inside"]

T = TypeVar("T")


class TickSchedule(Generic[T]):
    """The newest frame per decision tick, on the log's own tick grid.

    A frame belongs to the first tick at or after its capture, whatever the window;
    a tick's frame is released once a frame of a later tick arrives.

    Args:
        anchor_ns: The grid's origin: the log's first camera frame's stamp.
    """

    def __init__(self, anchor_ns: int) -> None:
        self._anchor = anchor_ns
        self._period = decision_period_ns(8)
        self._tick: int | None = None
        self._candidate: T | None = None  # newest frame for the tick

    def offer(self, stamp: int, frame: T) -> T | None:
        """Take in a frame captured at ``stamp``; return the previous tick's, if done."""
        anchor, period = self._anchor, self._period
        tick = anchor + max(0, -(-(stamp - anchor) // period)) * period
        done = None
        if self._tick is not None and tick > self._tick and self._candidate is not None:
            done = self._candidate
        self._tick = tick
        self._candidate = frame
        return done

    def last(self, end_ns: int | None, stamp_to_log: int) -> T | None:
        """The last waiting frame, if its tick falls inside the window (log time)."""
        if self._candidate is not None and (
            end_ns is None or (self._tick or 0) + stamp_to_log < end_ns
        ):
            return self._candidate
        return None


def inside(stamp: int, start_ns: int | None, end_ns: int | None) -> bool:
    """Whether a stamp lies in the half-open window [start, end)."""
    return (start_ns is None or stamp >= start_ns) and (end_ns is None or stamp < end_ns)


def frame_gaps(stamps: list[int], t0: int) -> list[dict[str, float]]:
    """Gaps between consecutive frames (by stamp) over three median periods."""
    ordered = sorted(set(stamps))
    steps = [b - a for a, b in itertools.pairwise(ordered)]
    if len(steps) < 2:
        return []
    period = sorted(steps)[len(steps) // 2]
    return [
        {"start_s": (a - t0) / 1e9, "length_s": (b - a) / 1e9}
        for a, b in itertools.pairwise(ordered)
        if b - a > 3 * period
    ]
