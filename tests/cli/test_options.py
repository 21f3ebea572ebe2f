"""The shared options are declared once: ``--detector``, ``--policy``, ``--latency-profile``.

The test reads every module of ``hil/`` and ``adapters/`` with `ast` and finds each
``add_argument("--detector", ...)`` and ``add_argument("--policy", ...)`` call (any
receiver, any other option string beside it), so a command that declares its own
copy again, with its own help and default, fails here. It also holds every verb to
its module: ``hil/commands/<verb>.py`` with ``add_arguments`` and ``run``, and a
``--help`` that prints.
"""

import ast
import importlib
from pathlib import Path

import pytest

from hil.cli import COMMANDS, main

ROOT = Path(__file__).resolve().parents[2]
OPTIONS = "hil/commands/options.py"
SHARED = ("--detector", "--policy", "--latency-profile", "--topic-map")


def _called(func: ast.expr) -> str:
    """The name a call calls: ``add_argument`` for ``p.add_argument`` and a bare one."""
    if isinstance(func, ast.Attribute):
        return func.attr
    return func.id if isinstance(func, ast.Name) else ""


def declarations(root: Path = ROOT) -> dict[str, list[str]]:
    """``{option: ["path:line", ...]}`` of every declaration in hil/ and adapters/."""
    found: dict[str, list[str]] = {option: [] for option in SHARED}
    for folder in ("hil", "adapters"):
        for path in sorted((root / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if not (isinstance(node, ast.Call) and _called(node.func) == "add_argument"):
                    continue
                names = {a.value for a in node.args if isinstance(a, ast.Constant)}
                for option in SHARED:
                    if option in names:
                        where = f"{path.relative_to(root).as_posix()}:{node.lineno}"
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
        option: [w for w in where if not w.startswith(OPTIONS + ":")]
        for option, where in found.items()
    }
    assert strays == {option: [] for option in SHARED}


def test_detector_and_policy_are_declared_exactly_once_each():
    found = declarations()
    assert {option: len(where) for option, where in found.items()} == dict.fromkeys(SHARED, 1)


def test_the_walk_counts_a_stray_declaration(tmp_path):
    # The same scan over a tree where a command declares both again, one of them
    # beside an alias and one through a bare add_argument: each is found.
    (tmp_path / "hil" / "commands").mkdir(parents=True)
    (tmp_path / "adapters").mkdir()
    (tmp_path / "hil" / "commands" / "fly.py").write_text(
        "def add_arguments(parser):\n"
        "    parser.add_argument('-d', '--detector', default='hsv', help='mine')\n",
        encoding="utf-8",
    )
    (tmp_path / "adapters" / "node.py").write_text(
        "add_argument('--policy', default='baseline')\n", encoding="utf-8"
    )
    assert declarations(tmp_path) == {
        "--detector": ["hil/commands/fly.py:2"],
        "--policy": ["adapters/node.py:1"],
        "--latency-profile": [],
        "--topic-map": [],
    }


def _module_name(verb: str) -> str:
    return "hil.commands." + verb.replace("-", "_")


def test_every_command_module_is_a_verb_of_hil():
    modules = {p.stem for p in (ROOT / "hil" / "commands").glob("*.py")}
    verbs = {verb.replace("-", "_") for verb in COMMANDS}
    assert modules - {"__init__", "options"} == verbs


@pytest.mark.parametrize("verb", COMMANDS)
def test_every_verb_module_has_add_arguments_and_run(verb):
    module = importlib.import_module(_module_name(verb))
    assert callable(module.add_arguments)
    assert callable(module.run)
    assert (module.__doc__ or "").strip(), f"{verb}: no docstring, so no help"


@pytest.mark.parametrize("verb", COMMANDS)
def test_every_verb_prints_its_help(verb, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([verb, "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: hil {verb} ")
    assert "options:" in out
