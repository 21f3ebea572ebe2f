"""The structure rules of docs/architecture.md §2 and §11, checked over the source.

No import circles among the modules of ``hil/`` and ``adapters/`` (every import
counts, also one placed inside a function), no module over 600 lines, no function
over 120, and every module of ``hil/`` named in the document's concept table ("Where
each concept lives"), so that the map stays true to the code. The layer rule (no
upward import) is tests/core/test_purity.py's.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
MAX_MODULE_LINES = 600
MAX_FUNCTION_LINES = 120


def source_modules(root: Path = ROOT) -> dict[str, Path]:
    """``{dotted module name: file}`` for hil/ (``hil.*``) and adapters/ (``hil_adapters.*``)."""
    found: dict[str, Path] = {}
    for folder, top in (("hil", "hil"), ("adapters", "hil_adapters")):
        for path in sorted((root / folder).rglob("*.py")):
            parts = [top, *path.relative_to(root / folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = path
    return found


def imported_names(path: Path, module: str) -> Iterator[str]:
    """Every dotted name a file imports (relative imports resolved, ``from a import b`` as a.b)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            yield base
            yield from (f"{base}.{alias.name}" for alias in node.names)


def import_graph(modules: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the modules of the tree it imports (a name resolves to its longest prefix)."""
    graph: dict[str, set[str]] = {}
    for module, path in modules.items():
        edges: set[str] = set()
        for name in imported_names(path, module):
            parts = name.split(".")
            for k in range(len(parts), 0, -1):
                target = ".".join(parts[:k])
                if target in modules:
                    if target != module:
                        edges.add(target)
                    break
        graph[module] = edges
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_import_circles() -> None:
    assert circles(import_graph(source_modules())) == []


def test_a_circle_is_caught() -> None:
    # The checker itself: a -> b -> c -> a is one circle; d -> a is not part of it.
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert circles(graph) == [["a", "b", "c"]]


def test_a_function_level_import_counts(tmp_path: Path) -> None:
    (tmp_path / "hil").mkdir()
    (tmp_path / "adapters").mkdir()
    (tmp_path / "hil" / "a.py").write_text("def f():\n    from hil import b\n")
    (tmp_path / "hil" / "b.py").write_text("from .a import f\n")
    graph = import_graph(source_modules(tmp_path))
    assert graph["hil.a"] == {"hil.b"}
    assert graph["hil.b"] == {"hil.a"}
    assert circles(graph) == [["hil.a", "hil.b"]]


def test_no_module_is_over_600_lines() -> None:
    big = {
        str(path.relative_to(ROOT)): n
        for path in source_modules().values()
        if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES
    }
    assert big == {}


def test_no_function_is_over_120_lines() -> None:
    long: dict[str, int] = {}
    for path in source_modules().values():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long[f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"] = length
    assert long == {}


# --- the map --------------------------------------------------------------------------

_TOKEN = re.compile(r"`([^`]+)`")


def concept_table_paths(text: str) -> set[str]:
    """The files the concept table names, short names read against the row's last folder.

    A cell such as ``hil/up/`` (`launch.py`, `run.py`) names hil/up/launch.py and
    hil/up/run.py: a bare ``x.py`` belongs to the folder of the path named before it.
    """
    section = text.split("### Where each concept lives", 1)[1].split("\n## ", 1)[0]
    named: set[str] = set()
    for line in section.splitlines():
        if not line.startswith("|"):
            continue
        folder = ""
        for token in _TOKEN.findall(line):
            token = token.split(" ")[0].split("(")[0]
            if token.startswith(("hil/", "adapters/")):
                folder = token if token.endswith("/") else token.rpartition("/")[0] + "/"
                if token.endswith(".py"):
                    named.add(token)
            elif token.endswith(".py") and "/" not in token and folder:
                named.add(folder + token)
            elif token.endswith(".py") and folder:
                named.add(folder.split("/")[0] + "/" + token)
    return named


def test_the_concept_table_reader_resolves_short_names() -> None:
    doc = (
        "### Where each concept lives\n\n| concept | where |\n| --- | --- |\n"
        "| launching | `hil/up/` (`launch.py`, `run.py`), `hil/nodes.py` |\n"
        "| the loop | `hil/land.py` |\n\n## 3. Next\n| x | `hil/other.py` |\n"
    )
    assert concept_table_paths(doc) == {
        "hil/up/launch.py",
        "hil/up/run.py",
        "hil/nodes.py",
        "hil/land.py",
    }


def test_every_module_of_hil_is_in_the_concept_table() -> None:
    named = concept_table_paths(DOC.read_text(encoding="utf-8"))
    modules = {
        str(path.relative_to(ROOT))
        for path in source_modules().values()
        if path.name != "__init__.py"  # a package's init only re-exports its modules
    }
    missing = sorted(m for m in modules if m.startswith("hil/") and m not in named)
    assert missing == [], f"docs/architecture.md's concept table names none of {missing}"


@pytest.mark.parametrize("path", sorted(concept_table_paths(DOC.read_text(encoding="utf-8"))))
def test_every_file_the_concept_table_names_exists(path: str) -> None:
    assert (ROOT / path).is_file(), f"docs/architecture.md names {path}, which is not there"
