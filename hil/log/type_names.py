"""ROS 2 type names for what a log carries: ROS 1 names mapped, invalid names mended.

A ROS 1 bag names its types the ROS 1 way, and some of those names are not valid
ROS 2 interface names (``tf/tfMessage``: a message name must be CamelCase, rosidl's
``VALID_MESSAGE_NAME_PATTERN``) or have a ROS 2 equivalent under another package.
ROS 2 tools reject an MCAP whose schema is named ``tf/msg/tfMessage``
(``mcap-ros2-support`` raises ``InvalidResourceName``), so a conversion into a ROS 2
format (MCAP, ROS 2 bag) names every type the ROS 2 way (`plan_names`):

1. a type in `ROS1_TO_ROS2` whose ROS 2 equivalent has the same wire format (the
   same fields, recursively) takes the equivalent's name: ``tf/msg/tfMessage``
   becomes ``tf2_msgs/msg/TFMessage`` (the rename rosbags' own converter makes,
   ``STATIC_MSGTYPE_RENAMES``); the CDR bytes are unchanged;
2. any other type whose name is valid keeps it;
3. a type whose name is invalid, and that has no equivalent, keeps its own
   definition under the nearest valid name (`valid_name`: ``my_pkg/msg/fooBar`` →
   ``my_pkg/msg/FooBar``), registered in the typestore; the conversion report says
   so and an MCAP channel keeps the original name in its ``original_type`` metadata.

A type whose name is valid but that refers to a renamed type cannot be renamed
without redefining it under its own name; it is kept, and said so.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hil.msgs.typestore import get_typestore

__all__ = ["ROS1_TO_ROS2", "TypeNaming", "is_ros2_name", "plan_names", "valid_name"]

#: ROS 1 types whose ROS 2 equivalent lives under another name.
ROS1_TO_ROS2: dict[str, str] = {
    "tf/msg/tfMessage": "tf2_msgs/msg/TFMessage",
}

# rosidl's patterns (rosidl_adapter/parser.py), as mcap-ros2-support applies them.
_PACKAGE = re.compile(r"^(?!.*__)(?!.*_$)[a-z][a-z0-9_]*$")
_MESSAGE = re.compile(r"^[A-Z][A-Za-z0-9]*$")
_LOCK = threading.Lock()


def is_ros2_name(typename: str) -> bool:
    """Whether ``typename`` is a valid ROS 2 message name, ``package/msg/Name``."""
    parts = typename.split("/")
    return (
        len(parts) == 3
        and parts[1] == "msg"
        and bool(_PACKAGE.match(parts[0]))
        and bool(_MESSAGE.match(parts[2]))
    )


def valid_name(typename: str) -> str:
    """The nearest valid ROS 2 name: the package lower-cased, the name in CamelCase.

    Example: ``My-Pkg/msg/foo_bar`` gives ``my_pkg/msg/FooBar``.
    """
    parts = typename.split("/")
    package, name = (parts[0], parts[-1]) if len(parts) >= 2 else ("unknown", typename)
    package = re.sub(r"[^a-z0-9]+", "_", package.lower()).strip("_")
    package = re.sub(r"_+", "_", package)
    if not package or not package[0].isalpha():
        package = f"pkg_{package}".rstrip("_")
    words = [w for w in re.split(r"[^A-Za-z0-9]+", name) if w]
    name = "".join(w[0].upper() + w[1:] for w in words) or "Message"
    if not name[0].isalpha():
        name = f"Msg{name}"
    return f"{package}/msg/{name}"


@dataclass(frozen=True)
class TypeNaming:
    """What a conversion names each type, and what it says about it.

    Attributes:
        names: The log's type → the name written.
        notes: One line per type that was renamed or kept against the rules.
    """

    names: dict[str, str]
    notes: tuple[str, ...]

    def name_of(self, typename: str) -> str:
        """The name to write for a type of the log."""
        return self.names.get(typename, typename)


def _refs(fielddef: Any) -> list[str]:
    """The type names a definition's fields refer to."""
    from rosbags.interfaces import Nodetype

    out = []
    for _, desc in fielddef[1]:
        sub = desc[1][0] if desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE) else desc
        if sub[0] == Nodetype.NAME:
            out.append(str(sub[1]))
    return out


def _same_wire(a: str, b: str, store: Any) -> bool:
    """Whether two types serialize alike: the same fields, recursively."""
    if a == b:
        return True
    if a not in store.fielddefs or b not in store.fielddefs:
        return False
    fa, fb = store.fielddefs[a][1], store.fielddefs[b][1]
    if len(fa) != len(fb):
        return False
    for (_, da), (_, db) in zip(fa, fb, strict=True):
        if da[0] != db[0]:
            return False
    ra, rb = _refs(store.fielddefs[a]), _refs(store.fielddefs[b])
    if len(ra) != len(rb) or not all(_same_wire(x, y, store) for x, y in zip(ra, rb, strict=True)):
        return False
    # Apart from the type names they refer to, the fields must be identical.
    return _shape(fa) == _shape(fb)


def _shape(fields: Any) -> list[str]:
    """The fields with referenced type names blanked (their sameness is checked apart)."""
    return [re.sub(r"'[a-z][A-Za-z0-9_]*/msg/[A-Za-z0-9_]+'", "T", repr(d)) for _, d in fields]


def _closure(typename: str, store: Any) -> list[str]:
    """``typename`` and every type it refers to, depth first, each once."""
    seen: list[str] = []

    def visit(name: str) -> None:
        if name in seen or name not in store.fielddefs:
            return
        seen.append(name)
        for ref in _refs(store.fielddefs[name]):
            visit(ref)

    visit(typename)
    return seen


def _renamed_def(fielddef: Any, names: Mapping[str, str]) -> Any:
    """A definition with its referenced types renamed."""
    from rosbags.interfaces import Nodetype

    consts, fields = fielddef
    out = []
    for fname, desc in fields:
        if desc[0] == Nodetype.NAME and desc[1] in names:
            desc = (Nodetype.NAME, names[desc[1]])
        elif desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub, size = desc[1]
            if sub[0] == Nodetype.NAME and sub[1] in names:
                desc = (desc[0], ((Nodetype.NAME, names[sub[1]]), size))
        out.append((fname, desc))
    return (consts, out)


def plan_names(types: Mapping[str, str]) -> TypeNaming:
    """Decide the ROS 2 name of every type of a log (see the module's rules).

    Types renamed to a name the typestore lacks are registered under it.

    Args:
        types: Topic → the log's type name (readable types only).

    Returns:
        The names and the notes for the conversion report.
    """
    store = get_typestore()
    names: dict[str, str] = {}
    notes: list[str] = []
    every = sorted({n for t in set(types.values()) for n in _closure(t, store)})
    taken = set(store.fielddefs)
    for name in every:
        target = ROS1_TO_ROS2.get(name)
        if target is not None and target in store.fielddefs and _same_wire(name, target, store):
            names[name] = target
            notes.append(f"type {name} written as {target}, its ROS 2 equivalent")
        elif not is_ros2_name(name):
            new = base = valid_name(name)
            count = 1
            # Never another type's name; the same type learnt before keeps its name.
            while new in taken and not _same_wire(name, new, store):
                count += 1
                new = f"{base}{count}"
            names[name] = new
            taken.add(new)
    register: dict[str, Any] = {}
    for name in every:
        written = names.get(name)
        target = ROS1_TO_ROS2.get(name)
        if written is None:
            if any(r in names for r in _refs(store.fielddefs[name])):
                notes.append(
                    f"type {name} kept: it refers to renamed types, and ROS 2 tools may "
                    "not decode it"
                )
            elif target is not None:
                notes.append(f"type {name} kept: its ROS 2 equivalent {target} has other fields")
            continue
        if written == target:
            continue  # the ROS 2 equivalent, already known
        register[written] = _renamed_def(store.fielddefs[name], names)
        why = f" (its ROS 2 equivalent {target} has other fields)" if target else ""
        notes.append(
            f"type {name} has no ROS 2 equivalent{why}: kept, its own definition written as {new}"
        )
    if register:
        with _LOCK:
            store.register({k: v for k, v in register.items() if k not in store.fielddefs})
    return TypeNaming(names, tuple(notes))
