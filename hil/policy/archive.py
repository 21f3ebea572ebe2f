"""The policy archive: the container of every hil policy file (``.npz``).

A hil policy file is a numpy ``.npz`` archive (read with ``allow_pickle=False``, so
loading one never runs code) holding:

``format``
    The string ``hil-policy``.
``version``
    ``2``. Version 1 (hil 0.1) differs only in what a network's branch values mean
    when ``meta.branches`` is absent: 1 left and 2 right on yaw and side
    (`hil.policy.branch_words.LEGACY_WORDS`); both versions are read.
``kind``
    ``float`` (`hil.policy.policyfile`: layers ``w0, b0, w1, b1, ...`` in float32,
    ``y = x @ W + b``, Swish between layers) or ``int8`` (`hil.policy.quantized_file`).
``meta``
    A JSON object: ``name``, ``observation`` (``paper`` / ``extended``), optionally
    ``branches`` (per branch, the words of the network's output index 0, 1, 2, as in
    an ONNX sidecar's ``[branches]``; absent means hil's own numbering) and free
    provenance (the command and config that made it).

and the arrays of its kind. This module writes and opens the archive and checks its
header; each kind's module reads its arrays.
"""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.policy.branch_words import DEFAULT_ORDER, LEGACY_WORDS, Meanings, meanings_of
from hil.policy.errors import PolicyFileError
from hil.policy.network import OBSERVATION_KINDS

__all__ = [
    "FORMAT",
    "VERSION",
    "PolicyArchive",
    "archive_meanings",
    "branches_meta",
    "read_archive",
    "write_archive",
]

FORMAT = "hil-policy"
VERSION = 2
#: Versions `read_archive` reads.
READ_VERSIONS = (1, 2)

#: The archive's arrays by name, with its decoded ``meta``.
PolicyArchive = tuple[dict[str, NDArray[Any]], dict[str, Any]]


def write_archive(
    path: str | os.PathLike[str], kind: str, meta: dict[str, Any], arrays: dict[str, NDArray[Any]]
) -> None:
    """Write a policy archive (compressed npz), atomically.

    Args:
        path: Destination; ``.npz`` is the expected suffix.
        kind: ``float`` or ``int8``.
        meta: JSON-ready metadata (must hold ``observation``).
        arrays: The weights.
    """
    dest = Path(path)
    tmp = dest.with_name(dest.name + ".tmp")
    header: dict[str, Any] = {
        "format": np.array(FORMAT),
        "version": np.array(VERSION),
        "kind": np.array(kind),
        "meta": np.array(json.dumps(meta, sort_keys=True)),
    }
    with tmp.open("wb") as fh:
        entries: dict[str, Any] = {**header, **arrays}
        np.savez_compressed(fh, **entries)
    tmp.replace(dest)


def read_archive(path: str | os.PathLike[str]) -> tuple[str, PolicyArchive]:
    """Open a policy archive and check its header.

    Args:
        path: The file.

    Returns:
        ``(kind, (arrays, meta))``.

    Raises:
        PolicyFileError: Missing, not an npz, or not a hil policy.
    """
    source = os.fspath(path)
    try:
        with np.load(source, allow_pickle=False) as npz:
            arrays = {name: npz[name] for name in npz.files}
    except FileNotFoundError:
        raise PolicyFileError(
            source, "", "an existing file", None, found_text="no such file"
        ) from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise PolicyFileError(
            source,
            "",
            "a hil policy file (.npz) or an ONNX model (.onnx)",
            None,
            found_text=f"unreadable ({type(exc).__name__})",
        ) from None
    if str(arrays.pop("format", "")) != FORMAT:
        raise PolicyFileError(
            source, "format", f"'{FORMAT}'", None, found_text="no hil-policy header"
        )
    version = arrays.pop("version", None)
    if (
        version is None
        or version.shape != ()
        or version.dtype.kind not in "iu"
        or int(version) not in READ_VERSIONS
    ):
        raise PolicyFileError(
            source,
            "version",
            " or ".join(map(str, READ_VERSIONS)),
            None if version is None else version.tolist(),
        )
    kind = str(arrays.pop("kind", ""))
    try:
        meta = json.loads(str(arrays.pop("meta", "")))
    except (json.JSONDecodeError, RecursionError):  # not JSON, or nested past the stack
        meta = None
    if not isinstance(meta, dict):
        raise PolicyFileError(source, "meta", "a JSON object", None, found_text="not JSON")
    observation = meta.get("observation")
    if not isinstance(observation, str) or observation not in OBSERVATION_KINDS:
        raise PolicyFileError(
            source, "meta.observation", " or ".join(OBSERVATION_KINDS), observation
        )
    if int(version) == 1 and "branches" not in meta:
        meta["branches"] = branches_meta(meanings_of(LEGACY_WORDS))
    archive_meanings(source, meta)
    return kind, (arrays, meta)


def branches_meta(meanings: Meanings) -> dict[str, list[str]]:
    """``meta.branches`` for a network with these meanings (`meanings_of`)."""
    return {branch: list(words) for branch, words in zip(DEFAULT_ORDER, meanings, strict=True)}


def archive_meanings(source: str, meta: dict[str, Any]) -> Meanings:
    """The meanings of a network's branch indices, from its ``meta.branches``.

    Args:
        source: The file's name, for errors.
        meta: The archive's metadata.

    Returns:
        Per branch, the words of output index 0, 1, 2 (hil's own when absent).

    Raises:
        PolicyFileError: ``meta.branches`` is not a table of known branches, each
            a permutation of its three words.
    """
    table = meta.get("branches", {})
    expected = "per branch (yaw, altitude, forward, side) a permutation of its three words"
    if not isinstance(table, dict) or not set(table) <= set(DEFAULT_ORDER):
        raise PolicyFileError(source, "meta.branches", expected, table)
    for words in table.values():
        if not isinstance(words, list) or not all(isinstance(w, str) for w in words):
            raise PolicyFileError(source, "meta.branches", expected, table)
    try:
        return meanings_of(table)
    except ValueError:
        raise PolicyFileError(source, "meta.branches", expected, table) from None
