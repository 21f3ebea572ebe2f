"""Package attributes imported on first use (PEP 562), one rule for every package.

A package's ``__init__`` names where each public name lives; a process that needs one
part (a node, the CLI's help) then imports that part alone, not the whole package.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from importlib import import_module
from typing import Any

__all__ = ["lazy_attribute"]


def lazy_attribute(package: str, homes: Mapping[str, str], name: str) -> Any:
    """``package.name`` from its module ``package.homes[name]``, kept for the next time.

    Args:
        package: The package's ``__name__``.
        homes: Each public name -> the submodule it lives in.
        name: The attribute asked for.

    Raises:
        AttributeError: ``name`` is none of ``homes``.
    """
    home = homes.get(name)
    if home is None:
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    value = getattr(import_module(f"{package}.{home}"), name)
    setattr(sys.modules[package], name, value)  # __getattr__ is asked no more for it
    return value
