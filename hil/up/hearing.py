"""The launcher's own hearing: when ``hil up`` itself fell behind, its watch was blind.

The stall watch (`hil.up.supervisor.StallWatch`) hears each node's heartbeat through
callbacks in the launcher's process. When that process is starved (no CPU on a loaded
machine, the GIL held by a recording of raw frames over TLS, a SIGSTOP), every
heartbeat arrives late at once: the nodes look silent while it was the launcher that
could not listen (measured: its Zenoh receive path held up by a raw recording over
TLS while its Python threads ran on time). `SelfBeat` is the launcher's own
heartbeat, published every `SELF_PERIOD_S` from a session of its own linked only to
the launcher's, and heard where the nodes' are, in a callback of the launcher's
session; a hearing later than `BLIND_AFTER_S` past its period is a blind span, from
the last hearing on time to this one.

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

from hil import topics

__all__ = [
    "BEAT_TOPIC",
    "BEAT_TYPE",
    "BLIND_AFTER_S",
    "SELF_PERIOD_S",
    "BlindSpan",
    "SelfBeat",
    "blind_reason",
    "lag_line",
    "watched_silence",
]

#: The launcher's own heartbeat's topic and type (`SelfBeat.over_bus`).
BEAT_TOPIC = topics.LAUNCHER_BEAT
BEAT_TYPE = "std_msgs/msg/String"
#: The period of the launcher's own heartbeat.
SELF_PERIOD_S = 0.05
#: How late past its period a hearing of it is a blind span: well above a loaded
#: machine's scheduling jitter, well below the default stall limit (0.5 s).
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
        if b1 <= cur or b1 <= b0:  # behind it, or empty: it splits nothing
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
    """The launcher's own heartbeat; the gaps in its hearing of it are blind spans.

    Without a bus, a daemon thread's wakes are the heartbeat (the process's CPU and
    interpreter lock). With one (`over_bus`), the thread publishes the heartbeat
    from a session of its own, linked only to the launcher's, and it is heard where
    the nodes' are: in a callback of the launcher's session, so a receive path held
    up inside Zenoh is seen too.

    Args:
        period_s: Its period (`SELF_PERIOD_S`).
        blind_after_s: How late a hearing is a blind span (`BLIND_AFTER_S`).
        clock: Monotonic seconds.
        publisher: The heartbeat's publisher (None: the thread's wakes are heard).
        session: Its session, closed by `stop`.
    """

    def __init__(
        self,
        period_s: float = SELF_PERIOD_S,
        blind_after_s: float = BLIND_AFTER_S,
        clock: Callable[[], float] = time.monotonic,
        publisher: Any = None,
        session: Any = None,
    ) -> None:
        self.period_s = period_s
        self._period, self._after, self._clock = period_s, blind_after_s, clock
        self._pub, self._session = publisher, session
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._last = clock()
        self._spans: list[tuple[float, float]] = []
        self._thread = threading.Thread(target=self._run, name="hil-up-selfbeat", daemon=True)
        self._thread.start()

    @classmethod
    def over_bus(cls, launcher: Any, endpoint: str, wait_s: float = 5.0) -> SelfBeat:
        """The heartbeat through the bus into ``launcher``'s session, on ``endpoint``.

        It joins as the launcher does (its certificate, `hil.node_specs`'s ``hil_up``
        owns `BEAT_TOPIC`) and announces no node. Heard from its publisher only. When
        the link does not match within ``wait_s``, the thread's wakes are heard.
        """
        from dataclasses import replace

        from hil.bus import ZenohTransport
        from hil.bus.config import tls_endpoints
        from hil.msgs import encode, new

        listen: tuple[str, ...] = ("tcp/127.0.0.1:0",)
        config = launcher.config
        listen = listen if config.secure is None else tls_endpoints(listen)
        own = replace(config, adminspace=False, listen=listen, connect=(endpoint,))
        session = ZenohTransport(own, node="hil_selfbeat", liveliness=False)
        pub = session.publisher(BEAT_TOPIC, BEAT_TYPE)
        cdr = encode(new(BEAT_TYPE, data=""), BEAT_TYPE)
        beat = cls(publisher=(pub, cdr), session=session)

        def heard(sample: Any) -> None:
            if sample.attachment is not None and sample.attachment.gid == pub.gid:
                beat.heard()

        launcher.subscribe(BEAT_TOPIC, BEAT_TYPE, heard)
        if not pub.wait_matched(wait_s):
            beat._pub = None  # no link: the thread's own wakes
        beat.heard()
        return beat

    @property
    def through_bus(self) -> bool:
        """Whether it is heard through the bus (else the thread's own wakes)."""
        return self._pub is not None

    def heard(self) -> None:
        """The heartbeat was heard now: a gap since the last one past its period is blind."""
        now = self._clock()
        with self._lock:
            if now - self._last - self._period > self._after:
                self._spans.append((self._last, now))
            self._last = now

    def _run(self) -> None:
        while not self._stop.wait(self._period):
            pub = self._pub
            if pub is None:
                self.heard()
                continue
            try:
                pub[0].publish(pub[1], time.time_ns())
            except Exception:  # closed under it at the stop: nothing left to say
                return

    def spans(
        self, now: float | None = None, include_open: bool = True
    ) -> list[tuple[float, float]]:
        """The blind spans so far (monotonic ``(from, to)``), and one still open to ``now``.

        The open one: a look of the watch that runs before the heartbeat is heard
        again (after a SIGCONT the threads wake in any order) sees the launcher blind.
        """
        t = self._clock() if now is None else now
        with self._lock:
            spans = list(self._spans)
            late = t - self._last - self._period > self._after
            if include_open and late and not self._stop.is_set():
                spans.append((self._last, t))
        return spans

    def stop(self) -> list[tuple[float, float]]:
        """Stop the heartbeat; the blind spans it found, one open until now closed."""
        now = self._clock()
        self._stop.set()
        self._thread.join(1.0)
        if self._session is not None:
            self._session.close()
        with self._lock:
            if now - self._last - self._period > self._after:
                self._spans.append((self._last, now))
            return list(self._spans)
