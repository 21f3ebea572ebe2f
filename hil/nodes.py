"""The adapter loader: a node's module by its import path, and the command line that runs it.

The adapters live in the repository's ``adapters/`` folder, packaged as
``hil_adapters`` (a PyPI distribution named ``adapters`` exists, so ours is never a
top-level ``adapters`` module). `load_adapter` imports a node's module by the import
path the catalog gives (`hil.node_specs.NodeSpec.adapter`) and, where the
``hil_adapters`` package is not installed (a checkout whose packaging does not list
it yet), loads it from ``adapters/`` beside the ``hil`` package by path.

``hil up`` starts each node as ``python -m hil.nodes ADAPTER NAME OPTIONS...``
(`run_adapter`): the import path crosses the command line, so a node of another
package, registered in the launcher's catalog only, starts the same way.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType

from hil.errors import HilError, UsageError

__all__ = ["adapters_dir", "load_adapter", "main", "run_adapter"]

_PACKAGE = "hil_adapters"


def adapters_dir() -> Path:
    """The ``adapters/`` folder of the checkout that holds this ``hil`` package."""
    return Path(__file__).resolve().parent.parent / "adapters"


def _import_package() -> None:
    """Import ``hil_adapters``, from ``adapters/`` by path when it is not installed."""
    if _PACKAGE in sys.modules:
        return
    try:
        importlib.import_module(_PACKAGE)
    except ModuleNotFoundError:
        init = adapters_dir() / "__init__.py"
        spec = importlib.util.spec_from_file_location(
            _PACKAGE, init, submodule_search_locations=[str(init.parent)]
        )
        if spec is None or spec.loader is None or not init.is_file():
            raise UsageError(f"no installed {_PACKAGE} and no {init}") from None
        package = importlib.util.module_from_spec(spec)
        sys.modules[_PACKAGE] = package
        spec.loader.exec_module(package)


def load_adapter(module: str) -> ModuleType:
    """Import an adapter module.

    Args:
        module: Its import path (``hil_adapters.dji_bridge``, ``mypkg.node``), or
            the name of a module of ``hil_adapters`` (``dji_bridge``).

    Returns:
        The module.

    Raises:
        UsageError: There is no such module.
    """
    path = module if "." in module else f"{_PACKAGE}.{module}"
    if path.split(".", 1)[0] == _PACKAGE:
        try:
            _import_package()
        except UsageError as exc:
            raise UsageError(f"adapter {module!r}: {exc}") from None
    try:
        return importlib.import_module(path)
    except ModuleNotFoundError as exc:
        if exc.name is None or not (path == exc.name or path.startswith(exc.name + ".")):
            raise  # the adapter is there, and an import of its own failed
        raise UsageError(f"adapter {module!r}: no module {path}") from None


def run_adapter(module: str, name: str, argv: Sequence[str]) -> int:
    """Run an adapter's command line, as ``hil node NAME`` does.

    Args:
        module: The adapter (`load_adapter`).
        name: The node's ``hil node`` name (its messages say ``hil node NAME``).
        argv: The node's options.

    Returns:
        Its exit code.
    """
    adapter = load_adapter(module)
    return int(adapter.cli(list(argv), prog=f"hil node {name}"))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hil.nodes ADAPTER NAME OPTIONS...``: one node, as ``hil up`` starts it.

    Bad input is one ``error:`` line and exit 2, an interrupt exit 130, as ``hil``'s.
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) < 2:
        print("error: usage: python -m hil.nodes ADAPTER NAME [OPTIONS...]", file=sys.stderr)
        return 2
    try:
        return run_adapter(args[0], args[1], args[2:])
    except (HilError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
