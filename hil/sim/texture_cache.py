"""The ground textures' tiles kept on disk between processes: a fast start, the same pixels.

Building a ground's tile (`hil.sim.texture`) takes 0.3-2.5 s of CPU (noise, blurs, a
colour conversion of 2048 x 2048 texels), paid by every process that renders: each
``hil up`` camera node, each suite worker. The tile is a pure function of the ground,
the seed and the code that builds it, so its bytes are stored once and loaded after
(about 10 ms): the loaded tile is the built one byte for byte, and so is every frame.

The file's name carries a digest of what the bytes depend on: the ground, the seed,
the source text of `hil.sim.texture` and the numpy and OpenCV versions (their noise
and blur). A change to any of them names another file; a file that does not load (cut
short, another shape) is built again and replaced. Files are written to a temporary
name and renamed, so processes starting together never read half a file.

``HIL_CACHE_DIR`` names the folder (default ``$XDG_CACHE_HOME/hil``, else
``~/.cache/hil``); set to the empty string, nothing is read or written.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["cache_dir", "cached_tile", "tile_path"]

#: The environment variable that names the cache folder (empty: no cache).
CACHE_ENV = "HIL_CACHE_DIR"


def cache_dir() -> Path | None:
    """The cache folder, or None when ``HIL_CACHE_DIR`` is set empty."""
    given = os.environ.get(CACHE_ENV)
    if given is not None:
        return Path(given) if given else None
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "hil"


def tile_path(folder: Path, ground: str, seed: int, shape: tuple[int, ...], code: str) -> Path:
    """The file of one ground's tile in ``folder``; ``code``: the builder's source text."""
    versions = f"{np.__version__}|{cv2.__version__}"
    key = f"{ground}|{seed}|{shape}|{versions}|{code}"
    digest = hashlib.sha256(key.encode()).hexdigest()[:20]
    return folder / f"ground-{ground}-{seed}-{digest}.npy"


def cached_tile(
    ground: str,
    seed: int,
    shape: tuple[int, ...],
    code: str,
    build: Callable[[], NDArray[np.uint8]],
) -> NDArray[np.uint8]:
    """The tile from the cache, or ``build()`` (then stored for the next process).

    Args:
        ground: The ground type.
        seed: The texture seed.
        shape: The tile's shape (a file of another shape is rebuilt).
        code: The source text the tile's bytes depend on (`hil.sim.texture`'s).
        build: Builds the tile (uint8, ``shape``).

    Returns:
        The tile: loaded, or built.
    """
    folder = cache_dir()
    if folder is None:
        return build()
    path = tile_path(folder, ground, seed, shape, code)
    with contextlib.suppress(OSError, ValueError, EOFError):
        loaded = np.load(path, allow_pickle=False)
        if loaded.shape == shape and loaded.dtype == np.uint8:
            return np.ascontiguousarray(loaded)
    tile = build()
    # A cache that cannot be written (read-only home, full disk) costs only speed.
    with contextlib.suppress(OSError):
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=path.stem, suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                np.save(f, tile, allow_pickle=False)
            os.replace(tmp, path)
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
    return tile
