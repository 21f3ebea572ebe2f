from hypothesis import given
from hypothesis import strategies as st

from hil.core.schedule import decision_period_ns, frame_stamp_ns, newest_frame_index


@given(t=st.integers(0, 10**13), fps=st.sampled_from([8, 15, 25, 30, 60]))
def test_newest_frame_is_captured_at_or_before_now_and_the_next_one_after(t, fps):
    n = newest_frame_index(t, fps)
    assert frame_stamp_ns(n, fps) <= t < frame_stamp_ns(n + 1, fps)


def test_eight_fps_is_exactly_125_ms():
    assert decision_period_ns(8) == 125_000_000


@given(k=st.integers(0, 10**6))
def test_each_8_fps_decision_sees_a_newer_30_fps_frame_than_the_last(k):
    p = decision_period_ns(8)
    a = newest_frame_index(k * p, 30)
    b = newest_frame_index((k + 1) * p, 30)
    assert b - a in (3, 4)
