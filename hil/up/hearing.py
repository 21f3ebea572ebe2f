"""The launcher's own hearing: when ``hil up`` itself fell behind, its watch was blind.

The stall watch (`hil.up.supervisor.StallWatch`) hears each node's heartbeat through
callbacks in the launcher's process. When that process is starved (no CPU on a loaded
machine, the GIL held by a recording of raw frames over TLS, a SIGSTOP), every
heartbeat arrives late at once: the nodes look silent while it was the launcher that
could not listen. `SelfBeat` is the launcher's own heartbeat: a thread that sleeps
`SELF_PERIOD_S` on the monotonic clock and needs what a heartbeat callback needs
(the process scheduled, the GIL) to wake; a wake later than `BLIND_AFTER_S` past its
period is a blind span, from its last wake on time to this one.

A node's silence is judged by `watched_silence`: its longest piece outside every
blind span. Only that piece counts against the stall limit (the rest the launcher
did not hear, so it cannot say). A blind span longer than the shortest stall limit
could hide a whole stall: the run's stall verdict is then unknown and the run fails
saying so (`hil.up.faults.verdict_reasons`, docs/decisions.md).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "BLIND_AFTER_S",
    "SELF_PERIOD_S",
    "BlindSpan",
    "SelfBeat",
    "blind_reason",
    "lag_line",
    "watched_silence",
]

#: The period of the launcher's own heartbeat.
SELF_PERIOD_S = 0.05
#: How late past its period a wake of it is a blind span: well above a loaded
#: machine's scheduling jitter, well below the shortest stall limit (0.05 s).
BLIND_AFTER_S = 0.1


def watched_silence(start: float, end: float, blind: Iterable[tuple[float, float]]) -> float:
    """The longest piece of the silence ``[start, end]`` outside every blind span.

    A pure function of intervals: the spans may overlap, come in any order, or lie
    outside the silence. The silence seen only through blind spans is not counted.

    Args:
        start: When the silence began (its last heartbeat).
        end: When it ended (the next heartbeat, or now).
        blind: ``(from, to)`` spans when the launcher could not listen.

    Returns:
        Seconds, 0 when the blind spans cover the whole silence.
    """
    longest, cur = 0.0, start
    for b0, b1 in sorted(blind):
        if b0 >= end:
            break
        if b1 <= cur:
            continue
        longest = max(longest, b0 - cur)
        cur = b1
        if cur >= end:
            return longest
    return max(longest, end - cur)


@dataclass(frozen=True)
class BlindSpan:
    """A time the launcher could not listen: its own heartbeat was late.

    Attributes:
        at_s: Its last wake on time, in seconds since the watch started.
        length_s: Until it woke again (the span it could not vouch for).
        late_s: How late that wake was past its period.
        unwatched: Longer than the shortest stall limit: a stall could hide in it.
    """

    at_s: float
    length_s: float
    late_s: float
    unwatched: bool

    def to_json(self) -> dict[str, Any]:
        """The span as a JSON object (rounded to the millisecond)."""
        return {
            "at_s": round(self.at_s, 3),
            "length_s": round(self.length_s, 3),
            "late_s": round(self.late_s, 3),
            "unwatched": self.unwatched,
        }


def blind_reason(span: dict[str, Any], limit_s: float) -> str:
    """The verdict's reason for an unwatched span (`BlindSpan.to_json`'s object)."""
    at, length = float(span["at_s"]), float(span["length_s"])
    return (
        f"hil up could not watch from t={at:.2f} s to t={at + length:.2f} s: its own "
        f"heartbeat was late by {float(span['late_s']):.2f} s (the launcher fell behind; "
        f"longer than the shortest stall limit, {limit_s:.2f} s, so whether a node "
        "stalled then is unknown)"
    )


def lag_line(lag: dict[str, Any]) -> str:
    """The summary's line of a run's ``launcher_lag`` (`hil.up.supervisor.StallWatch.lag`).

    ``hil up fell behind 2 times, its own heartbeat late by up to 1.47 s; excused as
    its lag: dji_bridge, jetson_runner; unwatched t=3.10-4.62 s``.
    """
    spans = lag.get("blind") or []
    excused = sorted({str(stall["node"]) for stall in lag.get("excused") or ()})
    line = (
        f"hil up fell behind {len(spans)} time{'s' if len(spans) != 1 else ''}, its own "
        f"heartbeat late by up to {float(lag.get('longest_late_s') or 0.0):.2f} s"
    )
    if excused:
        line += f"; excused as its lag: {', '.join(excused)}"
    unwatched = [
        f"t={float(s['at_s']):.2f}-{float(s['at_s']) + float(s['length_s']):.2f} s"
        for s in spans
        if s.get("unwatched")
    ]
    if unwatched:
        line += f"; unwatched {', '.join(unwatched)}"
    return line


class SelfBeat:
    """The launcher's own heartbeat on a daemon thread; its late wakes are blind spans.

    Args:
        period_s: Its period (`SELF_PERIOD_S`).
        blind_after_s: How late a wake is a blind span (`BLIND_AFTER_S`).
        clock: Monotonic seconds.
    """

    def __init__(
        self,
        period_s: float = SELF_PERIOD_S,
        blind_after_s: float = BLIND_AFTER_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.period_s = period_s
        self._period, self._after, self._clock = period_s, blind_after_s, clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._last = clock()
        self._spans: list[tuple[float, float]] = []
        self._thread = threading.Thread(target=self._run, name="hil-up-selfbeat", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        stopped = False
        while not stopped:
            stopped = self._stop.wait(self._period)
            now = self._clock()  # also at the stop: a span open until then is closed
            with self._lock:
                if now - self._last - self._period > self._after:
                    self._spans.append((self._last, now))
                self._last = now

    def spans(
        self, now: float | None = None, include_open: bool = True
    ) -> list[tuple[float, float]]:
        """The blind spans so far (monotonic ``(from, to)``), and one still open to ``now``.

        The open one: a look of the watch that runs before this thread woke (after a
        SIGCONT the threads wake in any order) sees the launcher still blind.
        """
        t = self._clock() if now is None else now
        with self._lock:
            spans = list(self._spans)
            late = t - self._last - self._period > self._after
            if include_open and late and not self._stop.is_set():
                spans.append((self._last, t))
        return spans

    def stop(self) -> list[tuple[float, float]]:
        """Stop the thread; the blind spans it found."""
        self._stop.set()
        self._thread.join(1.0)
        with self._lock:
            return list(self._spans)
