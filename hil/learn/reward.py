"""The training reward: the paper's Algorithm 1 by default, pluggable.

A reward is any ``(before, after) -> float`` over two `RewardInputs`, the true
(simulator) state around one decision of the policy. The environment names it in
its config as ``module:function`` (`load_reward`), so a user can supply another.

`paper_reward` is Algorithm 1 as in the published code, per decision:

* turning: +0.1 when the bearing error |θ| shrank, else -0.3;
* horizontal progress: +0.1 when the horizontal distance to the target centre
  shrank, else -0.3;
* vertical progress: +0.1 when the height shrank, else -0.3;
* +0.1 while the target is within 5° of straight ahead;
* +0.2 per decision while over the target (its 60 × 60 cm footprint);
* +15 on entering the target: touching down inside it.

Two readings of our own, written down because the paper is silent: a term already
at its goal counts as progress (|θ| within 5° for turning, over the target for the
horizontal term), so that holding a good state is not punished as "no progress";
and "entering the target" is the touchdown inside it, the only contact the
simulator has (the network hands over to the final stage below 1.1 m, so the +15
rewards delivering the aircraft where the final stage can finish).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from hil.errors import FieldError

__all__ = ["Reward", "RewardError", "RewardInputs", "load_reward", "paper_reward"]


@dataclass(frozen=True, slots=True)
class RewardInputs:
    """What a reward may look at, from the simulator's true state.

    Attributes:
        theta_deg: Bearing of the target centre from the aircraft's heading, degrees
            (positive right; 0 when directly below).
        horizontal_m: Horizontal distance from the aircraft to the target centre.
        height_m: Height above the platform.
        over_target: The aircraft is above the target's 60 × 60 cm footprint.
        touched_down: The aircraft has touched down (terminal).
        inside_target: Touched down inside the target.
    """

    theta_deg: float
    horizontal_m: float
    height_m: float
    over_target: bool
    touched_down: bool = False
    inside_target: bool = False


#: A reward function: ``(before, after) -> reward`` for one decision.
Reward = Callable[[RewardInputs, RewardInputs], float]


class RewardError(FieldError):
    """A reward spec that does not name a callable ``module:function``."""

    prefix = "bad reward"


def _progress(shrank: bool) -> float:
    return 0.1 if shrank else -0.3


def paper_reward(before: RewardInputs, after: RewardInputs) -> float:
    """Algorithm 1 (see the module docstring).

    Args:
        before: State at the decision.
        after: State at the next decision (or at touchdown).

    Returns:
        The reward of the decision.
    """
    reward = 0.0
    aligned = abs(after.theta_deg) <= 5.0
    reward += _progress(abs(after.theta_deg) < abs(before.theta_deg) or aligned)
    reward += _progress(after.horizontal_m < before.horizontal_m or after.over_target)
    reward += _progress(after.height_m < before.height_m)
    if aligned:
        reward += 0.1
    if after.over_target:
        reward += 0.2
    if after.touched_down and after.inside_target:
        reward += 15.0
    return reward


def load_reward(spec: str) -> Reward:
    """Resolve ``module:function`` (or ``paper``) to a reward function.

    Args:
        spec: ``paper`` or an import path such as ``mypkg.rewards:shaped``.

    Returns:
        The function.

    Raises:
        RewardError: The module or function does not exist or is not callable.
    """
    if spec == "paper":
        return paper_reward
    module_name, sep, attr = spec.partition(":")
    expected = "'paper' or 'module:function' naming a callable (before, after) -> float"
    if not sep or not module_name or not attr:
        raise RewardError("reward", spec, expected)
    try:
        module = importlib.import_module(module_name)
    except ImportError:
        raise RewardError("reward", spec, expected) from None
    func = getattr(module, attr, None)
    if not callable(func):
        raise RewardError("reward", spec, expected)
    return func  # type: ignore[no-any-return]
