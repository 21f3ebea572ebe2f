"""The runner's 8 FPS frame slot, for arbitrary arrivals (issue 4, timing rules)."""

from hypothesis import given
from hypothesis import strategies as st

from hil.core.schedule import (
    OfferedFrame,
    SchedulerState,
    decision_period_ns,
    scheduler_offer,
    scheduler_poll,
)

PERIOD = decision_period_ns(8)

# Events: ("frame", seq, arrival) or ("poll", time). Sequence numbers may arrive out of
# order and repeat (a late or duplicated frame); times only go forward.
events = st.lists(
    st.one_of(
        st.tuples(st.just("frame"), st.integers(0, 400), st.integers(0, 40 * PERIOD)),
        st.tuples(st.just("poll"), st.integers(0, 40 * PERIOD)),
    ),
    max_size=300,
)


def run(evts):
    evts = sorted(evts, key=lambda e: e[-1])  # the runner's clock only goes forward
    state = SchedulerState()
    offered = []
    processed = []  # (time, frame, newest offered and unprocessed at that time)
    for event in evts:
        if event[0] == "frame":
            _, seq, arrival = event
            frame = OfferedFrame(seq, seq * 33_333_333, arrival)
            state = scheduler_offer(state, frame)
            offered.append(frame)
            assert state.pending is None or isinstance(state.pending, OfferedFrame)
        else:
            now = event[1]
            last = processed[-1][1].seq if processed else -1
            candidates = [f.seq for f in offered if f.seq > last]
            state, frame = scheduler_poll(state, now, PERIOD)
            if frame is not None:
                processed.append((now, frame, max(candidates)))
    return state, offered, processed


@given(events)
def test_at_most_one_frame_is_processed_per_period(evts):
    _, _, processed = run(evts)
    windows = [t // PERIOD for t, _, _ in processed]
    assert len(windows) == len(set(windows))


@given(events)
def test_the_processed_frame_is_always_the_newest_available(evts):
    _, _, processed = run(evts)
    for _, frame, newest in processed:
        assert frame.seq == newest


@given(events)
def test_frames_are_never_processed_out_of_order(evts):
    _, _, processed = run(evts)
    seqs = [f.seq for _, f, _ in processed]
    assert seqs == sorted(set(seqs))


@given(events)
def test_memory_is_one_frame_and_every_offered_frame_is_accounted_for(evts):
    state, offered, processed = run(evts)
    waiting = 0 if state.pending is None else 1
    assert len(processed) + state.superseded + state.late + waiting == len(offered)


def test_a_late_frame_is_counted_and_not_processed():
    state = scheduler_offer(SchedulerState(), OfferedFrame(10, 0, 0))
    state, frame = scheduler_poll(state, 0, PERIOD)
    assert frame is not None
    assert frame.seq == 10
    state = scheduler_offer(state, OfferedFrame(9, 0, 1))
    assert state.late == 1
    state, frame = scheduler_poll(state, PERIOD, PERIOD)
    assert frame is None
