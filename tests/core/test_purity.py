"""Purity and layering (docs/architecture.md §2, §4).

The pure core imports no I/O, clock, randomness or device state, and no module
imports a layer above its own. The layer table is read from the architecture
document itself, so the rule that is written down is the rule that is checked.
Every import counts, also one placed inside a function.
"""

import ast
import re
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


# --- layers ------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "architecture.md"
_ROW = re.compile(r"^\| (\d+|top)\b[^|]*\| ([^|]+) \|")


def layer_table(text: str) -> dict[str, int]:
    """``{module prefix: layer}`` from the document's layer table."""
    section = text.split("### Layers", 1)[1].split("\n### ", 1)[0]
    table: dict[str, int] = {}
    for line in section.splitlines():
        match = _ROW.match(line)
        if not match:
            continue
        layer = 99 if match.group(1) == "top" else int(match.group(1))
        for name in re.findall(r"`([\w.]+)`", match.group(2)):
            table[name] = layer
        if "adapters/" in match.group(2):
            table["hil_adapters"] = layer
    return table


def layer_of(module: str, table: dict[str, int]) -> int | None:
    """The layer of a module: its own entry, else its nearest package's; None if not hil."""
    if module == "hil":
        return 0  # the package root: only __version__
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        prefix = ".".join(parts[:k])
        if prefix in table and prefix != "hil":
            return table[prefix]
    return None


def imports_of(path: Path, module: str) -> list[tuple[int, str]]:
    """Every (line, module) a file imports, relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            found.append((node.lineno, base))
            # `from hil import topics` imports the module hil.topics.
            found += [(node.lineno, f"{base}.{alias.name}") for alias in node.names]
    return found


def violations(table: dict[str, int]) -> list[str]:
    """Every import of a higher layer in hil/ and adapters/."""
    out: list[str] = []
    sources = [(p, "hil") for p in (ROOT / "hil").rglob("*.py")]
    sources += [(p, "hil_adapters") for p in (ROOT / "adapters").glob("*.py")]
    for path, top in sources:
        base = ROOT / ("hil" if top == "hil" else "adapters")
        rel = path.relative_to(base).with_suffix("")
        parts = [top, *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        module = ".".join(parts)
        own = layer_of(module, table)
        assert own is not None, f"{module} is in no layer of {DOC.name}"
        for line, imported in imports_of(path, module):
            theirs = layer_of(imported, table)
            if imported in ("hil", "hil.__version__"):
                continue  # the package root holds only __version__, readable from any layer
            if theirs is not None and theirs > own:
                out.append(
                    f"{module} (layer {own}) imports {imported} (layer {theirs}), line {line}"
                )
    return out


def test_the_document_has_a_layer_table() -> None:
    table = layer_table(DOC.read_text(encoding="utf-8"))
    assert table["hil.core"] == 1
    assert table["hil.errors"] == 0
    assert table["hil.cli"] > table["hil.land"] > table["hil.pipeline"] > table["hil.sim"]
    assert table["hil_adapters"] > table["hil.cli"]


def test_no_module_imports_a_layer_above_its_own() -> None:
    table = layer_table(DOC.read_text(encoding="utf-8"))
    assert violations(table) == []


def test_an_upward_import_is_caught(tmp_path: Path) -> None:
    # The checker itself: a core module importing the simulator is a violation.
    table = {"hil.core": 1, "hil.sim": 3}
    core = tmp_path / "core.py"
    core.write_text("def f():\n    from hil.sim.world import World\n    return World\n")
    imported = [m for _, m in imports_of(core, "hil.core.core")]
    assert "hil.sim.world" in imported
    assert layer_of("hil.sim.world", table) == 3 > layer_of("hil.core.core", table) == 1


@pytest.mark.parametrize(
    ("module", "expected"),
    [("hil.learn.env", 4), ("hil.learn.compress", 7), ("hil.capture", 5), ("hil.unknown", None)],
)
def test_a_module_named_in_the_table_has_its_own_layer(module: str, expected: int | None) -> None:
    table = layer_table(DOC.read_text(encoding="utf-8"))
    assert layer_of(module, table) == expected
