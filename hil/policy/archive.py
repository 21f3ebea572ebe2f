"""The policy archive: the container of every hil policy file (``.npz``).

A hil policy file is a numpy ``.npz`` archive (read with ``allow_pickle=False``, so
loading one never runs code) holding:

``format``
    The string ``hil-policy``.
``version``
    ``1``.
``kind``
    ``float`` (`hil.policy.policyfile`: layers ``w0, b0, w1, b1, ...`` in float32,
    ``y = x @ W + b``, Swish between layers) or ``int8`` (`hil.policy.quantized_file`).
``meta``
    A JSON object: ``name``, ``observation`` (``paper`` / ``extended``) and free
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

from hil.policy.errors import PolicyFileError
from hil.policy.network import OBSERVATION_KINDS

__all__ = ["FORMAT", "VERSION", "PolicyArchive", "read_archive", "write_archive"]

FORMAT = "hil-policy"
VERSION = 1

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
    if version is None or version.shape != () or int(version) != VERSION:
        raise PolicyFileError(
            source, "version", str(VERSION), None if version is None else version.tolist()
        )
    kind = str(arrays.pop("kind", ""))
    try:
        meta = json.loads(str(arrays.pop("meta", "")))
    except json.JSONDecodeError:
        meta = None
    if not isinstance(meta, dict):
        raise PolicyFileError(source, "meta", "a JSON object", None, found_text="not JSON")
    observation = meta.get("observation")
    if observation not in OBSERVATION_KINDS:
        raise PolicyFileError(
            source, "meta.observation", " or ".join(OBSERVATION_KINDS), observation
        )
    return kind, (arrays, meta)
