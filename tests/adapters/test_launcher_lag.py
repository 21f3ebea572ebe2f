"""The launcher's own hearing (`hil.up.hearing`): its lag is not the nodes' stall.

The overlap rule is checked against a brute-force reference (hypothesis); the watch
on a real starvation of this process: the GIL held by a busy loop with a long switch
interval, so the launcher's heartbeat thread cannot run, exactly as a heartbeat
callback could not. The live run with ``hil up`` itself SIGSTOPped is in
tests/adapters/test_supervision.py.
"""

from __future__ import annotations

import sys
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.up.faults import verdict_reasons
from hil.up.hearing import SelfBeat, lag_line, watched_silence
from hil.up.supervisor import StallWatch

_T = st.integers(min_value=0, max_value=60)  # tenths of a second: exact on the grid
_SPAN = st.tuples(_T, _T).map(lambda p: (min(p), max(p)))


def _reference(start: int, end: int, blind: list[tuple[int, int]]) -> float:
    """The longest run of grid cells of [start, end] that no blind span covers."""
    longest = run = 0
    for cell in range(start, end):
        covered = any(b0 <= cell and cell + 1 <= b1 for b0, b1 in blind)
        run = 0 if covered else run + 1
        longest = max(longest, run)
    return float(longest)


@given(_SPAN, st.lists(_SPAN, max_size=6))
def test_the_heard_silence_is_the_longest_piece_outside_every_blind_span(silence, blind):
    start, end = silence
    assert watched_silence(start, end, blind) == _reference(start, end, blind)


@given(_SPAN, st.lists(_SPAN, max_size=6), _SPAN)
def test_a_further_blind_span_never_lengthens_a_heard_silence(silence, blind, extra):
    start, end = silence
    before = watched_silence(start, end, blind)
    assert watched_silence(start, end, [*blind, extra]) <= before <= end - start
    assert watched_silence(start, end, list(reversed(blind))) == before


def _hog_gil(seconds: float) -> None:
    """Hold the GIL for ``seconds``: no other thread of this process runs meanwhile."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(10.0)
    try:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            pass
    finally:
        sys.setswitchinterval(old)


def _beat_for(watch: StallWatch, seconds: float) -> None:
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        watch.beat("dji_bridge")
        time.sleep(1 / 30)


def test_a_silence_while_the_launcher_itself_was_starved_is_its_lag_not_a_stall():
    watch = StallWatch({"dji_bridge": 0.5}, hearing=SelfBeat())
    _beat_for(watch, 0.3)
    _hog_gil(1.0)  # the launcher starved: neither its heartbeat nor any callback runs
    assert watch.check() == []  # looked at before its heartbeat thread woke again
    _beat_for(watch, 0.3)
    assert watch.finish() == []
    (excused,) = watch.excused
    assert excused.node == "dji_bridge"
    assert excused.length_s >= 0.95
    lag = watch.lag()
    (span,) = [s for s in lag["blind"] if s["unwatched"]]
    assert 0.95 <= span["length_s"] <= 2.0, lag  # measured, not tuned: the hog's 1.0 s
    assert lag["limit_s"] == 0.5
    assert "excused as its lag: dji_bridge" in lag_line(lag)


def test_a_silence_the_launcher_heard_is_still_a_stall():
    watch = StallWatch({"dji_bridge": 0.5}, hearing=SelfBeat())
    _beat_for(watch, 0.3)
    time.sleep(1.0)  # the node silent, the launcher awake (the GIL free)
    _beat_for(watch, 0.3)
    (stall,) = watch.finish()
    assert stall.node == "dji_bridge"
    assert stall.length_s == pytest.approx(1.0, abs=0.3)
    assert watch.excused == []
    assert not any(s["unwatched"] for s in watch.lag()["blind"])


class _Landed:
    inside_target, frames_processed = True, 10


def test_an_unwatched_span_fails_the_run_naming_the_launcher_not_a_node():
    lag = {
        "blind": [{"at_s": 3.1, "length_s": 1.52, "late_s": 1.47, "unwatched": True}],
        "limit_s": 0.5,
        "longest_late_s": 1.47,
        "excused": [{"node": "dji_bridge", "topic": "/uav/state", "at_s": 3.08}],
    }
    reasons = verdict_reasons(_Landed(), {"stalls": [], "launcher_lag": lag})
    assert reasons == [
        "hil up could not watch from t=3.10 s to t=4.62 s: its own heartbeat was late by "
        "1.47 s (the launcher fell behind; longer than the shortest stall limit, 0.50 s, "
        "so whether a node stalled then is unknown)"
    ]
    short = {**lag, "blind": [{**lag["blind"][0], "length_s": 0.3, "unwatched": False}]}
    assert verdict_reasons(_Landed(), {"stalls": [], "launcher_lag": short}) == []


def test_the_heartbeat_through_the_bus_is_heard_and_its_gaps_are_blind_spans():
    from hil.bus import SessionError, ZenohConfig, ZenohTransport, free_loopback_port

    port = free_loopback_port()
    try:
        launcher = ZenohTransport(ZenohConfig.loopback(port), node="hil_up")
    except SessionError as exc:
        pytest.skip(f"Zenoh cannot open a loopback session: {exc}")
    try:
        beat = SelfBeat.over_bus(launcher, f"tcp/127.0.0.1:{port}")
        assert beat.through_bus  # heard through the link, not the thread's wakes
        time.sleep(0.5)
        assert beat.spans() == []  # heard on time
        _hog_gil(1.0)  # the launcher's callbacks cannot run: its hearing has a gap
        time.sleep(0.3)
        (span,) = [s for s in beat.stop() if s[1] - s[0] > 0.5]
        assert 0.95 <= span[1] - span[0] <= 2.0, span
    finally:
        launcher.close()


def test_an_empty_blind_span_splits_no_silence():
    # Found by the property test above: a span of no length is no gap in the hearing.
    assert watched_silence(0.0, 10.0, [(5.0, 5.0)]) == 10.0
    assert watched_silence(0.0, 10.0, [(2.0, 3.0), (6.0, 8.0)]) == 3.0
