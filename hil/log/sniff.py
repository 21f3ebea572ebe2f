"""The bytes that tell logs apart: each file format's magic, a ROS 2 bag's storage.

An MCAP file and a ROS 1 bag are known by their magic, a ROS 2 bag folder by its
``metadata.yaml`` (whose ``storage_identifier`` says sqlite3 or mcap). Which
format has which is `hil.log.formats`; this module depends on nothing of the
readers, so that the scanner, the readers and the table can all import it.
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = [
    "HEAD_SIZE",
    "MCAP_MAGIC",
    "METADATA_FILE",
    "ROSBAG1_MAGIC",
    "SQLITE_MAGIC",
    "log_root",
    "read_head",
    "storage_identifier",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

#: Bytes read from the start of a file to know it: the longest magic.
HEAD_SIZE = max(len(MCAP_MAGIC), len(ROSBAG1_MAGIC), len(SQLITE_MAGIC))

#: A ROS 2 bag folder's description, which names its storage.
METADATA_FILE = "metadata.yaml"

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


def log_root(path: str | Path) -> Path:
    """The log a path names: a ROS 2 bag's ``metadata.yaml`` names its folder."""
    p = Path(path)
    if p.name == METADATA_FILE and p.is_file():
        return p.parent
    return p


def read_head(path: Path) -> bytes:
    """The first `HEAD_SIZE` bytes of a file (fewer for a shorter one)."""
    with path.open("rb") as f:
        return f.read(HEAD_SIZE)
