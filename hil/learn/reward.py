"""The training reward: the paper's Algorithm 1 by default, pluggable.

A reward is any ``(before, after) -> float`` over two `RewardInputs`, the true
(simulator) state around one decision of the policy. The environment names it in
its config as ``module:function`` (`load_reward`), so a user can supply another.

`paper_reward` is Algorithm 1 as in the published code, per decision:

* turning: when the action turned, +0.1 if the bearing error |θ| shrank, else -0.3;
* horizontal progress: +0.1 when the horizontal distance to the target centre
  shrank, else -0.3;
* vertical progress: +0.1 when the height shrank, else -0.3;
* +0.1 while the target is within 5° of straight ahead;
* +0.2 per decision while on the target;
* +15 on entering the target.

Readings of our own, written down because the paper is silent, each tried:

* The turning term judges the yaw branch when it acts ("+0.1 / -0.3 *for*
  turning"); a yaw left at "none" earns nothing. Judging it every decision punished
  the approach itself: close to the target a sideways offset makes |θ| grow whenever
  the aircraft moves forward, and the policy learnt to hover about a metre off
  (handover offset ~1 m after 500 k steps).
* The two progress terms judge every decision. Judging them only when their
  branches act made hovering free, and hovering over the target (+0.2, +0.1 a
  decision forever) beat landing: after 1 M steps no episode landed.
* Progress is judged literally, even over the target: a version that counted
  being over the footprint as horizontal progress made hovering there cheap (-0.1
  a decision against +0.3 for sinking), and the policy learnt to sink in steps and
  hover in between, stretching the episode for the per-decision rewards (mean
  length 214 → 366 decisions between 590 k and 690 k steps).
* "On the target" is inside the column above the target below the final-stage
  height, not merely over its footprint at any height: paying +0.2 a decision for
  being over the footprint let a policy farm it, sinking and climbing above the
  target for ever (after 800 k steps no episode handed over). With the handover
  ending the network's part, it pays once, with the +15.
* "Entering the target" is entering the column above the target below the
  final-stage height (1.1 m), which is where the published code stops using the
  network and hands over to the final stage. The network's part of the landing ends
  there, so that is where its success is decided; paying the +15 at a touchdown
  inside the target instead (after the final stage had flown) taught a policy to
  hand over about a metre off and leave the rest to the final stage (mean
  deviation 15-18 cm against the baseline's 8).

`steady_reward` is `paper_reward` plus a bonus for a steady handover, and it is not
the paper's: on entering the target it adds ``10 · max(0, 1 - v / 0.5 m/s)``, ``v``
the aircraft's horizontal speed relative to the platform. The network flies ±v
branches, so under the paper's reward it arrives moving (0.39 m/s relative on
average, against the baseline controller's 0.21) and the final stage has that speed
to take out as well as the offset. The shipped policy is trained with it
(docs/learning.md has the comparison). Paying for precision at the handover instead
(the +15 graded by the offset, falling to 0 at 20 or 30 cm) made things worse:
2 of 3 M steps spent hovering near the target, 41-86% of the landings touched down.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from hil.errors import FieldError

__all__ = [
    "NAMED_REWARDS",
    "ON_TARGET_HEIGHT_M",
    "STEADY_BONUS",
    "STEADY_SPEED_MPS",
    "Reward",
    "RewardError",
    "RewardInputs",
    "load_reward",
    "paper_reward",
    "steady_reward",
]

#: Below this height over the footprint the aircraft is "on the target": the
#: final-stage height (`hil.core.controller.ControllerParams.final_height_m`).
ON_TARGET_HEIGHT_M = 1.1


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
        entered_target: The network handed over to the final stage (height below
            1.1 m) in this span while over the target: "entering the target".
        action: The branches (yaw, altitude, forward, side) chosen at the start of
            the span, on the ``after`` side; None when unknown (the turning term is
            then judged too).
        relative_speed_mps: Horizontal speed of the aircraft relative to the
            platform (0 once touched down).
    """

    theta_deg: float
    horizontal_m: float
    height_m: float
    over_target: bool
    touched_down: bool = False
    inside_target: bool = False
    entered_target: bool = False
    action: tuple[int, int, int, int] | None = None
    relative_speed_mps: float = 0.0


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
    act = after.action
    aligned = abs(after.theta_deg) <= 5.0
    if act is None or act[0] != 0:  # the yaw branch acted
        reward += _progress(abs(after.theta_deg) < abs(before.theta_deg))
    reward += _progress(after.horizontal_m < before.horizontal_m)
    reward += _progress(after.height_m < before.height_m)
    if aligned:
        reward += 0.1
    if after.over_target and after.height_m < ON_TARGET_HEIGHT_M:
        reward += 0.2
    if after.entered_target:
        reward += 15.0
    return reward


#: Relative speed at which `steady_reward`'s handover bonus falls to nothing.
STEADY_SPEED_MPS = 0.5
#: `steady_reward`'s bonus for a handover at zero relative speed.
STEADY_BONUS = 10.0


def steady_reward(before: RewardInputs, after: RewardInputs) -> float:
    """`paper_reward` plus a bonus for entering the target slowly (see the module docstring).

    Args:
        before: State at the decision.
        after: State at the next decision (or at touchdown).

    Returns:
        The reward of the decision.
    """
    reward = paper_reward(before, after)
    if after.entered_target:
        reward += STEADY_BONUS * max(0.0, 1.0 - after.relative_speed_mps / STEADY_SPEED_MPS)
    return reward


#: The rewards known by a short name.
NAMED_REWARDS: dict[str, Reward] = {"paper": paper_reward, "steady": steady_reward}


def load_reward(spec: str) -> Reward:
    """Resolve a name (`NAMED_REWARDS`) or ``module:function`` to a reward function.

    Args:
        spec: ``paper``, ``steady`` or an import path such as ``mypkg.rewards:shaped``.

    Returns:
        The function.

    Raises:
        RewardError: The module or function does not exist or is not callable.
    """
    if spec in NAMED_REWARDS:
        return NAMED_REWARDS[spec]
    module_name, sep, attr = spec.partition(":")
    expected = (
        f"{' or '.join(repr(n) for n in NAMED_REWARDS)} or 'module:function' naming a "
        "callable (before, after) -> float"
    )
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
