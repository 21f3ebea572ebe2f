"""ROS 1 message definitions as ROS 1 writes them: full texts, comments included.

A ROS 1 bag's connection record carries the type's ``message_definition``: the
text genmsg's ``compute_full_text`` makes, which ``rosbag check`` compares
(stripped) with the installed type's ``_full_text``; a text without its comments
is a "migration". `full_text` builds that text the same way: the type's own
``.msg`` text, then for each dependency (depth first, in field order, each
once) a line of 80 ``=``, ``MSG: package/Name`` and its text.

The texts come from, in this order:

* ROS 1 Noetic's standard packages (``hil/msgs/ros1/<pkg>/msg``, copied from a
  ROS 1 install by tools/make_ros1_msgs.py and checked against one by
  tests/ros1/test_ros1_definitions.py);
* hil's own definitions (``hil/msgs/definitions``: ``hil_msgs``,
  ``foxglove_msgs``), with ROS 2's ``builtin_interfaces/Time`` and ``Duration``
  written as ROS 1's ``time`` and ``duration``;
* for any other type (a field log's), the caller's ``own_text``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from importlib.resources import files

__all__ = ["SEPARATOR", "dependencies", "full_text", "own_text", "shipped_text"]

#: The line between a type's text and each dependency's (genmsg's).
SEPARATOR = "=" * 80

#: ROS 1's builtin field types: no dependency.
_BUILTINS = frozenset(
    {"bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32"}
    | {"int64", "uint64", "float32", "float64", "string", "time", "duration"}
)
_ROS2_BUILTIN_TYPES = {
    "builtin_interfaces/Time": "time",
    "builtin_interfaces/msg/Time": "time",
    "builtin_interfaces/Duration": "duration",
    "builtin_interfaces/msg/Duration": "duration",
}
_ROS2_TYPE = re.compile(r"^(\s*)(builtin_interfaces/(?:msg/)?(?:Time|Duration))(?=[\s\[])", re.M)


def _ros1_name(typename: str) -> str:
    """``pkg/msg/Name`` (ROS 2) or ``pkg/Name`` as ROS 1's ``pkg/Name``."""
    return typename.replace("/msg/", "/")


def _read(root: str, typename: str) -> str | None:
    package, _, name = _ros1_name(typename).partition("/")
    if not package or not name:
        return None
    path = files("hil.msgs").joinpath(root, package, "msg", f"{name}.msg")
    if not path.is_file():
        return None
    # Bytes as shipped: the text is compared exactly (a missing final newline too).
    return path.read_bytes().decode("utf-8")


@functools.cache
def shipped_text(typename: str) -> str | None:
    """The ``.msg`` text hil ships for a type (ROS 1 form), or None.

    Args:
        typename: ``pkg/Name`` or ``pkg/msg/Name``.

    Returns:
        Noetic's text for a standard type; hil's own definition (its ROS 2
        builtin types written as ROS 1's) for ``hil_msgs`` and ``foxglove_msgs``.
    """
    noetic = _read("ros1", typename)
    if noetic is not None:
        return noetic
    ours = _read("definitions", typename)
    if ours is None:
        return None
    return _ROS2_TYPE.sub(lambda m: m.group(1) + _ROS2_BUILTIN_TYPES[m.group(2)], ours)


def dependencies(text: str, package: str) -> list[str]:
    """The first-order dependencies of a ``.msg`` text, in field order (repeats kept).

    Args:
        text: The type's own text.
        package: Its package (a bare field type is in it).

    Returns:
        ``pkg/Name`` of each field whose type is a message (``Header`` is
        ``std_msgs/Header``).
    """
    found = []
    for line in text.splitlines():
        line = line.partition("#")[0].strip()
        if not line:
            continue
        fieldtype = line.split()[0]
        if "=" in line.split(None, 1)[-1] and fieldtype in _BUILTINS:
            continue  # a constant
        base = _ros1_name(fieldtype.partition("[")[0])
        if base in _BUILTINS:
            continue
        if base == "Header":
            base = "std_msgs/Header"
        elif "/" not in base:
            base = f"{package}/{base}"
        found.append(base)
    return found


def own_text(typename: str, fallback: Callable[[str], str]) -> str:
    """A type's own text: `shipped_text`, else ``fallback(pkg/Name)``."""
    name = _ros1_name(typename)
    text = shipped_text(name)
    return text if text is not None else fallback(name)


def full_text(typename: str, fallback: Callable[[str], str]) -> str:
    """The ``message_definition`` of a type as genmsg's ``compute_full_text`` writes it.

    Args:
        typename: ``pkg/Name`` or ``pkg/msg/Name``.
        fallback: The own text of a type hil ships no text for (``pkg/Name``).

    Returns:
        The full text (no final newline, as genmsg's).
    """
    name = _ros1_name(typename)
    texts: dict[str, str] = {}

    def text_of(t: str) -> str:
        if t not in texts:
            texts[t] = own_text(t, fallback)
        return texts[t]

    order: list[str] = []

    def walk(t: str) -> None:
        for dep in dependencies(text_of(t), t.partition("/")[0]):
            order.append(dep)
            walk(dep)

    walk(name)
    parts = [text_of(name) + "\n"]
    for dep in dict.fromkeys(order):
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text_of(dep)}\n")
    return "".join(parts)[:-1]
