import math

from hypothesis import given
from hypothesis import strategies as st

from hil.core.command import Action
from hil.core.geometry import TargetEstimate
from hil.core.observation import denormalize, observation
from hil.policy.baseline import BaselinePolicy
from hil.policy.protocol import Policy

POLICY = BaselinePolicy()


def obs(theta_deg, d2, h):
    return observation(
        TargetEstimate(theta_deg, 0.0, 0.0, d2 * math.cos(math.radians(theta_deg)), d2, h)
    )


def test_baseline_satisfies_the_policy_protocol():
    assert isinstance(POLICY, Policy)
    assert POLICY.name == "baseline"


def test_target_ahead_gives_forward_and_behind_gives_back():
    assert POLICY.act(obs(0.0, 3.0, 5.0)).forward == 1
    assert POLICY.act(obs(0.0, -1.0, 5.0)).forward == 2


def test_target_right_gives_side_right_and_left_gives_side_left():
    # Branch value 1 is right on the side and yaw branches (the published network's).
    assert POLICY.act(obs(10.0, 1.0, 2.0)).side == 1
    assert POLICY.act(obs(-10.0, 1.0, 2.0)).side == 2


def test_target_below_gives_descend_and_nothing_else():
    assert POLICY.act(obs(0.0, 0.0, 4.0)) == Action(altitude=2)


def test_far_off_to_the_side_turns_towards_the_target():
    assert POLICY.act(obs(40.0, 8.0, 6.0)).yaw == 1
    assert POLICY.act(obs(-40.0, 8.0, 6.0)).yaw == 2


@given(theta=st.floats(-89, 89), d2=st.floats(-2.5, 27.5), h=st.floats(0.3, 50))
def test_baseline_never_climbs_and_always_returns_valid_branches(theta, d2, h):
    action = POLICY.act(obs(theta, d2, h))
    assert action.altitude in (0, 2)
    assert all(b in (0, 1, 2) for b in action.as_tuple())


@given(theta=st.floats(-179, 179), d2=st.floats(-2.5, 27.5), h=st.floats(0, 50))
def test_observation_normalisation_inverts(theta, d2, h):
    o = observation(TargetEstimate(theta, 0.0, 0.0, 0.0, d2, h))
    back = denormalize(o)
    assert math.isclose(back[0], theta, abs_tol=1e-9)
    assert math.isclose(back[1], d2, abs_tol=1e-9)
    assert math.isclose(back[2], h, abs_tol=1e-9)
