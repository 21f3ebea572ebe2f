"""The policy interface: an observation in, the four discrete branches out."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from hil.core.command import Action

__all__ = ["Policy", "PolicyWrapper"]


@runtime_checkable
class Policy(Protocol):
    """Anything that maps the paper's observation to an `Action`.

    A policy must be deterministic: the same observation gives the same action
    (no hidden randomness, no wall clock), so that runs are reproducible.
    """

    @property
    def name(self) -> str:
        """Short name reported in summaries and recorded in logs."""
        ...

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation ``[θ/180, (d2+2.5)/30, h/7]``."""
        ...


class PolicyWrapper:
    """Base of a policy that wraps another (``self.policy``): same name, same input.

    Subclasses set ``policy`` and define `act`; they may override `name`.
    """

    __slots__ = ()
    policy: Policy

    @property
    def name(self) -> str:
        """The wrapped policy's name."""
        return self.policy.name

    @property
    def observation_kind(self) -> str:
        """What the wrapped policy reads (``paper`` unless it says otherwise)."""
        return str(getattr(self.policy, "observation_kind", "paper"))

    @property
    def feed_forward(self) -> bool:
        """Whether the wrapped policy's branches are a correction around the platform's velocity."""
        return bool(getattr(self.policy, "feed_forward", False))
