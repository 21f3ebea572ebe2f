"""The virtual camera: what the gimbal camera sees of the ground and the platform.

The scene is the ground plane z = 0 (a seeded, tiled procedural texture), the sky
above the horizon, and the landing platform lying on the ground: a 1.00 x 1.00 m
light-grey plate rotated by the platform heading, with the 0.60 x 0.60 m red target
in its middle and a white "H" on the target (its uprights along the heading, so it
reads upright when the heading points up in the image). Scene objects
(`hil.sim.scene_objects`: red distractors and shadows, from ``options.objects`` or
per frame from `Renderer.render`'s ``objects``) lie on the ground too: distractors
are drawn over the ground and under the platform, shadows darken everything under
them, platform included.

Rendering is built from a handful of OpenCV calls so that a 1280x720 frame costs
about 2 ms: one `cv2.warpPerspective` of a mip level of the texture through the
ground homography (nearest sampling; the level is picked by ground sample distance),
a row fill for the sky (and for haze where the ground is too far to sample), the
platform polygons clipped against the camera's near plane and filled with
`cv2.fillConvexPoly` in fixed point (`hil.sim.polygon_fill`: supersampled 4x when
the platform is small, so a distant target has exact pixel coverage; anti-aliased
and inset by the fill's overspill when it is large), the scene objects the same
way (a tint or a shadow multiplies what is under it by its coverage), then
brightness and the low sun's warm cast (a LUT), blur and additive noise (a window,
at an offset drawn from the caller's generator, of a precomputed tile, cached per
seed, level and size).

With no objects and no warm cast none of that runs, so such frames cost and look
exactly as before the objects existed.

Per-frame objects, for training data (each frame its own random distractors and
shadows): ``render(..., objects=(...))`` draws those instead of ``options.objects``
and costs nothing to set up; constructing a `Renderer` is cheap too once its ground
texture and noise tile are cached (both are, per ground and seed).

Pixels follow ``docs/conventions.md``: pixel (i, j) covers [i, i+1) x [j, j+1), so
its centre is (i + 0.5, j + 0.5); OpenCV drawing and warping address pixel centres
by integer index, hence the half-pixel shifts below.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

from hil.core.camera import CameraProfile, camera_rotation, ground_homography
from hil.sim.errors import RenderError
from hil.sim.platform import PLATFORM_SIZE_M, TARGET_SIZE_M
from hil.sim.polygon_fill import Colour, View, paint_polygons, tint_polygon
from hil.sim.render_options import RenderOptions
from hil.sim.scene_objects import (
    DISTRACTOR_KINDS,
    MAX_POLYGON_VERTICES,
    Distractor,
    Paint,
    SceneObject,
    Shadow,
    Tint,
    is_convex,
    object_parts,
)
from hil.sim.target_box import MIN_CAMERA_HEIGHT_M, PlatformPose
from hil.sim.texture import BASE_TEXEL_M, GROUNDS, TILE_TEXELS, GroundTexture, ground_texture

__all__ = ["MAX_COORD_M", "MAX_OBJECTS", "PlatformPose", "RenderError", "Renderer"]

FloatArray = NDArray[np.float64]
Frame = NDArray[np.uint8]

_H_HEIGHT_M = 0.40
_H_WIDTH_M = 0.28
_H_BAR_M = 0.08

#: Ground rays flatter than this (tan of the depression angle) are drawn as sky.
_MIN_DEPRESSION = 0.005
#: warpPerspective stores source texel coordinates as int16; stay inside with a margin.
_MAX_TEXEL_COORD = 30000.0
#: Extra noise-tile size per axis; the per-frame window offset is drawn in [0, _NOISE_MARGIN].
_NOISE_MARGIN = 128
#: Per-channel (B, G, R) light of the low sun's warm cast at ``warm_cast`` = 1.
_WARM_GAINS = (0.70, 0.88, 1.0)
#: The most objects a frame may hold.
MAX_OBJECTS = 256

# BGR colours.
_PLATE_BGR = (188.0, 188.0, 188.0)
_RED_BGR = (36.0, 30.0, 200.0)
_WHITE_BGR = (240.0, 240.0, 240.0)
_SKY_HORIZON_BGR = np.array([232.0, 218.0, 205.0])
_SKY_ZENITH_BGR = np.array([205.0, 150.0, 95.0])


def _rect(a0: float, a1: float, b0: float, b1: float) -> list[tuple[float, float]]:
    """Corners of an axis-aligned rectangle in platform coordinates, in order."""
    return [(a0, b0), (a1, b0), (a1, b1), (a0, b1)]


_HALF_PLATE = PLATFORM_SIZE_M / 2.0
_HALF_TARGET = TARGET_SIZE_M / 2.0
_HA = _H_HEIGHT_M / 2.0
_HB = _H_WIDTH_M / 2.0
# Platform polygons in platform coordinates (a along the heading, b to its left),
# drawn in this order; each is convex.
_LOCAL_POLYS: tuple[tuple[list[tuple[float, float]], tuple[float, float, float]], ...] = (
    (_rect(-_HALF_PLATE, _HALF_PLATE, -_HALF_PLATE, _HALF_PLATE), _PLATE_BGR),
    (_rect(-_HALF_TARGET, _HALF_TARGET, -_HALF_TARGET, _HALF_TARGET), _RED_BGR),
    (_rect(-_HA, _HA, _HB - _H_BAR_M, _HB), _WHITE_BGR),
    (_rect(-_HA, _HA, -_HB, -_HB + _H_BAR_M), _WHITE_BGR),
    (_rect(-_H_BAR_M / 2.0, _H_BAR_M / 2.0, -_HB + _H_BAR_M, _HB - _H_BAR_M), _WHITE_BGR),
)


_LOCAL_VERTICES = [vertex for poly, _ in _LOCAL_POLYS for vertex in poly]
#: Each platform polygon's rows of `_LOCAL_VERTICES`, and its colour.
_PLATFORM_GROUP = tuple((slice(4 * k, 4 * k + 4), c) for k, (_, c) in enumerate(_LOCAL_POLYS))


def _to_world(platform: PlatformPose, local: list[tuple[float, float]]) -> FloatArray:
    """Platform-frame polygon to (N, 3) world points on z = 0."""
    h = math.radians(platform.heading_deg)
    c, s = math.cos(h), math.sin(h)
    pts = np.array(local, dtype=np.float64)
    x = platform.x + c * pts[:, 0] - s * pts[:, 1]
    y = platform.y + s * pts[:, 0] + c * pts[:, 1]
    return np.column_stack([x, y, np.zeros(len(pts))])


#: The farthest camera or platform coordinate rendered, m: far beyond any world a
#: scenario can make (positions within a few km, an hour at 15 m/s), and far inside
#: where float64 ground homographies become singular (about 1e20 m).
MAX_COORD_M = 1e7


def _check_pose(
    camera_position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    platform: PlatformPose,
) -> None:
    """Refuse a pose the renderer cannot draw: non-finite or absurdly far.

    Raises:
        RenderError: Naming the input.
    """
    inputs: tuple[tuple[str, object, tuple[object, ...]], ...] = (
        ("camera_position", camera_position, tuple(camera_position)),
        ("platform", platform, (platform.x, platform.y)),
    )
    for name, shown, coords in inputs:
        if not all(_finite_within(c, MAX_COORD_M) for c in coords):
            raise RenderError(name, shown, f"finite coordinates within {MAX_COORD_M:g} m")
    for name, angle in (
        ("yaw_deg", yaw_deg),
        ("gimbal_pitch_deg", gimbal_pitch_deg),
        ("platform.heading_deg", platform.heading_deg),
    ):
        if not _finite_within(angle, math.inf):
            raise RenderError(name, angle, "a finite angle in degrees")


def _finite_within(value: object, limit: float) -> bool:
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return False
    return math.isfinite(number) and abs(number) <= limit


def _view_inputs(
    camera_position: tuple[float, float, float], gimbal_pitch_deg: float
) -> tuple[tuple[float, float, float], float]:
    """Clamp the camera height and gimbal pitch to what the renderer models."""
    x, y, z = (float(c) for c in camera_position)
    pitch = min(0.0, max(-90.0, float(gimbal_pitch_deg)))
    return (x, y, max(z, MIN_CAMERA_HEIGHT_M)), pitch


@functools.lru_cache(maxsize=4)
def _noise_tiles(seed: int, noise_std: float, h: int, w: int) -> tuple[Frame, Frame]:
    """The saturating add and subtract parts of a seed's noise tile (read-only)."""
    nrng = np.random.default_rng([seed, 0x6E6F697365])  # "noise"
    size = (h + _NOISE_MARGIN, w + _NOISE_MARGIN, 3)
    tile = np.rint(nrng.standard_normal(size, dtype=np.float32) * noise_std)
    # Split into saturating add and subtract parts: cheap uint8 ops per frame.
    pos = np.clip(tile, 0, 255).astype(np.uint8)
    neg = np.clip(-tile, 0, 255).astype(np.uint8)
    pos.flags.writeable = False
    neg.flags.writeable = False
    return pos, neg


def _light_lut(brightness: float, warm_cast: float) -> Frame | None:
    """The LUT of the scene's light: one channel, or per BGR channel with a warm cast."""
    if brightness == 1.0 and warm_cast == 0.0:
        return None
    levels = np.arange(256, dtype=np.float64)
    if warm_cast == 0.0:
        lut = np.clip(levels * brightness + 0.5, 0, 255)
        return lut.astype(np.uint8).reshape(1, 256)
    gains = [brightness * (1.0 + warm_cast * (g - 1.0)) for g in _WARM_GAINS]
    lut3 = np.stack([np.clip(levels * g + 0.5, 0, 255) for g in gains], axis=1)
    return lut3.astype(np.uint8).reshape(1, 256, 3)


class Renderer:
    """Renders BGR frames of the scene for one camera profile and option set.

    The ground texture depends only on ``(options.ground, seed)``; the per-frame
    sensor noise is a window of a noise tile (also from ``seed``) at an offset drawn
    from the ``rng`` passed to `render`, so the same inputs and the same generator
    state give identical bytes. `render` draws from ``rng`` only when
    ``options.noise_std > 0``. Both the texture and the noise tile are cached per
    process, so a second `Renderer` of the same ground, seed and noise level is
    cheap to make (a LUT).

    Inputs are clamped as the aircraft would: the camera is at least
    `MIN_CAMERA_HEIGHT_M` above the ground and the gimbal pitch is in [-90, 0].

    Args:
        profile: Camera profile (image size and fields of view).
        options: Brightness, warm cast, noise, blur, ground type and scene objects.
            ``jpeg_quality`` is not used here (see `hil.sim.codec`).
        seed: Seed of the ground texture and the noise tile.

    Raises:
        RenderError: An option is out of range, the ground type is unknown, an
            object is not drawable or the seed is not a non-negative integer.
    """

    def __init__(self, profile: CameraProfile, options: RenderOptions, seed: int) -> None:
        _check_options(options)
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise RenderError("seed", seed, "a non-negative integer")
        self.profile = profile
        self.options = options
        self.seed = int(seed)
        self._texture: GroundTexture = ground_texture(options.ground, self.seed)
        w, h = profile.width, profile.height
        self._lut = _light_lut(options.brightness, options.warm_cast)
        self._noise_pos: Frame | None = None
        self._noise_neg: Frame | None = None
        if options.noise_std > 0:
            self._noise_pos, self._noise_neg = _noise_tiles(
                self.seed, float(options.noise_std), h, w
            )
        # Per-row normalised ray coordinates, for the horizon and the sky gradient.
        self._xn_max = max(profile.cx, profile.width - profile.cx) / profile.fx
        self._row_yn = (np.arange(h, dtype=np.float64) + 0.5 - profile.cy) / profile.fy

    def render(
        self,
        camera_position: tuple[float, float, float],
        yaw_deg: float,
        gimbal_pitch_deg: float,
        platform: PlatformPose,
        rng: np.random.Generator,
        objects: Sequence[SceneObject] | None = None,
    ) -> Frame:
        """Render one frame.

        Args:
            camera_position: Camera centre in world metres (ENU).
            yaw_deg: Camera (= UAV) yaw, degrees CCW from world +x.
            gimbal_pitch_deg: Gimbal pitch, 0 level, -90 straight down.
            platform: Platform pose.
            rng: Source of the per-frame noise offset.
            objects: The scene objects of this frame, instead of
                ``options.objects`` (None: those); ``()`` draws none.

        Returns:
            A new (height, width, 3) BGR uint8 frame.

        Raises:
            RenderError: A coordinate or angle is not finite, a coordinate is
                beyond `MAX_COORD_M`, or an object is not drawable.
        """
        _check_pose(camera_position, yaw_deg, gimbal_pitch_deg, platform)
        if objects is None:
            objects = self.options.objects
        elif objects:
            _check_objects(objects)
        prof = self.profile
        w, h = prof.width, prof.height
        position, pitch = _view_inputs(camera_position, gimbal_pitch_deg)
        frame = np.empty((h, w, 3), dtype=np.uint8)

        level = self._mip_level(position, yaw_deg, pitch)
        j0 = self._first_ground_row(position[2], yaw_deg, pitch, level)
        if j0 > 0:
            self._paint_sky(frame, yaw_deg, pitch, j0)
        if j0 < h:
            self._paint_ground(frame, position, yaw_deg, pitch, level, j0)
        view: View = (position, yaw_deg, pitch)
        shadows: list[Tint] = []
        for obj in objects:
            for part in object_parts(obj):
                if isinstance(obj, Shadow) and isinstance(part, Tint):
                    shadows.append(part)  # after the platform: it darkens that too
                elif isinstance(part, Tint):
                    tint_polygon(self.profile, frame, view, part)
                else:
                    self._paint_objects(frame, view, part)
        self._paint_platform(frame, view, platform)
        for shadow in shadows:
            tint_polygon(self.profile, frame, view, shadow)

        if self._lut is not None:
            cv2.LUT(frame, self._lut, dst=frame)
        if self.options.blur_sigma > 0:
            cv2.GaussianBlur(frame, (0, 0), self.options.blur_sigma, dst=frame)
        if self._noise_pos is not None and self._noise_neg is not None:
            oy, ox = (int(v) for v in rng.integers(0, _NOISE_MARGIN + 1, size=2))
            cv2.add(frame, self._noise_pos[oy : oy + h, ox : ox + w], dst=frame)
            cv2.subtract(frame, self._noise_neg[oy : oy + h, ox : ox + w], dst=frame)
        return frame

    def _row_rays(self, yaw_deg: float, pitch: float) -> tuple[FloatArray, FloatArray]:
        """Per image row: world z of the ray (camera z = 1) and its widest horizontal length."""
        rot = camera_rotation(yaw_deg, pitch)
        yn = self._row_yn
        rz = rot[2, 1] * yn + rot[2, 2]  # the camera never rolls: rot[2, 0] == 0
        hx = rot[0, 1] * yn + rot[0, 2]
        hy = rot[1, 1] * yn + rot[1, 2]
        # The camera x axis is horizontal and orthogonal to the rest of the ray.
        hlen = np.sqrt(hx * hx + hy * hy + self._xn_max**2)
        return rz, hlen

    def _mip_level(self, position: tuple[float, float, float], yaw_deg: float, pitch: float) -> int:
        """Mip level whose texel best matches the ground sample distance mid-image."""
        prof = self.profile
        rot = camera_rotation(yaw_deg, pitch)
        # Sample where the view meets the ground: the centre, or lower if it is sky.
        v = prof.cy
        if rot[2, 2] > -0.05:  # optical axis near or above the horizon
            v = prof.height - 0.25 * prof.height
        if rot[2, 1] * (v - prof.cy) / prof.fy + rot[2, 2] >= -_MIN_DEPRESSION:
            return len(self._texture.levels) - 1  # that row sees no ground either
        hinv = np.linalg.inv(ground_homography(prof, position, yaw_deg, pitch))
        pix = np.array([[prof.cx, v, 1.0], [prof.cx + 1.0, v, 1.0], [prof.cx, v + 1.0, 1.0]])
        g = pix @ hinv.T
        xy = g[:, :2] / g[:, 2:3]
        jac = np.column_stack([xy[1] - xy[0], xy[2] - xy[0]])
        gsd = math.sqrt(abs(float(np.linalg.det(jac))))
        level = round(math.log2(max(gsd, 1e-9) / BASE_TEXEL_M))
        return min(max(level, 0), len(self._texture.levels) - 1)

    def _first_ground_row(self, z: float, yaw_deg: float, pitch: float, level: int) -> int:
        """First image row from which every row below shows (near enough) ground."""
        rz, hlen = self._row_rays(yaw_deg, pitch)
        # Drawn points and the texture origin (see _paint_ground) are both within
        # max_dist of the camera, so texel coordinates stay under _MAX_TEXEL_COORD.
        max_dist = 0.5 * (_MAX_TEXEL_COORD - TILE_TEXELS) * self._texture.texel_m(level)
        with np.errstate(divide="ignore", invalid="ignore"):
            dist = np.where(rz < 0, z * hlen / np.maximum(-rz, 1e-12), np.inf)
        ground = (rz < -_MIN_DEPRESSION * hlen) & (dist <= max_dist)
        not_ground = np.flatnonzero(~ground)
        return 0 if len(not_ground) == 0 else int(not_ground[-1]) + 1

    def _paint_sky(self, frame: Frame, yaw_deg: float, pitch: float, j0: int) -> None:
        """Fill rows [0, j0) with a horizon-to-zenith gradient (haze below the horizon)."""
        rz, _ = self._row_rays(yaw_deg, pitch)
        rot = camera_rotation(yaw_deg, pitch)
        yn = self._row_yn[:j0]
        horiz = np.hypot(rot[0, 1] * yn + rot[0, 2], rot[1, 1] * yn + rot[1, 2])
        elev = np.arctan2(rz[:j0], horiz)
        t = np.clip(elev / math.radians(45.0), 0.0, 1.0) ** 0.7
        colours = _SKY_HORIZON_BGR + t[:, None] * (_SKY_ZENITH_BGR - _SKY_HORIZON_BGR)
        column = np.rint(colours).astype(np.uint8).reshape(j0, 1, 3)
        # A nearest-neighbour resize is a fast row fill (numpy broadcasting is not).
        cv2.resize(column, (frame.shape[1], j0), dst=frame[:j0], interpolation=cv2.INTER_NEAREST)

    def _paint_ground(
        self,
        frame: Frame,
        position: tuple[float, float, float],
        yaw_deg: float,
        pitch: float,
        level: int,
        j0: int,
    ) -> None:
        """Warp the texture onto rows [j0, H) through the ground homography."""
        tex = self._texture
        texel = tex.texel_m(level)
        hinv = np.linalg.inv(ground_homography(self.profile, position, yaw_deg, pitch))
        # Shift the texture origin by whole periods (invisible: the texture repeats) so
        # the ground under the middle of the drawn rows lands mid-image: most samples
        # then need no wrapping, and coordinates stay in warpPerspective's int16 range.
        mid = hinv @ np.array([0.5 * frame.shape[1], 0.5 * (j0 + frame.shape[0]), 1.0])
        xc, yc = (mid[0] / mid[2], mid[1] / mid[2]) if mid[2] != 0 else position[:2]
        half = 0.5 * tex.levels[level].shape[1] * texel
        x0 = round((xc - half) / tex.tile_m) * tex.tile_m
        y0 = round((yc + half) / tex.tile_m) * tex.tile_m
        # dst index -> pixel centre -> ground (x, y) -> texel index (north up).
        dst_to_pix = np.array([[1.0, 0.0, 0.5], [0.0, 1.0, j0 + 0.5], [0.0, 0.0, 1.0]])
        ground_to_tex = np.array(
            [
                [1.0 / texel, 0.0, -x0 / texel - 0.5],
                [0.0, -1.0 / texel, y0 / texel - 0.5],
                [0.0, 0.0, 1.0],
            ]
        )
        m = ground_to_tex @ hinv @ dst_to_pix
        w, h = frame.shape[1], frame.shape[0]
        cv2.warpPerspective(
            tex.levels[level],
            m,
            (w, h - j0),
            dst=frame[j0:],
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_WRAP,
        )

    def _paint_platform(
        self,
        frame: Frame,
        view: View,
        platform: PlatformPose,
    ) -> None:
        """Draw the plate, the red target and the H, clipped to the near plane."""
        world = _to_world(platform, _LOCAL_VERTICES)
        paint_polygons(self.profile, frame, view, world, _PLATFORM_GROUP)

    def _paint_objects(
        self,
        frame: Frame,
        view: View,
        paint: Paint,
    ) -> None:
        """Draw a distractor's polygons (the first covers the rest), as the platform."""
        rows: list[tuple[slice, Colour]] = []
        start = 0
        for poly, colour in zip(paint.polygons, paint.colours, strict=True):
            rows.append((slice(start, start + len(poly)), colour))
            start += len(poly)
        flat = np.array([p for poly in paint.polygons for p in poly], dtype=np.float64)
        world = np.column_stack([flat, np.zeros(len(flat))])
        paint_polygons(self.profile, frame, view, world, rows)


def _check_objects(objects: Sequence[SceneObject]) -> None:
    """Reject scene objects the renderer cannot draw.

    Raises:
        RenderError: Naming the object (``objects[i]``) and what is wrong.
    """
    if len(objects) > MAX_OBJECTS:
        raise RenderError("objects", f"{len(objects)} objects", f"at most {MAX_OBJECTS}")
    for i, obj in enumerate(objects):
        name = f"objects[{i}]"
        if isinstance(obj, Distractor):
            if obj.kind not in DISTRACTOR_KINDS:
                raise RenderError(f"{name}.kind", obj.kind, f"one of {list(DISTRACTOR_KINDS)}")
            if not all(_finite_within(c, MAX_COORD_M) for c in (obj.x, obj.y)):
                raise RenderError(name, obj, f"finite coordinates within {MAX_COORD_M:g} m")
            if not _finite_within(obj.heading_deg, math.inf):
                raise RenderError(f"{name}.heading_deg", obj.heading_deg, "a finite angle")
            for field, size in (("length_m", obj.length_m), ("width_m", obj.width_m)):
                if not _finite_within(size, 1000.0) or float(size) < 0.0:
                    raise RenderError(f"{name}.{field}", size, "metres in [0, 1000] (0: default)")
        elif isinstance(obj, Shadow):
            poly = obj.polygon
            ok = 3 <= len(poly) <= MAX_POLYGON_VERTICES and all(
                len(p) == 2 and all(_finite_within(c, MAX_COORD_M) for c in p) for p in poly
            )
            if not ok or not is_convex(poly):
                raise RenderError(
                    f"{name}.polygon",
                    poly,
                    f"a convex polygon of 3 to {MAX_POLYGON_VERTICES} finite (x, y) points",
                )
            if not _finite_within(obj.factor, 1.0) or not 0.0 < float(obj.factor) <= 1.0:
                raise RenderError(f"{name}.factor", obj.factor, "a share of the light in (0, 1]")
        else:
            raise RenderError(name, obj, "a Distractor or a Shadow")


def _check_options(options: RenderOptions) -> None:
    """Reject options the renderer cannot honour."""
    if options.ground not in GROUNDS:
        raise RenderError("ground", options.ground, f"one of {list(GROUNDS)}")
    if not 0.0 < options.brightness <= 4.0:
        raise RenderError("brightness", options.brightness, "a multiplier in (0, 4]")
    if not 0.0 <= options.noise_std <= 64.0:
        raise RenderError("noise_std", options.noise_std, "8-bit levels in [0, 64]")
    if not 0.0 <= options.blur_sigma <= 20.0:
        raise RenderError("blur_sigma", options.blur_sigma, "pixels in [0, 20]")
    if not 0.0 <= options.warm_cast <= 1.0:
        raise RenderError("warm_cast", options.warm_cast, "a share in [0, 1]")
    _check_objects(options.objects)
