"""Scene objects on the ground beside the platform: red distractors and shadows.

The helipad's red square is not the only red thing a camera sees from a UAV. A
`Distractor` is a red object lying on the ground (z = 0) that is not the target:

- ``car``: a red car seen from above, 1.8 x 1.2 m, with a dark windscreen band
  across its front;
- ``tarp``: a red tarpaulin, 3.0 x 2.0 m, of a more orange red than the target,
  with a darker fold line across its middle;
- ``patch``: a red-tinted patch of ground, 3.0 x 2.2 m, an irregular octagon that
  multiplies the ground under it (the texture shows through, reddened).

A `Shadow` is a convex polygon on the ground that darkens whatever is under it,
platform included, by its ``factor`` (the share of the light it leaves);
`long_shadow` makes the shadow of a round thing (a tree's crown, the aircraft) cast
by a low sun: the convex hull of a disc and the same disc moved along the ground.

Everything here is pure geometry over frozen dataclasses in world coordinates (east,
north metres; a scenario gives them relative to the platform's start, which is the
world origin). The renderer (`hil.sim.render.Renderer`) draws them: distractors
after the ground and before the platform (the platform covers them), shadows after
the platform, all before the brightness, blur and noise. `object_boxes` gives each
object's true image box without rendering, as `hil.sim.target_box.render_target_bbox`
does for the target, so a benchmark can tell a detection of a distractor from one
of the target.

Rendering a frame with its own random objects (a training set's domain
randomisation) costs nothing extra to set up: give them to `Renderer.render`::

    renderer = Renderer(profile, RenderOptions(ground="red-clay"), seed=3)
    objects = (
        Distractor("tarp", x=4.0, y=2.5, heading_deg=30.0),
        Distractor("car", x=-3.0, y=1.0, heading_deg=100.0, length_m=4.2, width_m=1.8),
        long_shadow(1.0, -1.0, radius_m=1.5, length_m=6.0, toward_deg=200.0, factor=0.45),
    )
    frame = renderer.render(position, yaw_deg, pitch_deg, platform, rng, objects=objects)
    boxes = object_boxes(profile, position, yaw_deg, pitch_deg, objects)

or draw them at random round the platform: ``objects = random_objects(rng, platform.x,
platform.y)`` (seeded by the generator alone).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hil.core.camera import CameraProfile
from hil.sim.target_box import Box, ground_polygon_bbox

__all__ = [
    "DISTRACTOR_KINDS",
    "DISTRACTOR_SIZES_M",
    "MAX_POLYGON_VERTICES",
    "Distractor",
    "Paint",
    "SceneObject",
    "Shadow",
    "Tint",
    "is_convex",
    "long_shadow",
    "object_boxes",
    "object_outline",
    "object_parts",
    "random_objects",
]

Point = tuple[float, float]
BGR = tuple[float, float, float]

#: The kinds of distractor, and each one's default (length along its heading, width), m.
DISTRACTOR_SIZES_M: dict[str, tuple[float, float]] = {
    "car": (1.8, 1.2),
    "tarp": (3.0, 2.0),
    "patch": (3.0, 2.2),
}
DISTRACTOR_KINDS = tuple(DISTRACTOR_SIZES_M)
#: The most vertices a shadow polygon may have.
MAX_POLYGON_VERTICES = 64

# BGR colours. The target is (36, 30, 200): hue 178, saturation 217, value 200.
_CAR_RED = (40.0, 34.0, 186.0)  # a car's paint: hue 178, a little darker
_GLASS = (62.0, 52.0, 44.0)  # a windscreen reflecting a dark sky: low value
_TARP_RED = (34.0, 52.0, 214.0)  # an orange-red: hue 3
_TARP_FOLD = (28.0, 40.0, 168.0)  # the same red in the fold's shade
#: A red-tinted patch multiplies the ground: grass becomes a red-brown of hue 6-11 and
#: saturation about 200, sand an orange-red (hue 2), asphalt a dark red (hue 179).
_PATCH_GAINS = (0.45, 0.42, 1.4)


@dataclass(frozen=True, slots=True)
class Distractor:
    """A red object on the ground that is not the target.

    Attributes:
        kind: One of `DISTRACTOR_KINDS`: ``car``, ``tarp`` or ``patch``.
        x: Centre east, metres (world).
        y: Centre north, metres.
        heading_deg: Direction of its length, degrees CCW from east.
        length_m: Along the heading, m; 0 for the kind's default (`DISTRACTOR_SIZES_M`).
        width_m: Across the heading, m; 0 for the kind's default.
    """

    kind: str
    x: float
    y: float
    heading_deg: float = 0.0
    length_m: float = 0.0
    width_m: float = 0.0

    @property
    def size_m(self) -> tuple[float, float]:
        """(length, width) in metres, the kind's default where 0."""
        length, width = DISTRACTOR_SIZES_M.get(self.kind, (1.0, 1.0))
        return (self.length_m or length, self.width_m or width)


@dataclass(frozen=True, slots=True)
class Shadow:
    """A convex polygon on the ground that darkens what is under it.

    Attributes:
        polygon: Its vertices in order (either winding), world (east, north) metres;
            3 to `MAX_POLYGON_VERTICES` of them, convex.
        factor: The share of the light left in the shadow, in (0, 1]: each pixel
            under it is multiplied by it (before brightness and noise).
    """

    polygon: tuple[Point, ...]
    factor: float = 0.5


#: What the renderer draws.
SceneObject = Distractor | Shadow


@dataclass(frozen=True, slots=True)
class Paint:
    """A group of convex polygons filled with colours, the first covering the rest.

    Attributes:
        polygons: World (east, north) polygons, drawn in order.
        colours: Each polygon's BGR colour.
    """

    polygons: tuple[tuple[Point, ...], ...]
    colours: tuple[BGR, ...]


@dataclass(frozen=True, slots=True)
class Tint:
    """A convex polygon that multiplies each channel of what is under it.

    Attributes:
        polygon: World (east, north) vertices.
        gains: Per BGR channel multiplier (a shadow's is its factor three times).
    """

    polygon: tuple[Point, ...]
    gains: BGR


def _placed(d: Distractor, local: Sequence[Point]) -> tuple[Point, ...]:
    """Local (along, across) points of a distractor in world coordinates."""
    h = math.radians(d.heading_deg)
    c, s = math.cos(h), math.sin(h)
    return tuple((d.x + c * a - s * b, d.y + s * a + c * b) for a, b in local)


def _rect(a0: float, a1: float, b0: float, b1: float) -> tuple[Point, ...]:
    return ((a0, b0), (a1, b0), (a1, b1), (a0, b1))


def _octagon(half_a: float, half_b: float) -> tuple[Point, ...]:
    """An irregular (but convex) octagon inside a half_a x half_b ellipse's box."""
    radii = (1.0, 0.93, 0.97, 0.88, 1.0, 0.9, 0.95, 0.86)
    return tuple(
        (
            half_a * r * math.cos(2.0 * math.pi * (k + 0.5) / 8),
            half_b * r * math.sin(2.0 * math.pi * (k + 0.5) / 8),
        )
        for k, r in enumerate(radii)
    )


def object_parts(obj: SceneObject) -> tuple[Paint | Tint, ...]:
    """What the renderer draws for one object, in world coordinates.

    Args:
        obj: A distractor or a shadow.

    Returns:
        Its paint groups and tints, in drawing order.
    """
    if isinstance(obj, Shadow):
        f = float(obj.factor)
        return (Tint(tuple(obj.polygon), (f, f, f)),)
    length, width = obj.size_m
    la, lb = length / 2.0, width / 2.0
    if obj.kind == "patch":
        return (Tint(_placed(obj, _octagon(la, lb)), _PATCH_GAINS),)
    outline = _placed(obj, _rect(-la, la, -lb, lb))
    if obj.kind == "car":
        # The windscreen: a dark band across the front, a bonnet strip beyond it.
        band = _placed(obj, _rect(0.30 * length, 0.42 * length, -lb, lb))
        return (Paint((outline, band), (_CAR_RED, _GLASS)),)
    fold = _placed(obj, _rect(-0.02 * length, 0.02 * length, -lb, lb))
    return (Paint((outline, fold), (_TARP_RED, _TARP_FOLD)),)


def object_outline(obj: SceneObject) -> tuple[Point, ...]:
    """The convex outline of what an object draws, world (east, north) metres."""
    part = object_parts(obj)[0]
    return part.polygon if isinstance(part, Tint) else part.polygons[0]


def object_boxes(
    profile: CameraProfile,
    camera_position: tuple[float, float, float],
    yaw_deg: float,
    gimbal_pitch_deg: float,
    objects: Sequence[SceneObject],
) -> tuple[Box | None, ...]:
    """Each object's true image box, as `render_target_bbox` gives the target's.

    The box is of the object's whole outline (clipped to the near plane and the
    image), including any part the platform covers.

    Args:
        profile: Camera profile.
        camera_position: Camera centre in world metres.
        yaw_deg: Camera yaw, degrees CCW from world +x.
        gimbal_pitch_deg: Gimbal pitch, 0 level, -90 straight down.
        objects: The scene's objects.

    Returns:
        Per object, in order, ``(xmin, ymin, xmax, ymax)`` in pixels, or None when no
        part of it is in the image.
    """
    return tuple(
        ground_polygon_bbox(
            profile, camera_position, yaw_deg, gimbal_pitch_deg, object_outline(obj)
        )
        for obj in objects
    )


def is_convex(polygon: Sequence[Point]) -> bool:
    """Whether a polygon is convex with some area (collinear vertices are allowed).

    Args:
        polygon: Vertices in order, either winding.

    Returns:
        True when every turn goes the same way and the area is not zero.
    """
    n = len(polygon)
    if n < 3:
        return False
    sign = 0.0
    area2 = 0.0
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]
        cross = (x1 - x0) * (y2 - y1) - (y1 - y0) * (x2 - x1)
        area2 += x0 * y1 - x1 * y0
        if cross != 0.0:
            if sign != 0.0 and (cross > 0.0) != (sign > 0.0):
                return False
            sign = cross
    if sign == 0.0 or abs(area2) <= 1e-12:
        return False
    # Every turn the same way can still wind twice round (a pentagram): the angles
    # of a simple convex polygon's edges turn exactly once.
    turned = 0.0
    for i in range(n):
        (x0, y0), (x1, y1), (x2, y2) = polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]
        a = math.atan2(y1 - y0, x1 - x0)
        b = math.atan2(y2 - y1, x2 - x1)
        if (x1, y1) != (x0, y0) and (x2, y2) != (x1, y1):
            turned += (b - a + math.pi) % (2.0 * math.pi) - math.pi
    return abs(abs(turned) - 2.0 * math.pi) < 1e-6


def long_shadow(
    x: float,
    y: float,
    *,
    radius_m: float,
    length_m: float,
    toward_deg: float,
    factor: float = 0.5,
    sides: int = 12,
) -> Shadow:
    """The shadow of a round thing cast along the ground by a low sun.

    The convex hull of a disc at (x, y) and the same disc moved ``length_m`` toward
    ``toward_deg`` (away from the sun): a tree's crown at evening, or with
    ``length_m`` 0 the aircraft's own shadow under a high sun.

    Args:
        x: Centre east of the disc at the foot, m.
        y: Centre north, m.
        radius_m: The disc's radius, m (> 0).
        length_m: How far the shadow reaches beyond the foot, m (>= 0).
        toward_deg: Its direction, degrees CCW from east.
        factor: The share of the light left in it.
        sides: Polygon sides of each half disc (>= 2).

    Returns:
        The shadow.
    """
    t = math.radians(toward_deg)
    dx, dy = length_m * math.cos(t), length_m * math.sin(t)
    points: list[Point] = []
    # Half a disc round the far end, then half round the foot: a convex capsule.
    for k in range(sides + 1):
        a = t - math.pi / 2.0 + math.pi * k / sides
        points.append((x + dx + radius_m * math.cos(a), y + dy + radius_m * math.sin(a)))
    for k in range(sides + 1):
        a = t + math.pi / 2.0 + math.pi * k / sides
        points.append((x + radius_m * math.cos(a), y + radius_m * math.sin(a)))
    if length_m == 0.0:
        points = points[: sides + 1] + points[sides + 2 : -1]  # the two halves' shared ends
    return Shadow(tuple(points), factor)


def random_objects(
    rng: np.random.Generator,
    x: float,
    y: float,
    *,
    reach_m: float = 8.0,
    max_distractors: int = 3,
    max_shadows: int = 2,
    clear_m: float = 0.8,
) -> tuple[SceneObject, ...]:
    """Random distractors and shadows round a point, for a training set's frames.

    Draws 0 to ``max_distractors`` distractors of random kind, heading and size (0.6
    to 1.6 times the kind's) whose centres lie within ``reach_m`` of (x, y) but at
    least ``clear_m`` plus their half-diagonal away from it (they lie beside the
    platform, not under it), and 0 to ``max_shadows`` shadows: a tree's long shadow
    (radius 0.5-2.5 m, length 0-10 m, factor 0.3-0.8) whose foot is within
    ``reach_m``, so that it often falls across the platform. The same generator state
    gives the same objects.

    Args:
        rng: The source of every draw.
        x: East of the point (the platform's centre), m.
        y: North, m.
        reach_m: How far from the point objects are placed, m.
        max_distractors: The most distractors.
        max_shadows: The most shadows.
        clear_m: Free margin round the point that no distractor reaches into, m.

    Returns:
        The objects, distractors first.
    """
    objects: list[SceneObject] = []
    for _ in range(int(rng.integers(0, max_distractors + 1))):
        kind = DISTRACTOR_KINDS[int(rng.integers(0, len(DISTRACTOR_KINDS)))]
        length, width = (float(v) * float(rng.uniform(0.6, 1.6)) for v in DISTRACTOR_SIZES_M[kind])
        near = clear_m + 0.5 * math.hypot(length, width)
        r = float(rng.uniform(near, max(near, reach_m)))
        a = float(rng.uniform(-math.pi, math.pi))
        heading = float(rng.uniform(-180.0, 180.0))
        objects.append(
            Distractor(kind, x + r * math.cos(a), y + r * math.sin(a), heading, length, width)
        )
    for _ in range(int(rng.integers(0, max_shadows + 1))):
        r = float(rng.uniform(0.0, reach_m))
        a = float(rng.uniform(-math.pi, math.pi))
        objects.append(
            long_shadow(
                x + r * math.cos(a),
                y + r * math.sin(a),
                radius_m=float(rng.uniform(0.5, 2.5)),
                length_m=float(rng.uniform(0.0, 10.0)),
                toward_deg=float(rng.uniform(-180.0, 180.0)),
                factor=float(rng.uniform(0.3, 0.8)),
            )
        )
    return tuple(objects)
