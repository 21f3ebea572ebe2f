"""The checked-table reader (hil.tomltable): its messages and its checkers."""

from __future__ import annotations

import math
from typing import Any

import pytest

from hil.errors import SourceError
from hil.tomltable import (
    BadValueError,
    as_given,
    boolean,
    choice,
    integer,
    is_number,
    list_of,
    number,
    read_table,
    sub_table,
    text,
)


class DemoError(SourceError):
    kind = "demo"


FIELDS: dict[str, Any] = {"speed": number(0.0), "count": integer(1, 8), "name": text()}


def _error(table: dict[str, Any], section: str | None = "run", **kwargs: Any) -> DemoError:
    with pytest.raises(DemoError) as info:
        read_table("d.toml", section, table, FIELDS, DemoError, **kwargs)
    return info.value


def test_present_keys_are_checked_and_absent_ones_left_out() -> None:
    values = read_table("d.toml", "run", {"count": 3, "speed": 2}, FIELDS, DemoError)
    assert values == {"count": 3, "speed": 2.0}
    assert isinstance(values["speed"], float)
    assert list(values) == ["count", "speed"]  # the table's order


def test_a_bad_value_names_the_file_the_key_the_form_and_the_value() -> None:
    err = _error({"speed": "fast"})
    assert str(err) == "demo d.toml: [run] speed: expected a number >= 0, found 'fast'"
    assert (err.key, err.expected, err.found) == ("[run] speed", "a number >= 0", "fast")
    assert str(_error({"count": 9}, section=None)) == (
        "demo d.toml: count: expected an integer in [1, 8], found 9"
    )


def test_an_unknown_key_lists_the_known_ones_sorted_or_as_told() -> None:
    assert str(_error({"sped": 1})) == (
        "demo d.toml: [run] sped: expected one of the keys count, name, speed, "
        "found unknown key 'sped'"
    )
    err = _error({"sped": 1}, known="one of speed, count, name", unknown_at="[run]")
    assert (
        str(err)
        == "demo d.toml: [run]: expected one of speed, count, name, found unknown key 'sped'"
    )


def test_skipped_keys_and_unknown_sections_at_the_top_level() -> None:
    doc = {"run": {"speed": 1}, "name": "x"}
    assert read_table("d.toml", None, doc, FIELDS, DemoError, skip=("run",)) == {"name": "x"}
    err = _error({"foo": {"x": 1}}, section=None, known="the sections", unknown_tables=True)
    assert str(err) == "demo d.toml: [foo]: expected the sections, found unknown section [foo]"
    err = _error({"foo": {"x": 1}}, section=None, known="the keys")
    assert str(err) == "demo d.toml: foo: expected the keys, found unknown key 'foo'"


def test_sub_table() -> None:
    assert sub_table("d.toml", {}, "run", DemoError) == {}
    assert sub_table("d.toml", {"run": {"a": 1}}, "run", DemoError) == {"a": 1}
    with pytest.raises(DemoError, match=r"^demo d.toml: \[run\]: expected a table, found 3$"):
        sub_table("d.toml", {"run": 3}, "run", DemoError)
    with pytest.raises(DemoError, match=r"^demo d.toml: \[nodes.a\]: expected tables, found 3$"):
        sub_table("d.toml", {"a": 3}, "a", DemoError, expected="tables", section="nodes.a")


def test_a_checker_may_say_how_to_show_the_value() -> None:
    def odd(value: Any) -> int:
        raise BadValueError("an odd integer", found_text="an even one")

    with pytest.raises(DemoError, match=r"expected an odd integer, found an even one$"):
        read_table("d.toml", "run", {"n": 2}, {"n": odd}, DemoError)


@pytest.mark.parametrize(
    ("checker", "good", "bad", "words"),
    [
        (number(), [0, -1.5, 1e300], [True, "1", math.inf, math.nan], "a number"),
        (number(0.3, 2.0), [0.3, 2], [0.29, 2.01], "a number in [0.3, 2]"),
        (number(0.0, 1.0, lo_open=True, hi_open=True), [0.5], [0, 1], "a number in (0, 1)"),
        (number(0.0, 1.0), [1], [10**400, -(10**400)], "a number in [0, 1]"),  # JSON's huge ints
        (number(0.0, lo_open=True), [1e-9], [0, -1], "a number > 0"),
        (number(hi=1.0), [-5], [1.5], "a number <= 1"),
        (integer(), [-3, 0], [1.0, True], "an integer"),
        (integer(0), [0, 5], [-1, 0.0, False], "an integer >= 0"),
        (integer(1, 8, notation="lo..hi"), [1, 8], [0, 9], "an integer in 1..8"),
        (boolean, [True, False], [0, "true"], "true or false"),
        (text(), ["", "a"], [1, None], "a string"),
        (text(nonempty=True), ["a"], ["", "  "], "a non-empty string"),
        (text(nonempty=True, strip=False), ["  "], [""], "a non-empty string"),
        (text(nonempty=True, strip=False, expected="a path"), ["p"], ["", 3], "a path"),
        (choice(("a", "b")), ["a", "b"], ["c", 1, ["a"]], "one of 'a', 'b'"),
        (choice(("a", "b"), expected="'a' or 'b'"), ["a"], ["c"], "'a' or 'b'"),
        (
            list_of(integer(0), min_len=1, max_len=2, expected="1-2 counts"),
            [[0], [1, 2]],
            [[], [1, 2, 3], [-1], 1, (1,)],
            "1-2 counts",
        ),
    ],
)
def test_checkers(checker: Any, good: list[Any], bad: list[Any], words: str) -> None:
    for value in good:
        checker(value)
    for value in bad:
        with pytest.raises(BadValueError) as info:
            checker(value)
        assert info.value.expected == words, value


def test_list_of_gives_a_tuple_and_as_given_keeps_the_written_value() -> None:
    assert list_of(number(), expected="numbers")([1, 2.5]) == (1.0, 2.5)
    assert as_given(number(0.0))(3) == 3
    assert isinstance(as_given(number(0.0))(3), int)
    with pytest.raises(BadValueError, match="a number >= 0"):
        as_given(number(0.0))(-1)


def test_is_number_takes_ints_and_floats_but_not_bools() -> None:
    assert all(is_number(v) for v in (1, -0.5, math.nan, 10**400))
    assert not any(is_number(v) for v in (True, "1", None))
