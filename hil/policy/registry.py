"""Policies by name: the ``--policy`` of the commands and the ``policy`` of suites.

A spec is ``NAME`` or ``NAME:MODIFIER[,MODIFIER...]``. The modifiers ``no-yaw``,
``no-altitude``, ``no-forward`` and ``no-side`` wrap the policy in `DisabledBranches`,
e.g. ``baseline:no-yaw``, the deliberately degraded candidate. ``NAME`` is, in this
order, the first that matches:

1. a built-in (or registered) name: ``baseline``, the shipped ``ppo`` and
   ``ppo-float``; `register_policy` adds more in one process;
2. an entry-point name: an installed distribution's ``hil.policies`` entry point
   (`hil.plugins`; ``hil plugins`` lists them);
3. ``pkg.mod:factory``, an import path (dotted identifiers around one colon), whose
   factory is called with no argument and returns a policy (``name`` and ``act``);
4. the path of a policy file (``.npz`` float or int8, ``.onnx``;
   `hil.policy.policyfile`). A file whose name would read as an import path is
   written ``./a:b.npz``.

Where the modifiers start (`split_spec`): after the last ``:``, unless the whole spec
is an import path and what precedes that ``:`` is no built-in or entry-point name.
So ``pkg.mod:factory`` is a plugin with no modifiers, ``pkg.mod:factory:no-yaw`` the
same plugin with its yaw branch off, and ``baseline:no-side`` keeps its meaning
(``baseline:make`` is the baseline with a bad modifier, not a module ``baseline``).

A plugin's policy is reported under the spec that loaded it (``:no-...`` added by
`DisabledBranches`), so that the name a result or a recording holds loads it again.
Specs are strings so that worker processes can rebuild the policy themselves (a
policy may hold state that does not pickle, such as an inference session; a
plugin's import travels in its spec).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hil.core.command import Action
from hil.errors import FieldError
from hil.plugins import (
    POLICIES,
    PluginError,
    call_factory,
    entry_point_names,
    find_entry_point,
    is_import_spec,
    resolve,
)
from hil.policy.baseline import BaselinePolicy
from hil.policy.policyfile import read_policy_file
from hil.policy.protocol import Policy
from hil.policy.wrappers import BRANCHES, DisabledBranches

__all__ = ["PolicySpecError", "load_policy", "policy_names", "register_policy", "split_spec"]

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


def policy_names(*, installed: bool = True) -> list[str]:
    """Return the policy names, sorted.

    Args:
        installed: Include the names of installed ``hil.policies`` entry points
            (False: only the built-in and registered ones).
    """
    names = set(_FACTORIES)
    if installed:
        names.update(entry_point_names(POLICIES))
    return sorted(names)


def _is_path(text: str) -> bool:
    """Whether a spec names a file rather than a registered policy."""
    return text.endswith((".npz", ".onnx")) or os.sep in text or os.path.exists(text)


def split_spec(spec: str) -> tuple[str, str]:
    """``(NAME, MODIFIERS)`` of a spec, by the rule of the module docstring.

    Raises:
        PluginError: The name before the last ``:`` is an entry point declared twice.
    """
    # The modifiers follow the last ':' (a path may hold a ':' of its own)...
    head, sep, tail = spec.rpartition(":")
    if not sep or not head:
        return spec, ""
    # ...unless the spec is pkg.mod:factory, which has no modifiers (a modifier is
    # no identifier: it holds a '-').
    if is_import_spec(spec) and head not in _FACTORIES and find_entry_point(POLICIES, head) is None:
        return spec, ""
    return head, tail


class _PluginPolicy:
    """A plugin's policy, reported under the spec that loaded it.

    Everything but ``name`` is the plugin's own (``act``, and ``observation_kind``,
    ``params`` or ``meanings`` where it has them).
    """

    __slots__ = ("name", "plugin")

    def __init__(self, plugin: Any, name: str) -> None:
        self.plugin = plugin
        self.name = name

    def act(self, observation: Sequence[float]) -> Action:
        """The plugin's action."""
        action: Action = self.plugin.act(observation)
        return action

    def __getattr__(self, attr: str) -> Any:
        if attr in self.__slots__:  # not set yet (a copy being made): not the plugin's
            raise AttributeError(attr)
        return getattr(self.plugin, attr)


def _plugin_policy(spec: str, factory: Callable[..., object]) -> Callable[[], Policy]:
    def load() -> Policy:
        policy = call_factory(spec, factory)
        if not callable(getattr(policy, "act", None)):
            found = type(policy).__name__
            raise PluginError(spec, f"the factory returned a {found}, not a policy (no act())")
        return _PluginPolicy(policy, spec)

    return load


def load_policy(spec: str) -> Policy:
    """Build the policy a spec names.

    Args:
        spec: ``NAME`` or ``NAME:no-BRANCH[,no-BRANCH...]``; ``NAME`` a registered
            name, an entry-point name, ``pkg.mod:factory`` or a policy file.

    Returns:
        A fresh policy.

    Raises:
        PolicySpecError: Unknown name or modifier.
        PolicyFileError: The spec names a file that is not a usable policy.
        PluginError: A plugin that does not load, or whose factory fails.
    """
    name, modifiers = split_spec(spec)
    factory = _FACTORIES.get(name)
    if factory is None:
        plugin = resolve(POLICIES, name)
        if plugin is not None:
            factory = _plugin_policy(name, plugin)
    if factory is None and _is_path(name):
        path = name
        factory = lambda: read_policy_file(path)  # noqa: E731
    if factory is None:
        expected = (
            "one of " + ", ".join(policy_names()) + ", a plugin MODULE:FACTORY or a policy"
            " file (.npz, .onnx) (optionally :no-<branch>,...)"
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
