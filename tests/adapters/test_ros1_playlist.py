"""The order in which ``hil replay --ros1`` plays a bag: `hil_adapters.ros1_player.playlist`.

Property tests of its timing rule on generated bags: every message goes out once, in
the bag's order; a wanted frame goes out only once every stamped topic has gone out
up to its capture stamp (or has nothing left that late), and as soon as that holds;
frames keep their order; unwanted frames never go out.
"""

from __future__ import annotations

from dataclasses import dataclass

from hil_adapters.ros1_player import playlist
from hypothesis import given
from hypothesis import strategies as st

CAMERA = "/dji_sdk/main_camera_images/compressed"


@dataclass(frozen=True)
class Msg:
    """A bag message: its index in the bag and its header stamp (None: no header)."""

    index: int
    ns: int | None


def _stamp(m: Msg) -> int | None:
    return m.ns


_TOPICS = st.sampled_from(["/a", "/b", "/status", CAMERA])


@st.composite
def bags(draw: st.DrawFn) -> tuple[list[tuple[str, Msg]], set[int]]:
    """A bag: messages on four topics, ``/status`` header-less, stamps roughly rising."""
    rows = draw(
        st.lists(st.tuples(_TOPICS, st.integers(0, 40), st.booleans()), min_size=1, max_size=60)
    )
    msgs, t = [], 0
    for i, (topic, step, _) in enumerate(rows):
        t += step
        jitter = draw(st.integers(-15, 15))  # stamps need not follow the bag's order
        msgs.append((topic, Msg(i, None if topic == "/status" else max(0, t + jitter))))
    frames = [m.ns for topic, m in msgs if topic == CAMERA]
    wanted = {
        ns
        for ns, keep in zip(
            frames,
            draw(st.lists(st.booleans(), min_size=len(frames), max_size=len(frames))),
            strict=True,
        )
        if keep and ns is not None
    }
    return msgs, wanted


def _last(msgs: list[tuple[str, Msg]]) -> dict[str, int]:
    last: dict[str, int] = {}
    for topic, m in msgs:
        if topic != CAMERA and m.ns is not None:
            last[topic] = max(last.get(topic, m.ns), m.ns)
    return last


def _reference(
    msgs: list[tuple[str, Msg]], wanted: set[int], last: dict[str, int]
) -> list[tuple[str, int]]:
    """The rule by brute force: each frame after the fewest messages that cover it."""
    played = [(t, m) for t, m in msgs if t != CAMERA]
    frames = [(i, m) for i, (t, m) in enumerate(msgs) if t == CAMERA and m.ns in wanted]

    def covered(n: int, ns: int) -> bool:
        newest: dict[str, int] = {}
        for t, m in played[:n]:
            if m.ns is not None:
                newest[t] = max(newest.get(t, m.ns), m.ns)
        return all(newest.get(t, -1) >= ns or end < ns for t, end in last.items())

    release, floor = [], 0
    for i, f in frames:
        read = sum(1 for t, _ in msgs[:i] if t != CAMERA)  # messages before it in the bag
        n = max(read, floor)
        while n < len(played) and not covered(n, f.ns or 0):
            n += 1
        release.append(n)
        floor = n  # frames keep their order
    out: list[tuple[str, int]] = []
    k = 0
    for n in range(len(played) + 1):
        while k < len(frames) and release[k] == n:
            out.append(("frame", frames[k][1].index))
            k += 1
        if n < len(played):
            out.append(("message", played[n][1].index))
    return out


@given(bags())
def test_each_frame_goes_out_once_the_telemetry_up_to_it_is_out(
    bag: tuple[list[tuple[str, Msg]], set[int]],
) -> None:
    msgs, wanted = bag
    last = _last(msgs)
    steps = [(k, m.index) for k, _, m in playlist(msgs, CAMERA, wanted, last, _stamp)]
    assert steps == _reference(msgs, wanted, last)
    # Every message once, in the bag's order; no frame that was not wanted.
    assert [i for k, i in steps if k == "message"] == [m.index for t, m in msgs if t != CAMERA]
    assert all(msgs[i][1].ns in wanted for k, i in steps if k == "frame")


def test_a_frame_waits_for_the_slowest_stamped_topic() -> None:
    msgs = [
        ("/a", Msg(0, 100)),
        (CAMERA, Msg(1, 100)),
        ("/a", Msg(2, 120)),
        ("/status", Msg(3, None)),
        ("/b", Msg(4, 90)),
        ("/b", Msg(5, 110)),  # /b reaches the frame's stamp here
        ("/a", Msg(6, 140)),
    ]
    steps = [(k, m.index) for k, _, m in playlist(msgs, CAMERA, {100}, _last(msgs), _stamp)]
    assert steps == [
        ("message", 0),
        ("message", 2),
        ("message", 3),
        ("message", 4),
        ("message", 5),
        ("frame", 1),
        ("message", 6),
    ]


def test_a_topic_that_ends_before_the_frame_does_not_hold_it() -> None:
    msgs = [("/b", Msg(0, 50)), ("/a", Msg(1, 100)), (CAMERA, Msg(2, 100)), ("/a", Msg(3, 130))]
    steps = [(k, m.index) for k, _, m in playlist(msgs, CAMERA, {100}, _last(msgs), _stamp)]
    # Covered when it is read (/a is at 100, /b ended at 50): it goes out at once.
    assert steps == [("message", 0), ("message", 1), ("frame", 2), ("message", 3)]
