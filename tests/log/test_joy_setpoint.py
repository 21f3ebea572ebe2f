"""Which frame a received setpoint answers, from when it was sent (`hil.log.joy_setpoint`)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from hil.log.joy_setpoint import answered_frames, setpoint_stamp

MS = 1_000_000


@st.composite
def flights(draw):
    """Frames (sorted capture stamps), the runner's decisions on some, their send times.

    Each decision is sent after its frame's capture and before the next frame's (the
    runner decides on the newest frame it has).
    """
    gaps = draw(st.lists(st.integers(1, 200), min_size=1, max_size=40))
    frames = [sum(gaps[: i + 1]) * MS for i in range(len(gaps))]
    chosen = sorted(draw(st.sets(st.sampled_from(range(len(frames))), min_size=1)))
    sent = []
    for i in chosen:
        room = frames[i + 1] - frames[i] if i + 1 < len(frames) else 500 * MS
        sent.append(frames[i] + draw(st.integers(0, room - 1)))
    return frames, [frames[i] for i in chosen], sent


@given(flights())
def test_a_log_of_every_frame_names_each_decisions_frame(flight):
    frames, decided, sent = flight
    assert answered_frames(sent, frames) == decided


@given(flights(), st.data())
def test_a_decided_frame_missing_from_the_log_is_named_by_nothing(flight, data):
    # hil's recording logs only the frames it processed; the log dropped some.
    _, decided, sent = flight
    dropped = data.draw(st.sets(st.sampled_from(decided)))
    logged = [f for f in decided if f not in dropped]
    answered = answered_frames(sent, logged)
    assert answered == [None if f in dropped else f for f in decided]


@given(
    st.lists(st.integers(0, 10**10), max_size=30).map(sorted),
    st.lists(st.integers(0, 10**10), max_size=30).map(lambda x: sorted(set(x))),
)
def test_a_frame_is_captured_before_its_setpoint_and_answered_once(sent, frames):
    answered = answered_frames(sent, frames)
    assert len(answered) == len(sent)
    named = [(s, f) for s, f in zip(sent, answered, strict=True) if f is not None]
    assert all(f <= s for s, f in named)
    assert len({f for _, f in named}) == len(named)


def test_a_stamp_is_taken_as_it_is_and_a_zero_one_from_the_log_time():
    assert setpoint_stamp(1_007 * MS, 5_000 * MS, 30 * MS) == 1_007 * MS
    assert setpoint_stamp(0, 5_000 * MS, 30 * MS) == 4_970 * MS
