"""Policies by name: the ``--policy`` of the commands and the ``policy`` of suites.

A spec is ``NAME`` or ``NAME:MODIFIER[,MODIFIER...]``. ``NAME`` is a registered
policy (``baseline``, the shipped ``ppo``; `register_policy` adds more) or the path of
a policy file (``.npz`` float or int8, ``.onnx``; `hil.policy.policyfile`). The modifiers
``no-yaw``, ``no-altitude``, ``no-forward`` and ``no-side`` wrap it in
`DisabledBranches`, e.g. ``baseline:no-yaw``, the deliberately degraded candidate.

Specs are strings so that worker processes can rebuild the policy themselves (a
policy may hold state that does not pickle, such as an inference session).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from hil.errors import FieldError
from hil.policy.baseline import BaselinePolicy
from hil.policy.policyfile import read_policy_file
from hil.policy.protocol import Policy
from hil.policy.wrappers import BRANCHES, DisabledBranches

__all__ = ["PolicySpecError", "load_policy", "policy_names", "register_policy"]

#: Where the shipped policies live (fixtures/policy/ of the source tree).
SHIPPED_DIR = Path(__file__).resolve().parents[2] / "fixtures" / "policy"
#: Shipped policy names → files in `SHIPPED_DIR`: the PPO policy trained with
#: ``hil train`` and compressed with ``hil compress`` (fixtures/policy/README.md).
SHIPPED: dict[str, str] = {"ppo": "ppo-int8.npz", "ppo-float": "ppo.npz"}


def _shipped(name: str) -> Callable[[], Policy]:
    def load() -> Policy:
        path = SHIPPED_DIR / SHIPPED[name]
        if not path.exists():
            raise PolicySpecError(
                "policy", name, f"the shipped file {path} (missing from this tree)"
            )
        return read_policy_file(path)

    return load


_FACTORIES: dict[str, Callable[[], Policy]] = {
    "baseline": BaselinePolicy,
    **{name: _shipped(name) for name in SHIPPED},
}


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


def _is_path(text: str) -> bool:
    """Whether a spec names a file rather than a registered policy."""
    return text.endswith((".npz", ".onnx")) or os.sep in text or os.path.exists(text)


def load_policy(spec: str) -> Policy:
    """Build the policy a spec names.

    Args:
        spec: ``NAME`` or ``NAME:no-BRANCH[,no-BRANCH...]``.

    Returns:
        A fresh policy.

    Raises:
        PolicySpecError: Unknown name or modifier.
        PolicyFileError: The spec names a file that is not a usable policy.
    """
    # The modifiers follow the last ':' (a path may hold a ':' of its own).
    head, sep, tail = spec.rpartition(":")
    name, modifiers = (head, tail) if sep and head else (spec, "")
    factory = _FACTORIES.get(name)
    if factory is None and _is_path(name):
        path = name
        factory = lambda: read_policy_file(path)  # noqa: E731
    if factory is None:
        expected = (
            "one of " + ", ".join(policy_names()) + " or a policy file (.npz, .onnx)"
            " (optionally :no-<branch>,...)"
        )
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
