"""Plugins: detectors and policies named by import path or installed under an entry point.

A plugin is named by a plain string, so that the name crosses a process boundary (a
``hil up`` child's command line, a suite worker's job, a Ray task) and each process
imports the plugin itself:

* ``pkg.mod:factory``, an import path: import the module ``pkg.mod`` and take its
  attribute ``factory`` (a dotted attribute such as ``pkg.mod:Class.create`` too), as
  setuptools' entry points and ``gymnasium.make("pkg.mod:Env")`` name an object. Both
  sides are dotted Python identifiers around one colon (`is_import_spec`); the module
  must be importable where the run happens: installed, or on ``PYTHONPATH``, which
  child processes inherit (the working directory is not added to ``sys.path``);
* ``NAME``, an entry point: an installed distribution declares ``NAME =
  "pkg.mod:factory"`` under ``[project.entry-points."hil.detectors"]`` (`DETECTORS`)
  or ``"hil.policies"`` (`POLICIES`), found with `importlib.metadata`.

`resolve` returns the factory a spec names (None when it names no plugin), and
`call_factory` calls it. Whatever goes wrong is a `PluginError`: one line naming the
spec and what was wrong (no such module, no such attribute, not callable, an entry
point that fails to import, a factory that raises). Which kind of spec wins when
several could match (built-in names, entry points, import paths, files) is the
registries' rule (`hil.detect.registry`, `hil.policy.registry`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points

from hil.errors import HilError

__all__ = [
    "DETECTORS",
    "POLICIES",
    "InstalledPlugin",
    "PluginError",
    "call_factory",
    "entry_point_names",
    "find_entry_point",
    "installed",
    "is_import_spec",
    "load_entry_point",
    "load_import_spec",
    "resolve",
]

#: The entry-point group of detector plugins: each a factory called with the device.
DETECTORS = "hil.detectors"
#: The entry-point group of policy plugins: each a factory called with no argument.
POLICIES = "hil.policies"


def _one_line(text: object) -> str:
    """Collapse whitespace so that the CLI's ``error: <message>`` stays on one line."""
    return " ".join(str(text).split())


class PluginError(HilError):
    """A plugin spec or entry point that gives no usable factory, or whose factory fails.

    The message is one line, ``bad plugin <spec>: <problem>``. Pickles with its fields.

    Attributes:
        spec: The spec asked for (an import path or an entry-point name).
        problem: What was wrong, in one line.
    """

    def __init__(self, spec: str, problem: str) -> None:
        self.spec = spec
        self.problem = _one_line(problem)
        super().__init__(f"bad plugin {spec!r}: {self.problem}")

    def __reduce__(self) -> tuple[type[PluginError], tuple[str, str]]:
        return (type(self), (self.spec, self.problem))


@dataclass(frozen=True, slots=True)
class InstalledPlugin:
    """One entry point of an installed distribution in a group of hil's.

    Attributes:
        group: `DETECTORS` or `POLICIES`.
        name: The name a spec gives it.
        value: What it points at, ``pkg.mod:factory``.
        distribution: The distribution that declares it (empty when unknown).
        version: That distribution's version (empty when unknown).
    """

    group: str
    name: str
    value: str
    distribution: str
    version: str


def _dotted(text: str) -> bool:
    return all(part.isidentifier() for part in text.split("."))


def is_import_spec(text: str) -> bool:
    """Whether ``text`` has the form ``pkg.mod:attr``: dotted identifiers, one colon."""
    module, sep, attr = text.partition(":")
    return bool(sep) and _dotted(module) and _dotted(attr)


def _entry_points(group: str) -> list[EntryPoint]:
    return list(entry_points(group=group))


def _installed(ep: EntryPoint) -> InstalledPlugin:
    dist = ep.dist
    name = dist.metadata["Name"] if dist is not None else ""
    version = dist.version if dist is not None else ""
    return InstalledPlugin(ep.group, ep.name, ep.value, name or "", version or "")


def installed(group: str) -> list[InstalledPlugin]:
    """The entry points installed in ``group``, by name (then distribution).

    Args:
        group: `DETECTORS` or `POLICIES`.
    """
    found = [_installed(ep) for ep in _entry_points(group)]
    return sorted(found, key=lambda p: (p.name, p.distribution))


def entry_point_names(group: str) -> list[str]:
    """The names installed in ``group``, sorted, each once."""
    return sorted({ep.name for ep in _entry_points(group)})


def _where(plugin: InstalledPlugin) -> str:
    dist = f"{plugin.distribution} {plugin.version}".strip() or "an unknown distribution"
    return f"entry point {plugin.name} = {plugin.value!r} in {plugin.group} of {dist}"


def find_entry_point(group: str, name: str) -> EntryPoint | None:
    """The entry point ``name`` of ``group``, or None when none is installed.

    Raises:
        PluginError: Two installed distributions declare that name.
    """
    found = [ep for ep in _entry_points(group) if ep.name == name]
    if len(found) > 1:
        where = "; ".join(_where(_installed(ep)) for ep in found)
        raise PluginError(name, f"declared more than once ({where}): uninstall one")
    return found[0] if found else None


class _LoadError(Exception):
    """What was wrong with an import path, before the spec is known to the message."""


def _import_module(module: str) -> object:
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        # The module itself (or a package above it) is absent, rather than
        # something it imports in turn.
        if exc.name is not None and (module == exc.name or module.startswith(exc.name + ".")):
            raise _LoadError(
                f"no module named {exc.name!r} (install it, or put it on PYTHONPATH)"
            ) from None
        raise _LoadError(f"importing {module!r} failed: {type(exc).__name__}: {exc}") from None
    except Exception as exc:  # a plugin's own import-time error, whatever its class
        raise _LoadError(f"importing {module!r} failed: {type(exc).__name__}: {exc}") from None


def _factory_at(module: str, attr: str) -> Callable[..., object]:
    obj = _import_module(module)
    for i, part in enumerate(attr.split(".")):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            owner = ".".join([module, *attr.split(".")[:i]])
            raise _LoadError(f"{owner!r} has no attribute {part!r}") from None
    if not callable(obj):
        raise _LoadError(f"{module}:{attr} is a {type(obj).__name__}, not a callable factory")
    return obj


def load_import_spec(spec: str) -> Callable[..., object]:
    """Import ``pkg.mod`` of ``pkg.mod:attr`` and return its callable ``attr``.

    Args:
        spec: An import path (`is_import_spec`).

    Returns:
        The factory.

    Raises:
        PluginError: Not an import path, no such module (or it fails to import), no
            such attribute, or an attribute that is not callable.
    """
    if not is_import_spec(spec):
        raise PluginError(spec, "expected MODULE:ATTRIBUTE, dotted Python identifiers")
    module, _, attr = spec.partition(":")
    try:
        return _factory_at(module, attr)
    except _LoadError as exc:
        raise PluginError(spec, str(exc)) from None


def load_entry_point(group: str, name: str) -> Callable[..., object] | None:
    """The factory of the entry point ``name`` of ``group``; None when none is installed.

    Raises:
        PluginError: Declared twice, or it fails to import, or it is not callable.
    """
    ep = find_entry_point(group, name)
    if ep is None:
        return None
    if not ep.attr:
        raise PluginError(name, f"the {_where(_installed(ep))} names a module, not a factory")
    try:
        return _factory_at(ep.module, ep.attr)
    except _LoadError as exc:
        raise PluginError(name, f"the {_where(_installed(ep))} fails to load: {exc}") from None


def resolve(group: str, spec: str) -> Callable[..., object] | None:
    """The factory a spec names: an entry point of ``group``, else an import path.

    Args:
        group: `DETECTORS` or `POLICIES`.
        spec: An entry-point name or ``pkg.mod:factory``.

    Returns:
        The factory, or None when the spec is neither an installed entry-point name
        nor an import path.

    Raises:
        PluginError: See `load_entry_point` and `load_import_spec`.
    """
    factory = load_entry_point(group, spec)
    if factory is None and is_import_spec(spec):
        factory = load_import_spec(spec)
    return factory


def call_factory(spec: str, factory: Callable[..., object], *args: object) -> object:
    """Call a plugin's factory; whatever it raises becomes a `PluginError`.

    Args:
        spec: The spec the factory came from (for the message).
        factory: What `resolve` returned.
        *args: The factory's arguments (a detector's device; none for a policy).

    Returns:
        What the factory built.

    Raises:
        PluginError: The factory raised.
    """
    try:
        return factory(*args)
    except Exception as exc:  # anyone's code: its error, in one line, named
        raise PluginError(spec, f"the factory raised {type(exc).__name__}: {exc}") from None
