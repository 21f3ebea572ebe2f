"""The paper's reward (Algorithm 1) and the reward plug-in point."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.learn.reward import (
    STEADY_BONUS,
    STEADY_SPEED_MPS,
    RewardError,
    RewardInputs,
    load_reward,
    paper_reward,
    steady_reward,
)

angles = st.floats(-180.0, 180.0, allow_nan=False)
dist = st.floats(0.0, 50.0, allow_nan=False)


def state(
    theta: float = 30.0, horizontal: float = 3.0, height: float = 5.0, **kw: bool
) -> RewardInputs:
    return RewardInputs(theta, horizontal, height, kw.pop("over", False), **kw)


def test_all_progress_scores_three_tenths() -> None:
    assert paper_reward(state(), state(20.0, 2.0, 4.0)) == pytest.approx(0.3)


def test_no_progress_scores_minus_nine_tenths() -> None:
    assert paper_reward(state(), state(40.0, 4.0, 6.0)) == pytest.approx(-0.9)


def test_alignment_over_target_and_touchdown_bonuses() -> None:
    before = state(3.0, 0.2, 1.2, over=True)
    after = state(2.0, 0.1, 0.9, over=True, entered_target=True)
    # progress 3 x 0.1, within 5 deg 0.1, over target 0.2, entering the target 15.
    assert paper_reward(before, after) == pytest.approx(0.3 + 0.1 + 0.2 + 15.0)


def test_handover_off_the_target_gets_no_bonus() -> None:
    after = state(2.0, 0.8, 0.9, touched_down=True, inside_target=True)
    assert paper_reward(state(3.0, 0.9, 1.0), after) < 1.0


@given(angles, dist, dist, angles, dist, dist, st.booleans(), st.booleans())
def test_reward_is_bounded_and_per_term(
    t0: float, h0: float, z0: float, t1: float, h1: float, z1: float, over: bool, inside: bool
) -> None:
    before = RewardInputs(t0, h0, z0, False)
    after = RewardInputs(t1, h1, z1, over, entered_target=inside)
    r = paper_reward(before, after)
    assert -0.9 - 1e-9 <= r <= 0.3 + 0.1 + 0.2 + 15.0 + 1e-9
    # Shrinking every distance never scores less than growing them.
    worse = RewardInputs(abs(t0) + 10.0, h0 + 1.0, z0 + 1.0, False)
    assert paper_reward(before, worse) <= paper_reward(before, RewardInputs(0.0, 0.0, 0.0, True))


def test_load_reward_by_name_and_import_path() -> None:
    assert load_reward("paper") is paper_reward
    assert load_reward("hil.learn.reward:paper_reward") is paper_reward


@pytest.mark.parametrize(
    "spec", ["nope", "no.such.module:f", "hil.learn.reward:missing", ":x", "hil:"]
)
def test_bad_reward_spec_is_one_line(spec: str) -> None:
    with pytest.raises(RewardError) as info:
        load_reward(spec)
    assert "\n" not in str(info.value)
    assert spec in str(info.value)


def test_turning_is_judged_only_when_the_yaw_branch_acts() -> None:
    before = state(30.0, 3.0, 5.0)
    # No turn: the bearing growing costs nothing; the two progress terms still count.
    still = RewardInputs(40.0, 2.0, 4.0, False, action=(0, 2, 1, 0))
    assert paper_reward(before, still) == pytest.approx(0.2)
    # A turn that made the bearing worse: -0.3 for it.
    turned = RewardInputs(40.0, 2.0, 4.0, False, action=(1, 2, 1, 0))
    assert paper_reward(before, turned) == pytest.approx(-0.1)
    # Hovering is never free: no vertical progress costs -0.3.
    hover = RewardInputs(30.0, 3.0, 5.0, False, action=(0, 0, 0, 0))
    assert paper_reward(before, hover) == pytest.approx(-0.6)


def test_over_the_footprint_high_up_is_not_on_the_target() -> None:
    before = state(3.0, 0.2, 3.1, over=True)
    high = state(2.0, 0.1, 3.0, over=True)
    low = state(2.0, 0.1, 1.0, over=True)
    assert paper_reward(before, low) - paper_reward(before, high) == pytest.approx(0.2)


@given(
    speed=st.floats(0.0, 3.0),
    faster=st.floats(0.0, 3.0),
    entered=st.booleans(),
    horizontal=st.floats(0.0, 0.4),
)
def test_the_steady_reward_pays_more_the_slower_the_target_is_entered(
    speed, faster, entered, horizontal
):
    before = RewardInputs(0.0, 0.5, 1.2, True)
    after = RewardInputs(0.0, horizontal, 1.0, True, entered_target=entered)
    slow = replace(after, relative_speed_mps=min(speed, faster))
    fast = replace(after, relative_speed_mps=max(speed, faster))
    bonus = steady_reward(before, slow) - paper_reward(before, slow)
    assert steady_reward(before, slow) >= steady_reward(before, fast)
    if not entered:
        assert bonus == 0.0
    else:
        assert bonus == pytest.approx(
            STEADY_BONUS * max(0.0, 1.0 - min(speed, faster) / STEADY_SPEED_MPS)
        )
    assert load_reward("steady") is steady_reward
