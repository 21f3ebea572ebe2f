"""A script of tools/ imported as a module, for the tests of the benchmarks and tools."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

TOOLS = Path(__file__).resolve().parents[1] / "tools"


def load_tool(name: str) -> ModuleType:
    """``tools/NAME.py`` as module ``NAME``, with tools/ on the path while it loads.

    Registered in ``sys.modules`` (its dataclasses look themselves up there), and
    tools/ is on ``sys.path`` only for the script's own imports (tools/benchref.py).
    """
    path = TOOLS / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    sys.path.insert(0, str(TOOLS))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(TOOLS))
    return module
