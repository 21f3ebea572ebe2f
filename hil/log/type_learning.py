"""Message types from a log's own definitions: learn the ones hil lacks, check the rest.

Types a log carries that hil's typestore lacks are registered into it (process
wide) from the log's own definitions: the MCAP schema text, the bag connection's
message definition. Types hil already knows are decoded with hil's definition; an
MCAP or ROS 2 schema that defines them differently is a ``schema-mismatch``
problem and its messages are skipped rather than decoded wrongly.
"""

from __future__ import annotations

import threading
from typing import Any

from hil.msgs.typestore import get_typestore, has_type

__all__ = ["learn_type"]

_REGISTER_LOCK = threading.Lock()
_SEPARATOR = "=" * 80 + "\n"


def _parse_definitions(text: str, typename: str, fmt: str) -> dict[str, Any]:
    """Parse a ``.msg`` (concatenated, rosbag2 style) or IDL definition."""
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    if fmt == "msg":
        return dict(get_types_from_msg(text, typename))
    types: dict[str, Any] = {}
    if text.startswith(f"{_SEPARATOR}IDL: "):
        for part in text.split(_SEPARATOR)[1:]:
            _, idl = part.split("\n", 1)
            types.update(get_types_from_idl(idl))
    else:
        types.update(get_types_from_idl(text))
    return types


def learn_type(typename: str, text: str, fmt: str, *, compare: bool) -> tuple[str, str] | None:
    """Make ``typename`` decodable, registering it from the log's definition.

    Args:
        typename: The type the log names.
        text: The log's definition of it (may be empty).
        fmt: ``msg`` or ``idl``.
        compare: Check that a type hil knows has the same fields in the log
            (not for ROS 1, whose standard types differ from ROS 2's by design).

    Returns:
        None when the type is usable, else ``(problem kind, reason)``.
    """
    known = has_type(typename)
    if known and not (compare and text):
        return None
    if not text:
        return ("unknown-schema", f"type {typename} is not known to hil and has no definition")
    try:
        types = _parse_definitions(text, typename, fmt)
    except Exception as exc:  # untrusted text: any parser failure means unusable
        if known:
            return None  # nothing to compare against; hil's definition decides
        return ("unknown-schema", f"the definition of {typename} does not parse: {exc}")
    store = get_typestore()
    if known:
        mine = store.fielddefs[typename]
        theirs = types.get(typename)
        if theirs is not None and _fields_of(theirs) != _fields_of(mine):
            return (
                "schema-mismatch",
                f"the log defines {typename} with other fields than hil does",
            )
        return None
    with _REGISTER_LOCK:
        missing = {k: v for k, v in types.items() if k not in store.fielddefs}
        try:
            store.register(missing)
        except Exception as exc:  # a conflicting or broken definition
            return ("unknown-schema", f"cannot register {typename}: {exc}")
    if not has_type(typename):
        return ("unknown-schema", f"the definition does not define {typename}")
    return None


def _fields_of(fielddef: Any) -> Any:
    """Return a type's fields (names and types), without constants, for comparison."""
    return tuple((name, repr(desc)) for name, desc in fielddef[1])
