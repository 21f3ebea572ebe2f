"""hil.sim.texture_cache: a ground's tile loaded from disk is the built one, byte for byte."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hil.sim import texture
from hil.sim.texture_cache import CACHE_ENV, cache_dir, cached_tile, tile_path


def test_a_cached_ground_is_the_built_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    builder = texture._BUILDERS["sand"]
    built = builder(np.random.default_rng([77, texture.GROUNDS.index("sand")]), texture.TILE_TEXELS)
    texture.ground_texture.cache_clear()  # each call below goes to the disk cache
    first = texture.ground_texture("sand", 77)
    assert len(list(tmp_path.glob("ground-sand-77-*.npy"))) == 1
    texture.ground_texture.cache_clear()
    second = texture.ground_texture("sand", 77)  # loaded, not built
    texture.ground_texture.cache_clear()
    for level_a, level_b in zip(first.levels, second.levels, strict=True):
        assert np.array_equal(level_a, level_b)
        assert not level_b.flags.writeable
    assert np.array_equal(second.levels[0], built)


def _tile(value: int) -> np.ndarray:
    return np.full((4, 4, 3), value, np.uint8)


def test_a_bad_file_is_rebuilt_and_replaced(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    path = tile_path(tmp_path, "grass", 3, (4, 4, 3), "code")
    path.write_bytes(b"\x93NUMPY cut short")
    assert np.array_equal(cached_tile("grass", 3, (4, 4, 3), "code", lambda: _tile(9)), _tile(9))
    assert np.array_equal(np.load(path), _tile(9))
    # Another code text names another file: the old bytes are never read for it.
    assert tile_path(tmp_path, "grass", 3, (4, 4, 3), "code 2") != path
    got = cached_tile("grass", 3, (4, 4, 3), "code 2", lambda: _tile(5))
    assert np.array_equal(got, _tile(5))
    # A file of another shape is rebuilt rather than handed out.
    np.save(path, np.zeros((2, 2, 3), np.uint8))
    assert np.array_equal(cached_tile("grass", 3, (4, 4, 3), "code", lambda: _tile(7)), _tile(7))
    assert not list(tmp_path.glob("*.tmp"))


def test_empty_cache_dir_reads_and_writes_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(CACHE_ENV, "")
    monkeypatch.chdir(tmp_path)
    assert cache_dir() is None
    assert np.array_equal(cached_tile("grass", 1, (4, 4, 3), "c", lambda: _tile(1)), _tile(1))
    assert not list(tmp_path.iterdir())


def test_default_folder_follows_xdg(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CACHE_ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_dir() == tmp_path / "hil"


def test_an_unwritable_folder_costs_only_speed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "cache"))
    assert np.array_equal(cached_tile("grass", 1, (4, 4, 3), "c", lambda: _tile(2)), _tile(2))
