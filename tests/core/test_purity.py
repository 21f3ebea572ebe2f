"""The pure core imports no I/O, clock, randomness or device state (docs/architecture.md §2, §4)."""

import ast
from pathlib import Path

import pytest

import hil.core

CORE = Path(hil.core.__file__).parent
FORBIDDEN = {
    "cv2",
    "datetime",
    "io",
    "mcap",
    "os",
    "pathlib",
    "random",
    "rosbags",
    "socket",
    "subprocess",
    "sys",
    "threading",
    "time",
    "torch",
    "zenoh",
}


def imported_modules(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize("path", sorted(CORE.glob("*.py")), ids=lambda p: p.name)
def test_core_module_imports_only_pure_modules(path):
    for module in imported_modules(path):
        top = module.split(".")[0]
        assert top not in FORBIDDEN, f"{path.name} imports {module}"
        if top == "hil":
            assert module.startswith(("hil.core", "hil.errors")), f"{path.name} imports {module}"


def test_core_never_seeds_numpy_from_entropy():
    for path in CORE.glob("*.py"):
        text = path.read_text()
        assert "default_rng()" not in text
        assert "np.random.seed" not in text
