"""What each branch's values 1 and 2 mean, and networks that number them otherwise.

hil's `Action` numbers the branches as the paper's published network does
(docs/architecture.md §5): yaw 1 right, 2 left; altitude 1 up, 2 down; forward 1
forward, 2 back; side 1 right, 2 left. A network trained with another numbering
keeps its weights and says so: an ONNX file in its sidecar (`hil.policy.onnx_sidecar`),
a hil policy file in its ``meta.branches`` (`hil.policy.archive`). Policy files of
format version 1 were written when hil numbered yaw and side the other way round
(1 left, 2 right), and are read with `LEGACY_WORDS`.

`Relabelled` wraps such a network so that it answers in hil's numbering; it maps the
network's arg-max, so its decisions are exactly the network's own (ties included).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from hil.core.command import Action
from hil.policy.protocol import Policy, PolicyWrapper

__all__ = [
    "BRANCH_WORDS",
    "DEFAULT_ORDER",
    "IDENTITY",
    "LEGACY_WORDS",
    "Meanings",
    "Relabelled",
    "meanings_of",
    "relabel",
    "value_table",
]

#: The four branches in `Action` field order.
DEFAULT_ORDER: tuple[str, ...] = ("yaw", "altitude", "forward", "side")
#: Per branch, the word for `Action` value 0, 1 and 2 (the published network's).
BRANCH_WORDS: dict[str, tuple[str, str, str]] = {
    "yaw": ("none", "right", "left"),
    "altitude": ("none", "up", "down"),
    "forward": ("none", "forward", "back"),
    "side": ("none", "right", "left"),
}
#: The numbering of hil policy files of format version 1 (yaw and side 1 left).
LEGACY_WORDS: dict[str, tuple[str, str, str]] = {
    **BRANCH_WORDS,
    "yaw": ("none", "left", "right"),
    "side": ("none", "left", "right"),
}

#: Per branch (`DEFAULT_ORDER`), the words of a network's output index 0, 1, 2.
Meanings = tuple[tuple[str, ...], ...]


def meanings_of(words: Mapping[str, Sequence[str]]) -> Meanings:
    """Per branch in `DEFAULT_ORDER`, the words of index 0, 1, 2 (missing: hil's own).

    Raises:
        ValueError: A list is not a permutation of its branch's three words.
    """
    out = []
    for branch in DEFAULT_ORDER:
        given = tuple(words.get(branch, BRANCH_WORDS[branch]))
        if sorted(given) != sorted(BRANCH_WORDS[branch]):
            raise ValueError(f"{branch}={list(given)!r}, expected a permutation of the words")
        out.append(given)
    return tuple(out)


#: hil's own numbering as `Meanings`.
IDENTITY: Meanings = meanings_of({})


def value_table(meanings: Meanings) -> tuple[tuple[int, int, int], ...]:
    """Per branch: the `Action` value that the network's index 0, 1, 2 stands for."""
    table = []
    for branch, words in zip(DEFAULT_ORDER, meanings, strict=True):
        values = tuple(BRANCH_WORDS[branch].index(w) for w in words)
        table.append((values[0], values[1], values[2]))
    return tuple(table)


def relabel(action: Action, table: Sequence[tuple[int, int, int]]) -> Action:
    """Read a network's choices (an `Action` of its own indices) in hil's numbering."""
    yaw, altitude, forward, side = (
        row[value] for row, value in zip(table, action.as_tuple(), strict=True)
    )
    return Action(yaw, altitude, forward, side)


@dataclass(frozen=True, slots=True)
class Relabelled(PolicyWrapper):
    """A network policy whose branch numbering differs from hil's.

    Attributes:
        policy: The network, answering in its own numbering.
        meanings: Its words per branch (`meanings_of`).
    """

    policy: Policy
    meanings: Meanings
    _table: tuple[tuple[int, int, int], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_table", value_table(self.meanings))

    def act(self, observation: Sequence[float]) -> Action:
        """The network's choice, in hil's numbering."""
        return relabel(self.policy.act(observation), self._table)
