"""Format detection: which kind of log a path holds, from its bytes, not its name.

An MCAP file and a ROS 1 bag are known by their magic, a ROS 2 bag folder by its
``metadata.yaml`` (whose ``storage_identifier`` says sqlite3 or mcap).
"""

from __future__ import annotations

import re
from pathlib import Path

from hil.log.errors import NotALogError

__all__ = [
    "MCAP_MAGIC",
    "ROSBAG1_MAGIC",
    "SQLITE_MAGIC",
    "detect_format",
    "storage_identifier",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_STORAGE = re.compile(r"^\s*storage_identifier:\s*['\"]?(\w+)", re.MULTILINE)


def storage_identifier(metadata: str) -> str:
    """Return a ROS 2 bag's storage plugin name from its ``metadata.yaml`` text.

    Args:
        metadata: The text of ``metadata.yaml``.

    Returns:
        Its ``storage_identifier`` (``sqlite3`` where it names none).
    """
    match = _STORAGE.search(metadata)
    return match[1] if match else "sqlite3"


def detect_format(path: str | Path) -> str:
    """Return which of `hil.log.FORMATS` the path holds.

    Args:
        path: An MCAP file, a ``.bag`` file or a ROS 2 bag folder (or its
            ``metadata.yaml``).

    Returns:
        The format.

    Raises:
        NotALogError: It is none of them (missing, empty, text, ...).
    """
    p = Path(path)
    if p.name == "metadata.yaml" and p.is_file():
        p = p.parent
    if p.is_dir():
        meta = p / "metadata.yaml"
        if not meta.is_file():
            raise NotALogError(str(path), "a folder without metadata.yaml")
        storage = storage_identifier(meta.read_text(encoding="utf-8", errors="replace"))
        if storage not in ("sqlite3", "mcap"):
            raise NotALogError(str(path), f"a ROS 2 bag with storage {storage!r}")
        return f"rosbag2-{storage}"
    if not p.exists():
        raise NotALogError(str(path), "no such file or folder")
    with p.open("rb") as f:
        head = f.read(16)
    if not head:
        raise NotALogError(str(path), "an empty file")
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ROSBAG1_MAGIC[: len(head)]) and len(head) >= len(ROSBAG1_MAGIC):
        return "rosbag1"
    if head.startswith(SQLITE_MAGIC):
        raise NotALogError(
            str(path), "an SQLite file; open the ROS 2 bag folder that holds it instead"
        )
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        raise NotALogError(str(path), f"{len(head)} bytes, too short for the MCAP magic")
    return _not_a_log(path, head)


def _not_a_log(path: str | Path, head: bytes) -> str:
    try:
        head.decode("ascii")
        what = "a text file"
    except UnicodeDecodeError:
        what = f"unknown bytes {head[:8].hex(' ')}"
    raise NotALogError(str(path), what)
