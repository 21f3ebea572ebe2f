"""Procedural, seeded, tileable ground textures with a mip pyramid.

A texture is a square BGR tile that repeats across the ground plane (it is periodic,
so ``cv2.BORDER_WRAP`` sampling has no seams). Level 0 has `BASE_TEXEL_M` metres per
texel; each further level halves the resolution after a Gaussian pre-filter, so the
renderer can pick the level whose texel matches the ground sample distance and high
altitudes do not alias. Every level is stored repeated up to `TILE_TEXELS` texels on a
side: `cv2.warpPerspective` is about twice as fast when most samples fall inside the
source image than when it has to wrap them (0.85 ms against 2.0 ms at 1280x720).

Every colour of ``grass``, ``asphalt`` and ``sand`` is built in HSV and kept far
from red (hue well away from 0/180 or a saturation too low to count), so those
grounds never look like the helipad target to a colour detector, whatever the
lighting. ``red-clay`` is the exception on purpose: a terracotta ground (hue 5-11,
saturation about 150) where colour alone cannot find the target.
"""

from __future__ import annotations

import functools
import inspect
import sys
from dataclasses import dataclass
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.sim.texture_cache import cached_tile

__all__ = [
    "BASE_TEXEL_M",
    "GROUNDS",
    "MIP_LEVELS",
    "TILE_TEXELS",
    "GroundTexture",
    "ground_texture",
]

#: Metres per texel at mip level 0 (5 mm: about 2 pixels per texel at 2 m altitude).
BASE_TEXEL_M = 0.005
#: Texels per side of the level-0 tile (a 10.24 m tile).
TILE_TEXELS = 2048
#: Number of mip levels (the coarsest has 16 cm texels: a 30 m oblique view needs ~10 cm).
MIP_LEVELS = 6
#: The ground types a scenario may name. New ones go at the end: the index seeds
#: each texture's generator, so the others stay byte-identical.
GROUNDS = ("asphalt", "grass", "sand", "red-clay")

F32 = NDArray[np.float32]
U8 = NDArray[np.uint8]


@dataclass(frozen=True, slots=True)
class GroundTexture:
    """A tileable ground texture and its mip pyramid.

    Attributes:
        ground: The ground type (one of `GROUNDS`).
        levels: Mip levels, level 0 first. Level k has ``BASE_TEXEL_M * 2**k`` metres
            per texel and a period of ``TILE_TEXELS / 2**k`` texels, repeated to a
            (TILE_TEXELS, TILE_TEXELS, 3) BGR image. Read-only.
        tile_m: The period in metres (the same at every level).
    """

    ground: str
    levels: tuple[U8, ...]
    tile_m: float

    def texel_m(self, level: int) -> float:
        """Metres per texel at a level."""
        return BASE_TEXEL_M * (1 << level)


def _wrap_blur(img: F32, sigma: float) -> F32:
    """Gaussian blur of a periodic image (OpenCV filters have no wrap border)."""
    pad = int(np.ceil(3.0 * sigma)) + 1
    padded = np.pad(img, ((pad, pad), (pad, pad)), mode="wrap")
    return cast(F32, cv2.GaussianBlur(padded, (0, 0), sigma)[pad:-pad, pad:-pad])


def _wrap_upsample(img: F32, factor: int) -> F32:
    """Upsample a periodic image by an integer factor (bicubic, seamless)."""
    pad = 2
    padded = np.pad(img, pad, mode="wrap")
    up = cv2.resize(
        padded, (padded.shape[1] * factor, padded.shape[0] * factor), interpolation=cv2.INTER_CUBIC
    )  # lattice centres land on the same texels in every period
    lo = pad * factor
    return cast(F32, up[lo : lo + img.shape[0] * factor, lo : lo + img.shape[1] * factor])


def _fbm(rng: np.random.Generator, size: int, cells: int, octaves: int, gain: float) -> F32:
    """Periodic fractal value noise of zero mean and unit standard deviation.

    Octaves are summed at 8 texels per finest lattice cell (or the full size, if
    smaller), then upsampled once: the field is smooth at that scale anyway.

    Args:
        rng: Source of the random lattice values.
        size: Output side in texels (a power of two, like ``cells``).
        cells: Lattice cells per side of the first (coarsest) octave.
        octaves: Number of octaves; each doubles the lattice frequency.
        gain: Amplitude ratio between consecutive octaves.

    Returns:
        A (size, size) float32 periodic field.
    """
    res = min(size, (cells << (octaves - 1)) * 8)
    total = np.zeros((res, res), np.float32)
    amp = 1.0
    for k in range(octaves):
        n = cells << k
        lattice = rng.standard_normal((n, n)).astype(np.float32)
        total += amp * _wrap_upsample(lattice, res // n)
        amp *= gain
    if res < size:
        total = _wrap_upsample(total, size // res)
    std = float(total.std())
    return total / std if std > 0 else total


def _speckle(rng: np.random.Generator, size: int, density: float, sigma: float) -> F32:
    """A periodic field of soft random dots in [0, 1] (flowers, pebbles, grit)."""
    dots = (rng.random((size, size)) < density).astype(np.float32)
    blurred = _wrap_blur(dots, sigma)
    peak = float(blurred.max())
    return np.clip(blurred / (peak * 0.5), 0.0, 1.0) if peak > 0 else blurred


def _stripes(size: int, period: int, width: int, axis: int) -> F32:
    """Periodic straight stripes (painted lines) one texel-aligned, in [0, 1]."""
    idx = np.arange(size)
    line = ((idx % period) < width).astype(np.float32)
    field = np.broadcast_to(line[None, :] if axis == 1 else line[:, None], (size, size))
    return _wrap_blur(np.ascontiguousarray(field), 1.5)


def _hsv_to_bgr(h: F32, s: F32, v: F32) -> U8:
    """Clip H (OpenCV 0-179), S and V (0-255) fields and convert them to BGR uint8."""
    channels = [np.clip(c, 0, hi).astype(np.uint8) for c, hi in ((h, 179), (s, 255), (v, 255))]
    return cast(U8, cv2.cvtColor(cv2.merge(channels), cv2.COLOR_HSV2BGR))


def _grass(rng: np.random.Generator, n: int) -> U8:
    patches = _fbm(rng, n, 4, 5, 0.55)
    blades = _fbm(rng, n, 128, 3, 0.6)
    # Hue 34-50 (68-100 deg): yellow-green to green, at least 48 deg from red.
    h = 42.0 + 4.0 * np.clip(patches, -2.0, 2.0)
    s = 120.0 + 20.0 * patches + 15.0 * blades
    v = 112.0 + 14.0 * patches + 20.0 * blades
    flowers = _speckle(rng, n, 0.00012, 2.0)
    pick = _speckle(rng, n, 0.00008, 2.0)
    # Clutter: white daisies (low saturation) and yellow buttercups (hue 28).
    s = s * (1.0 - flowers) + 20.0 * flowers
    v = v * (1.0 - flowers) + 235.0 * flowers
    h = h * (1.0 - pick) + 28.0 * pick
    s = s * (1.0 - pick) + 200.0 * pick
    v = v * (1.0 - pick) + 220.0 * pick
    return _hsv_to_bgr(h, s, v)


def _asphalt(rng: np.random.Generator, n: int) -> U8:
    stains = _fbm(rng, n, 4, 4, 0.5)
    grain = _fbm(rng, n, 256, 2, 0.5)
    # Bluish grey with saturation under 30: whatever the hue, far from a red blob.
    h = np.full((n, n), 108.0, np.float32)
    s = 14.0 + 5.0 * stains
    v = 78.0 + 12.0 * stains + 14.0 * grain
    grit = _speckle(rng, n, 0.002, 0.8)
    v = v + 45.0 * grit
    cracks = np.clip(np.abs(_fbm(rng, n, 8, 4, 0.6)) < 0.04, 0, 1).astype(np.float32)
    v = v - 35.0 * _wrap_blur(cracks, 0.8)
    # A faded white lane marking and a cross line, to give the tile some structure.
    paint = np.maximum(_stripes(n, n, 24, 1), _stripes(n, n, 20, 0))
    paint = paint * np.clip(0.75 + 0.25 * stains, 0.0, 1.0)
    s = s * (1.0 - paint) + 8.0 * paint
    v = v * (1.0 - paint) + 205.0 * paint
    return _hsv_to_bgr(h, s, v)


def _sand(rng: np.random.Generator, n: int) -> U8:
    dunes = _fbm(rng, n, 4, 5, 0.5)
    fine = _fbm(rng, n, 256, 2, 0.5)
    # Ripples along a periodic direction (integer cycles per tile keep it tileable).
    yy, xx = np.mgrid[0:n, 0:n].astype(np.float32)
    phase = 2.0 * np.pi * (40.0 * xx + 12.0 * yy) / n + 1.5 * dunes
    ripples = np.sin(phase).astype(np.float32)
    # Hue 24-28 (48-56 deg), saturation under 110: a pale yellow far from red.
    h = 26.0 + 1.0 * np.clip(dunes, -2.0, 2.0)
    s = 85.0 + 12.0 * dunes
    v = 185.0 + 10.0 * dunes + 8.0 * ripples + 10.0 * fine
    pebbles = _speckle(rng, n, 0.0004, 1.2)
    s = s * (1.0 - pebbles) + 25.0 * pebbles
    v = v * (1.0 - pebbles) + 120.0 * pebbles
    return _hsv_to_bgr(h, s, v)


def _red_clay(rng: np.random.Generator, n: int) -> U8:
    patches = _fbm(rng, n, 4, 5, 0.5)
    grain = _fbm(rng, n, 256, 2, 0.5)
    # Terracotta: hue 5-11 (10-22 deg), saturation ~150, darker than the target's red
    # (value ~135 against 200) but well inside any red band.
    h = 8.0 + 1.5 * np.clip(patches, -2.0, 2.0)
    s = 150.0 + 18.0 * patches + 10.0 * grain
    v = 135.0 + 14.0 * patches + 12.0 * grain
    # Ruts that dried paler, and pale stones.
    ruts = np.clip(np.abs(_fbm(rng, n, 8, 3, 0.5)) < 0.06, 0, 1).astype(np.float32)
    ruts = _wrap_blur(ruts, 1.5)
    s = s - 40.0 * ruts
    v = v + 20.0 * ruts
    stones = _speckle(rng, n, 0.0003, 1.2)
    s = s * (1.0 - stones) + 40.0 * stones
    v = v * (1.0 - stones) + 170.0 * stones
    return _hsv_to_bgr(h, s, v)


_BUILDERS = {"asphalt": _asphalt, "grass": _grass, "sand": _sand, "red-clay": _red_clay}


def _pyramid(tile: U8) -> tuple[U8, ...]:
    """Mip levels of a periodic tile (wrap-padded so the levels stay periodic)."""
    periods = [tile]
    while len(periods) < MIP_LEVELS:
        pad = 4
        padded = np.pad(periods[-1], ((pad, pad), (pad, pad), (0, 0)), mode="wrap")
        down = cv2.pyrDown(padded)
        periods.append(np.ascontiguousarray(down[pad // 2 : -pad // 2, pad // 2 : -pad // 2]))
    levels = []
    for k, period in enumerate(periods):
        level = np.tile(period, (1 << k, 1 << k, 1)) if k else period
        level.flags.writeable = False
        levels.append(level)
    return tuple(levels)


@functools.cache
def _source() -> str:
    """This module's source text: what a cached tile's bytes depend on."""
    return inspect.getsource(sys.modules[__name__])


@functools.lru_cache(maxsize=4)
def ground_texture(ground: str, seed: int) -> GroundTexture:
    """Build (or fetch the cached) texture of a ground type for a seed.

    The result depends only on ``(ground, seed)``; the last four (one seed's
    grounds) are cached, about 75 MB each, because building one takes 0.3-2.5 s
    and its arrays are read-only. The tile itself is also kept on disk between
    processes (`hil.sim.texture_cache`): the same bytes, loaded in milliseconds.

    Args:
        ground: One of `GROUNDS`.
        seed: Texture seed.

    Returns:
        The texture and its mip pyramid.

    Raises:
        ValueError: The ground type is unknown (the renderer checks it first and
            raises its own `HilError`).
    """
    builder = _BUILDERS.get(ground)
    if builder is None:
        raise ValueError(f"unknown ground {ground!r}, expected one of {list(GROUNDS)}")

    def build() -> U8:
        return builder(np.random.default_rng([seed, GROUNDS.index(ground)]), TILE_TEXELS)

    # The tile is a pure function of these: built once per machine, then loaded.
    shape = (TILE_TEXELS, TILE_TEXELS, 3)
    tile = cached_tile(ground, seed, shape, _source(), build)
    return GroundTexture(ground=ground, levels=_pyramid(tile), tile_m=TILE_TEXELS * BASE_TEXEL_M)
