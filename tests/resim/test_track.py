"""The track smoother on made-up ground points (pure, fast)."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from hil.resim.track import TrackParams, reconstruct

SECOND = 1_000_000_000


@given(
    st.floats(-50, 50),
    st.floats(-50, 50),
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.integers(10, 60),
    st.sets(st.integers(1, 58), max_size=8),
)
def test_a_straight_line_is_recovered_at_every_frame_seen_or_not(x0, y0, vx, vy, n, unseen):
    stamps = [k * SECOND // 8 for k in range(n)]
    points = {
        t: (x0 + vx * t / SECOND, y0 + vy * t / SECOND)
        for k, t in enumerate(stamps)
        if k not in unseen or k == n - 1
    }
    stds = dict.fromkeys(points, 0.02)
    track = reconstruct(stamps, points, stds, TrackParams())
    assert track.t_ns == tuple(stamps)
    assert track.outliers == 0
    for t, x, y in zip(track.t_ns, track.x, track.y, strict=True):
        assert math.dist((x, y), (x0 + vx * t / SECOND, y0 + vy * t / SECOND)) < 1e-3
    assert math.dist((track.vx[n // 2], track.vy[n // 2]), (vx, vy)) < 1e-2
    # Outside the span the track goes straight on at the end velocity.
    x, y, _, _ = track.at(stamps[-1] + 2 * SECOND)
    end = (track.x[-1] + 2 * track.vx[-1], track.y[-1] + 2 * track.vy[-1])
    assert math.dist((x, y), end) < 1e-9


def test_fewer_than_two_points_give_an_empty_track() -> None:
    track = reconstruct([0, SECOND], {0: (1.0, 2.0)}, {0: 0.02}, TrackParams())
    assert track.t_ns == ()
    assert track.points == 1
