"""Wrappers around a policy that change what it answers, for tests and experiments.

`DisabledBranches` forces some of the four branches to 0 ("none"): a deliberately
degraded candidate that `hil regress` must catch (for example the baseline with its
yaw branch disabled, ``baseline:no-yaw``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from hil.core.command import Action
from hil.errors import FieldError
from hil.policy.branch_words import DEFAULT_ORDER
from hil.policy.protocol import Policy, PolicyWrapper

__all__ = ["BRANCHES", "BranchError", "DisabledBranches", "check_branches"]

#: The four branches of an `Action`, in its field order.
BRANCHES: tuple[str, ...] = DEFAULT_ORDER


class BranchError(FieldError):
    """A branch name that is not one of `BRANCHES`."""

    prefix = "bad branch"


def check_branches(branches: Iterable[str]) -> tuple[str, ...]:
    """Validate branch names and return them, in `BRANCHES` order, without repeats.

    Args:
        branches: Names among `BRANCHES`.

    Returns:
        The names, sorted in `BRANCHES` order.

    Raises:
        BranchError: A name is not a branch.
    """
    wanted = set()
    for name in branches:
        if name not in BRANCHES:
            raise BranchError("branch", name, "one of " + ", ".join(BRANCHES))
        wanted.add(name)
    return tuple(b for b in BRANCHES if b in wanted)


@dataclass(frozen=True, slots=True)
class DisabledBranches(PolicyWrapper):
    """A policy whose chosen branches always answer 0 (no command on that axis).

    Attributes:
        policy: The wrapped policy.
        branches: Names among `BRANCHES` forced to 0.
    """

    policy: Policy
    branches: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "branches", check_branches(self.branches))

    @property
    def name(self) -> str:
        """The wrapped name with ``:no-<branch>`` for each disabled branch."""
        if not self.branches:
            return self.policy.name
        return f"{self.policy.name}:" + ",".join(f"no-{b}" for b in self.branches)

    def act(self, observation: Sequence[float]) -> Action:
        """Ask the wrapped policy, then zero the disabled branches."""
        action = self.policy.act(observation)
        return dataclasses.replace(action, **dict.fromkeys(self.branches, 0))
