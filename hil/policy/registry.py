"""Policies by name: the ``--policy`` of the commands and the ``policy`` of suites.

A spec is ``NAME`` or ``NAME:MODIFIER[,MODIFIER...]``. ``NAME`` is a registered
policy (``baseline`` for now; `register_policy` adds more). The modifiers
``no-yaw``, ``no-altitude``, ``no-forward`` and ``no-side`` wrap it in
`DisabledBranches`, e.g. ``baseline:no-yaw``, the deliberately degraded candidate.

Specs are strings so that worker processes can rebuild the policy themselves (a
policy may hold state that does not pickle, such as an inference session).
"""

from __future__ import annotations

from collections.abc import Callable

from hil.errors import FieldError
from hil.policy.baseline import BaselinePolicy
from hil.policy.protocol import Policy
from hil.policy.wrappers import BRANCHES, DisabledBranches

__all__ = ["PolicySpecError", "load_policy", "policy_names", "register_policy"]

_FACTORIES: dict[str, Callable[[], Policy]] = {"baseline": BaselinePolicy}


class PolicySpecError(FieldError):
    """A policy spec that names no registered policy or an unknown modifier."""

    prefix = "bad policy"


def register_policy(name: str, factory: Callable[[], Policy]) -> None:
    """Make ``name`` loadable by `load_policy`.

    Args:
        name: The policy's name (no ``:``).
        factory: Builds a fresh policy.

    Raises:
        PolicySpecError: The name is empty, holds a ``:`` or ``,``, or is taken.
    """
    if not name or ":" in name or "," in name:
        raise PolicySpecError("name", name, "a non-empty name without ':' or ','")
    if name in _FACTORIES:
        raise PolicySpecError("name", name, "a name not registered yet")
    _FACTORIES[name] = factory


def policy_names() -> list[str]:
    """Return the registered policy names, sorted."""
    return sorted(_FACTORIES)


def load_policy(spec: str) -> Policy:
    """Build the policy a spec names.

    Args:
        spec: ``NAME`` or ``NAME:no-BRANCH[,no-BRANCH...]``.

    Returns:
        A fresh policy.

    Raises:
        PolicySpecError: Unknown name or modifier.
    """
    name, _, modifiers = spec.partition(":")
    factory = _FACTORIES.get(name)
    if factory is None:
        expected = "one of " + ", ".join(policy_names()) + " (optionally :no-<branch>,...)"
        raise PolicySpecError("policy", spec, expected)
    disabled: list[str] = []
    if modifiers:
        for modifier in modifiers.split(","):
            branch = modifier.removeprefix("no-")
            if not modifier.startswith("no-") or branch not in BRANCHES:
                expected = "modifiers among " + ", ".join(f"no-{b}" for b in BRANCHES)
                raise PolicySpecError("policy", spec, expected)
            disabled.append(branch)
    policy = factory()
    return DisabledBranches(policy, tuple(disabled)) if disabled else policy
