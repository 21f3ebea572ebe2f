"""Policies by spec: the baseline and its deliberately degraded variants."""

import pytest

from hil.core.command import Action
from hil.policy.baseline import BaselinePolicy
from hil.policy.registry import PolicySpecError, load_policy, policy_names, register_policy
from hil.policy.wrappers import BranchError, DisabledBranches


def test_baseline_is_registered_and_loads_by_name():
    assert "baseline" in policy_names()
    assert isinstance(load_policy("baseline"), BaselinePolicy)


def test_no_yaw_zeroes_the_yaw_branch_and_keeps_the_others():
    # Far off to the side: the baseline would turn.
    theta_deg, d2_m, h_m = 40.0, 6.0, 5.0
    observation = (theta_deg / 180.0, (d2_m + 2.5) / 30.0, h_m / 7.0)
    full = BaselinePolicy().act(observation)
    assert full.yaw != 0
    policy = load_policy("baseline:no-yaw")
    assert policy.name == "baseline:no-yaw"
    action = policy.act(observation)
    assert action == Action(0, full.altitude, full.forward, full.side)


def test_several_branches_can_be_disabled_at_once():
    policy = load_policy("baseline:no-side,no-forward")
    assert isinstance(policy, DisabledBranches)
    assert policy.branches == ("forward", "side")
    assert policy.name == "baseline:no-forward,no-side"


@pytest.mark.parametrize("spec", ["ppx", "baseline:no-roll", "baseline:fast", "", ":no-yaw"])
def test_an_unknown_spec_names_itself_and_what_is_expected(spec):
    with pytest.raises(PolicySpecError) as info:
        load_policy(spec)
    assert repr(spec) in str(info.value)
    assert "baseline" in str(info.value)


def test_a_bad_branch_name_is_refused():
    with pytest.raises(BranchError):
        DisabledBranches(BaselinePolicy(), ("roll",))


def test_register_policy_refuses_a_taken_name_or_a_colon():
    with pytest.raises(PolicySpecError):
        register_policy("baseline", BaselinePolicy)
    with pytest.raises(PolicySpecError):
        register_policy("a:b", BaselinePolicy)
