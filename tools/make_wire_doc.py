"""Write the generated parts of docs/wire.md from hil's one definition of each thing.

docs/wire.md is the wire contract a third party builds a node from. Its prose is
written by hand; the parts that restate a definition are written here, between
``<!-- BEGIN GENERATED: NAME -->`` and ``<!-- END GENERATED: NAME -->``, from:

* ``topics``: `hil.topics`, `hil.node_specs.topic_owners` (who publishes each topic)
  and `hil.bus.keys.topic_key` (its data key on domain 0, with the RIHS01 hash);
* ``messages``: the typestore (`hil.msgs`: hil's ``.msg`` files and rosbags' Jazzy
  store): per type, its RIHS01 hash, constants and fields with types in order (the
  CDR order), and for hil's own types the comment above each field in its ``.msg``;
* ``attachment``: `hil.bus.attachment` (sizes and the GID length byte);
* ``liveliness``: `hil.bus.keys.node_token` / `entity_token` (a real token of each
  kind, every part shown) and `hil.bus.keys.DEFAULT_QOS`;
* ``qos``: `hil.node_specs.congestion_table` (each node's congestion control per
  topic it publishes, live and in lockstep);
* ``gate``: `hil.bus.command_gate.REASONS`, in the order they are checked, each with
  the words of that module's docstring.

tests/test_wire_doc.py regenerates the page into a temporary file and compares it
with the committed one: after changing a definition, run
``python tools/make_wire_doc.py`` and commit docs/wire.md.

Usage:
    python tools/make_wire_doc.py [--out PATH]   # default: docs/wire.md in place
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "wire.md"
DEFINITIONS = ROOT / "hil" / "msgs" / "definitions"

_BLOCK = re.compile(
    r"(<!-- BEGIN GENERATED: (?P<name>[a-z]+) -->\n).*?(<!-- END GENERATED: (?P=name) -->)",
    re.S,
)
_FIELD = re.compile(r"^([A-Za-z0-9_/]+(?:\[\d*\])?)\s+([a-z][a-z0-9_]*)\s*$")
#: An example Zenoh session id (a token's ``<zid>``: the session's id as hex text).
EXAMPLE_ZID = "1f2e3d4c5b6a79881f2e3d4c5b6a7988"


def _run_topics() -> dict[str, str]:
    """Every topic on the wire and its type: the pipeline's, then the run's own."""
    from hil_adapters.common import TOUCHDOWN_TYPE

    from hil import topics
    from hil.bus.clock import ACK_TYPE, CLOCK_TYPE

    run = {topics.CLOCK: CLOCK_TYPE, topics.CLOCK_ACK: ACK_TYPE, topics.TOUCHDOWN: TOUCHDOWN_TYPE}
    return {**topics.TOPIC_TYPES, **run}


def topics_block() -> str:
    """The topics table: type, publishers (by role) and the data key on domain 0."""
    from hil.bus.keys import topic_key
    from hil.node_specs import NODE_SPECS

    rows = ["| topic | type | published by | data key (domain 0) |", "| --- | --- | --- | --- |"]
    for topic, typename in _run_topics().items():
        nodes = [s.name for s in NODE_SPECS.values() if topic in s.publishes]
        rows.append(
            f"| `{topic}` | `{typename}` | {', '.join(f'`{n}`' for n in nodes) or '-'} | "
            f"`{topic_key(topic, typename)}` |"
        )
    return "\n".join(rows) + "\n"


def _type_text(node: Any) -> str:
    """A field's type as a ``.msg`` writes it (``float64``, ``uint8[]``, ``float64[9]``)."""
    from rosbags.interfaces import Nodetype

    kind, detail = node
    if kind == Nodetype.BASE:
        name, bound = detail
        return f"{name}<={bound}" if bound else str(name)
    if kind == Nodetype.NAME:
        return str(detail)
    inner, length = detail
    size = str(length) if kind == Nodetype.ARRAY else ""
    return f"{_type_text(inner)}[{size}]"


def _named_types(typename: str) -> list[str]:
    """``typename`` and every message type inside it, depth first, each once."""
    from rosbags.interfaces import Nodetype

    from hil.msgs import get_typestore

    store = get_typestore()
    seen: list[str] = []

    def walk(name: str) -> None:
        if name in seen:
            return
        seen.append(name)
        for _, node in store.fielddefs[name][1]:
            kind, detail = node
            while kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                inner: Any = detail
                (kind, detail), _ = inner
            if kind == Nodetype.NAME:
                walk(str(detail))

    walk(typename)
    return seen


def _comments(typename: str) -> dict[str, str]:
    """Field -> the comment lines right above it in hil's own ``.msg`` (empty: none)."""
    package, _, name = typename.split("/")
    path = DEFINITIONS / package / "msg" / f"{name}.msg"
    if not path.is_file():
        return {}
    found: dict[str, str] = {}
    above: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped.startswith("#"):
            above.append(stripped.lstrip("#").strip())
            continue
        match = _FIELD.match(stripped)
        if match:
            found[match.group(2)] = " ".join(above)
        above = []  # a comment describes only the line right below it
    return found


def messages_block() -> str:
    """Per type on the wire (and each type inside one): hash, constants, fields in order."""
    from hil.msgs import dds_type_name, get_typestore, rihs01

    store = get_typestore()
    order: list[str] = []
    for typename in _run_topics().values():
        order += [t for t in _named_types(typename) if t not in order]
    parts = []
    for typename in order:
        consts, fields = store.fielddefs[typename]
        notes = _comments(typename)
        lines = [f"### `{typename}`", ""]
        lines.append(f"DDS name `{dds_type_name(typename)}`, type hash `{rihs01(typename)}`.")
        lines.append("")
        if consts:
            values = ", ".join(f"`{n}` = {v!r} ({t})" for n, t, v in consts)
            lines += [f"Constants: {values}.", ""]
        lines += ["| # | field | type | meaning |", "| --- | --- | --- | --- |"]
        for i, (field, node) in enumerate(fields, 1):
            lines.append(f"| {i} | `{field}` | `{_type_text(node)}` | {notes.get(field, '')} |")
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def attachment_block() -> str:
    """The attachment's byte layout from `hil.bus.attachment`, and a real example."""
    from hil.bus.attachment import ATTACHMENT_SIZE, GID_SIZE, encode_attachment

    example = encode_attachment(1, 1_700_000_000_123_456_789, bytes(range(GID_SIZE)))
    rows = [
        "| offset | size | field | encoding |",
        "| --- | --- | --- | --- |",
        "| 0 | 8 | sequence number | int64, little endian; 1 for a publisher's first sample |",
        "| 8 | 8 | source timestamp, ns | int64, little endian; the host's real-time clock |",
        f"| 16 | 1 | the GID's length | one byte, `{GID_SIZE:#04x}` (LEB128 of {GID_SIZE}) |",
        f"| 17 | {GID_SIZE} | the publisher GID | {GID_SIZE} bytes, as they are |",
        "",
        f"{ATTACHMENT_SIZE} bytes in all. Sequence 1, timestamp 1700000000123456789 and the",
        f"GID `00 01 ... 0f` give `{example.hex(' ')}`.",
    ]
    return "\n".join(rows) + "\n"


def liveliness_block() -> str:
    """A node token and a publisher token, whole, and what each part is."""
    from hil import topics
    from hil.bus.keys import DEFAULT_QOS, entity_token, node_token

    node = node_token(EXAMPLE_ZID, "jetson_runner")
    typename = topics.TOPIC_TYPES[topics.FLIGHT_CONTROL]
    entity = entity_token("MP", EXAMPLE_ZID, "jetson_runner", topics.FLIGHT_CONTROL, typename)
    parts = entity.split("/")
    words = [
        "the admin space of every rmw_zenoh token",
        "the ROS domain id",
        "the Zenoh session id, as hex text",
        "the node's number in its session",
        "the entity's number in its session (the node's own for `NN`)",
        "the kind: `NN` node, `MP` publisher, `MS` subscription, `SS` service, `SC` client",
        "the enclave, mangled (`/` is `%`): `%` when none",
        "the namespace, mangled: `%` for the root",
        "the node name",
        "the topic, mangled (entities only)",
        "the DDS type name (entities only)",
        "the type hash (entities only)",
        f"the QoS (entities only): `{DEFAULT_QOS}` is rmw_zenoh's default profile",
    ]
    rows = [
        f"A node: `{node}`",
        "",
        f"Its publisher on `{topics.FLIGHT_CONTROL}`:",
        "",
        f"`{entity}`",
        "",
        "| part | value | meaning |",
        "| --- | --- | --- |",
    ]
    rows += [f"| {i} | `{p}` | {w} |" for i, (p, w) in enumerate(zip(parts, words, strict=True))]
    return "\n".join(rows) + "\n"


def gate_block() -> str:
    """The gate's reasons, in the order they are checked, in its docstring's words."""
    from hil.bus import command_gate

    doc = command_gate.__doc__ or ""
    rows = ["| reason | refused when |", "| --- | --- |"]
    for reason in command_gate.REASONS:
        match = re.search(rf"^``{reason}``\n((?:    .*\n?)+)", doc, re.M)
        if match is None:
            raise SystemExit(f"hil/bus/command_gate.py's docstring does not describe {reason!r}")
        words = " ".join(line.strip() for line in match.group(1).splitlines())
        words = words.replace("``", "`")  # reST literals to Markdown
        rows.append(f"| `{reason}` | {words.replace('|', '/')} |")
    return "\n".join(rows) + "\n"


def qos_block() -> str:
    """Each node's congestion control per topic it publishes, live and in lockstep."""
    from hil.node_specs import congestion_table

    rows = ["| node | topic | live | lockstep |", "| --- | --- | --- | --- |"]
    for node, topic, live, lockstep in congestion_table():
        rows.append(f"| `{node}` | `{topic}` | {live.upper()} | {lockstep.upper()} |")
    return "\n".join(rows) + "\n"


BLOCKS: dict[str, Callable[[], str]] = {
    "topics": topics_block,
    "messages": messages_block,
    "attachment": attachment_block,
    "liveliness": liveliness_block,
    "qos": qos_block,
    "gate": gate_block,
}


def render(page: str) -> str:
    """The page with every generated block written afresh.

    Raises:
        SystemExit: A block is missing from the page or names no generator.
    """
    names = [m.group("name") for m in _BLOCK.finditer(page)]
    if sorted(names) != sorted(BLOCKS):
        raise SystemExit(f"docs/wire.md has blocks {names}, expected {list(BLOCKS)}")
    return _BLOCK.sub(lambda m: m.group(1) + BLOCKS[m.group("name")]() + m.group(3), page)


def main(argv: list[str] | None = None) -> int:
    """Rewrite docs/wire.md's generated parts (or write the page to ``--out``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", type=Path, default=PAGE, help="where to write (docs/wire.md)")
    args = parser.parse_args(argv)
    args.out.write_text(render(PAGE.read_text(encoding="utf-8")), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
