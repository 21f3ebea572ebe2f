"""The pipeline-latency timing rule (hil.core.latency): properties over any latencies."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from hil.core.latency import NO_LATENCY, Decision, FrameTiming, next_decision
from hil.core.schedule import CAMERA_FPS, decision_period_ns, frame_stamp_ns, newest_frame_index

MS = 1_000_000
HORIZON = 4_000 * MS


def _decisions(timing, fps: int, horizon: int = HORIZON) -> list[Decision]:
    out: list[Decision] = []
    d = None
    while (d := next_decision(d, timing, CAMERA_FPS, decision_period_ns(fps), horizon)) is not None:
        out.append(d)
    return out


def test_no_latency_is_the_plain_schedule() -> None:
    period = decision_period_ns(8)
    got = _decisions(lambda n: NO_LATENCY, 8)
    assert [d.start_ns for d in got] == [k * period for k in range(len(got))]
    assert len(got) == HORIZON // period + 1
    for k, d in enumerate(got):
        assert d.seq == newest_frame_index(k * period, CAMERA_FPS)
        assert d.act_ns == d.decided_ns == d.start_ns


timings = st.builds(
    FrameTiming,
    dropped=st.booleans(),
    camera_ns=st.integers(0, 400 * MS),
    process_ns=st.integers(0, 400 * MS),
    command_ns=st.integers(0, 400 * MS),
)


@settings(max_examples=60, deadline=None)
@given(
    table=st.lists(timings, min_size=1, max_size=40),
    fps=st.integers(1, 30),
)
def test_commands_never_act_early_act_in_order_and_take_the_newest_frame(
    table: list[FrameTiming], fps: int
) -> None:
    # Per-frame latencies cycled over the frame numbers; frame 0 of each cycle
    # arrives, so that not every frame is dropped.
    def timing(n: int) -> FrameTiming:
        t = table[n % len(table)]
        if n % len(table) == 0:
            return FrameTiming(False, t.camera_ns, t.process_ns, t.command_ns)
        return t

    got = _decisions(timing, fps, 1_500 * MS)
    period = decision_period_ns(fps)
    assert got
    for prev, d in zip([None, *got], got, strict=False):
        t = timing(d.seq)
        assert not t.dropped
        assert d.capture_ns == frame_stamp_ns(d.seq, CAMERA_FPS)
        assert d.arrival_ns == d.capture_ns + t.camera_ns <= d.start_ns
        # No command acts before capture + its total latency.
        assert d.act_ns >= d.capture_ns + t.camera_ns + t.process_ns + t.command_ns
        assert d.decided_ns == d.start_ns + t.process_ns
        if prev is not None:
            assert d.seq > prev.seq  # never an older frame
            assert d.start_ns >= prev.decided_ns  # one frame at a time
            assert d.start_ns // period > prev.start_ns // period  # one per window
            assert d.act_ns >= prev.act_ns  # commands act in order
        # The newest-frame rule: no newer frame had arrived by the start.
        last = -1 if prev is None else prev.seq
        for m in range(d.seq + 1, newest_frame_index(d.start_ns, CAMERA_FPS) + 1):
            tm = timing(m)
            assert tm.dropped or frame_stamp_ns(m, CAMERA_FPS) + tm.camera_ns > d.start_ns
        # And the pipeline did not sit idle while a newer frame waited.
        ready = max(
            0 if prev is None else max(prev.decided_ns, (prev.start_ns // period + 1) * period),
            min(
                frame_stamp_ns(m, CAMERA_FPS) + timing(m).camera_ns
                for m in range(last + 1, d.seq + 1)
                if not timing(m).dropped
            ),
        )
        assert d.start_ns == ready


def test_a_busy_pipeline_takes_the_frame_that_arrived_meanwhile() -> None:
    got = _decisions(lambda n: FrameTiming(process_ns=300 * MS), 8, 1_000 * MS)
    # Busy 0-300 ms: free at 300 ms, in a later window than 0, it starts at once
    # (scheduler_poll's rule) on the newest frame then: those of 33-266 ms were
    # replaced in the slot, unseen.
    assert [d.start_ns for d in got[:4]] == [0, 300 * MS, 600 * MS, 900 * MS]
    assert got[1].seq == newest_frame_index(300 * MS, CAMERA_FPS) == 9
    assert all(d.act_ns - d.capture_ns >= 300 * MS for d in got)


def test_a_dropped_frame_is_never_taken_and_the_horizon_ends_the_run() -> None:
    got = _decisions(lambda n: FrameTiming(dropped=n % 2 == 1), 8, 1_000 * MS)
    assert all(d.seq % 2 == 0 for d in got)
    never = FrameTiming(dropped=True)
    assert next_decision(None, lambda n: never, CAMERA_FPS, 125 * MS, 10 * MS) is None
