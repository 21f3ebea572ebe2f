"""The shared options are declared once: ``--detector`` and ``--policy`` in hil.commands.options.

The test reads every module of ``hil/`` and ``adapters/`` with `ast` and finds each
``add_argument("--detector", ...)`` and ``add_argument("--policy", ...)`` call (any
receiver, any other option string beside it), so a command that declares its own
copy again, with its own help and default, fails here.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = "hil/commands/options.py"
SHARED = ("--detector", "--policy")

#: Still declaring them on this branch, and moved to hil.commands.options in others
#: (the adapters' options, ``hil up`` and ``hil node``).
ELSEWHERE = ("adapters/", "hil/nodes.py", "hil/up/")


def declarations() -> dict[str, list[str]]:
    """``{option: ["path:line", ...]}`` of every declaration in hil/ and adapters/."""
    found: dict[str, list[str]] = {option: [] for option in SHARED}
    for folder in ("hil", "adapters"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if not (
                    isinstance(node, ast.Call)
                    and isinstance(node.func, ast.Attribute)
                    and node.func.attr == "add_argument"
                ):
                    continue
                names = {a.value for a in node.args if isinstance(a, ast.Constant)}
                for option in SHARED:
                    if option in names:
                        where = f"{path.relative_to(ROOT).as_posix()}:{node.lineno}"
                        found[option].append(where)
    return found


def test_the_walk_finds_the_declarations_in_options():
    # Without this, a walk that finds nothing would pass the tests below.
    found = declarations()
    for option in SHARED:
        assert [w for w in found[option] if w.startswith(OPTIONS + ":")], option


def test_no_command_declares_detector_or_policy_itself():
    found = declarations()
    strays = {
        option: [w for w in where if not w.startswith((OPTIONS + ":", *ELSEWHERE))]
        for option, where in found.items()
    }
    assert strays == {option: [] for option in SHARED}


def test_detector_and_policy_are_declared_exactly_once_each():
    found = declarations()
    waiting = [w for where in found.values() for w in where if w.startswith(ELSEWHERE)]
    if waiting:
        pytest.xfail(f"adapters and hil up migrate in other branches: {waiting}")
    assert {option: len(where) for option, where in found.items()} == dict.fromkeys(SHARED, 1)
