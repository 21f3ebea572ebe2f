"""Every ``--help`` of the ``hil`` command: plain text, and no option left without a word.

The test walks the argparse tree (every subcommand, nested ones too, and the
adapters' own parsers that ``hil node NAME`` hands its options to) and reads what
``--help`` would print, in process.
"""

import argparse
import re
from collections.abc import Iterator

import pytest

from hil.cli import _build_parser, main
from hil.node_specs import NODES
from hil.nodes import load_adapter

#: reST or Markdown markup that a terminal shows as is: ``double``, `single`, :role:.
_MARKUP = re.compile(r"``|`|:[a-z]+:`")


def _walk(
    parser: argparse.ArgumentParser, path: str
) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _walk(child, f"{path} {name}")


def _node_parsers() -> Iterator[tuple[str, argparse.ArgumentParser]]:
    common = load_adapter("common")
    for name, module_name in NODES.items():
        module = load_adapter(module_name)
        description = common.node_description(module)
        parser = common.NodeParser(prog=f"hil node {name}", description=description)
        module.add_arguments(parser)
        yield f"hil node {name}", parser


def _all_parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    return [*_walk(_build_parser(), "hil"), *_node_parsers()]


def _texts(parser: argparse.ArgumentParser) -> Iterator[tuple[str, str | None]]:
    """``(what, text)`` for each piece of help text a parser prints."""
    yield "description", parser.description
    yield "epilog", parser.epilog
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                yield f"command {choice.dest}", choice.help
        elif action.help != argparse.SUPPRESS:
            yield "/".join(action.option_strings) or action.dest, action.help


PARSERS = _all_parsers()


def test_the_walk_reaches_every_command():
    # The walk must see the tree, or the tests below pass on nothing.
    paths = {path for path, _ in PARSERS}
    assert {"hil", "hil land", "hil log recover", "hil up", "hil node jetson-runner"} <= paths
    assert len(paths) > 20


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_every_option_and_command_has_help_and_the_command_a_description(path, parser):
    empty = [what for what, text in _texts(parser) if what != "epilog" and not (text or "").strip()]
    assert empty == [], f"{path} --help: no help text for {empty}"


@pytest.mark.parametrize(("path", "parser"), PARSERS, ids=[p for p, _ in PARSERS])
def test_no_help_text_carries_markup(path, parser):
    marked = [(what, text) for what, text in _texts(parser) if text and _MARKUP.search(text)]
    assert marked == [], f"{path} --help shows markup: {marked}"
    # What argparse really prints, with its %-formatting done.
    assert not _MARKUP.search(parser.format_help())


def test_hil_help_says_what_hil_is_and_its_exit_codes(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert "hardware-in-the-loop" in out
    assert "``" not in out
    assert "Exit codes: 0" in out
    assert "--geometry" not in out  # the subcommands' options are in their own help


def test_land_help_explains_geometry(capsys):
    with pytest.raises(SystemExit):
        main(["land", "--help"])
    out = capsys.readouterr().out
    text = " ".join(out[out.index("--geometry {linear,exact}") :].split())
    assert "linear approximation" in text
