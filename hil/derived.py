"""Read-only tables rebuilt from their source at every use (`derived`).

A module that keeps a table by name (``HEARTBEATS = derived(heartbeats)``) sees a
later change of its source, e.g. a node registered at run time into the node
catalog (`hil.node_specs`), without a copy to keep in step.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import TypeVar, overload

__all__ = ["derived", "derived_sequence"]

K = TypeVar("K")
V = TypeVar("V")


class _View(Mapping[K, V]):
    """A read-only mapping rebuilt from its source at every use (`derived`)."""

    def __init__(self, build: Callable[[], Mapping[K, V]]) -> None:
        self._build = build

    def __getitem__(self, key: K) -> V:
        return self._build()[key]

    def __iter__(self) -> Iterator[K]:
        return iter(dict(self._build()))

    def __len__(self) -> int:
        return len(self._build())

    def __repr__(self) -> str:
        return repr(dict(self._build()))


class _SeqView(Sequence[V]):
    """A read-only sequence rebuilt from its source at every use (`derived`)."""

    def __init__(self, build: Callable[[], Sequence[V]]) -> None:
        self._build = build

    @overload
    def __getitem__(self, index: int) -> V: ...
    @overload
    def __getitem__(self, index: slice) -> Sequence[V]: ...
    def __getitem__(self, index: int | slice) -> V | Sequence[V]:
        return self._build()[index]

    def __len__(self) -> int:
        return len(self._build())

    def __eq__(self, other: object) -> bool:
        return tuple(self._build()) == (tuple(other) if isinstance(other, Sequence) else other)

    def __hash__(self) -> int:
        return hash(tuple(self._build()))

    def __repr__(self) -> str:
        return repr(tuple(self._build()))


def derived(build: Callable[[], Mapping[K, V]]) -> Mapping[K, V]:
    """A table that other modules keep by name, always equal to ``build()``.

    Args:
        build: The table's source, e.g. one of `hil.node_specs`'s derivations
            (`hil.node_specs.launch_names`, `hil.node_specs.heartbeats`...).

    Returns:
        A read-only view: what its source holds at each use (a node registered
        later is in the catalog's).
    """
    return _View(build)


def derived_sequence(build: Callable[[], Sequence[V]]) -> Sequence[V]:
    """`derived` for a sequence (`hil.node_specs.roles`)."""
    return _SeqView(build)
