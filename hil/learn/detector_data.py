"""Training and evaluation images for the learned detector, drawn by the simulator.

Every image is a frame of the virtual camera (`hil.sim.render.Renderer`, the same
code that flies the landings, with its own light, blur and noise) at a random pose,
with its exact target box (`hil.sim.target_box.render_target_bbox`), sent through
the camera's JPEG encoder where the image asks for it (`hil.sim.codec`), and fitted
to the network input the way the detector fits it (`to_input`: a stretch with the
``pyramid`` interpolation, as `hil.detect.onnx_detector.OnnxDetector.prepare` does
with ``resize = "stretch"`` and ``interpolation = "pyramid"``). Domain
randomisation, per image, from one seeded generator:

* **pose**: camera height 0.6-30 m (half log-uniform, half uniform, so every octave
  and the far band both get images), gimbal pitch -90 to -35 degrees (mostly near
  straight down), yaw and platform heading uniform, the camera anywhere over the
  ground texture's tile; the platform's centre projects anywhere in the image or a
  little beyond its border (a platform cut by the frame), or, for a share of the
  images (`DataConfig.negative_share`), far outside it (a frame without the target);
* **ground**: each texture of `DataConfig.grounds` (``red-clay`` included: a
  red-tinted ground), one texture and seed per chunk of images, from seeds that
  differ between streams (the held-out images' grounds are never the training's);
* **scene objects**: for a share of the images, red distractors (a car, a tarp, a
  red-tinted patch) and tree shadows round the platform, or round the middle of the
  view when the platform is out of it (`hil.sim.scene_objects.random_objects`);
* **light and sensor**: brightness 0.5-1.5, the warm cast of a low sun, Gaussian
  blur, additive noise at one of `NOISE_LEVELS`, JPEG at quality 10-95, each on for
  a share of the images.

`ImageSpec` is what one image is made from (a sample is remade from its spec alone);
`draw_spec` draws one, `render_spec` makes the frame, `render_images` a whole set in
chunks of `CHUNK`, each chunk from its own generator ``(seed, stream, chunk)``, so
how many processes render a set changes nothing. `ImageSpec.condition` is what
benchmarks group by.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any, TypeVar, cast

import numpy as np
from numpy.typing import NDArray

from hil.core.camera import MAVIC_AIR_LIVE, CameraProfile, ground_point_of_pixel
from hil.detect.resample import resample
from hil.sim.codec import decode_frame, encode_frame
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scene_objects import Distractor, SceneObject, random_objects
from hil.sim.target_box import PlatformPose, render_target_bbox
from hil.sim.texture import GROUNDS

__all__ = [
    "ALTITUDE_BANDS_M",
    "ALTITUDE_RANGE_M",
    "CHUNK",
    "CONDITIONS",
    "INPUT_INTERPOLATION",
    "INPUT_SIZE",
    "NOISE_LEVELS",
    "DataConfig",
    "ImageSet",
    "ImageSpec",
    "chunk_ground",
    "draw_spec",
    "render_images",
    "render_spec",
    "run_chunks",
    "to_input",
]

#: Network input (width, height): a 1280x720 frame stretched by 1/4 and 4/15.
INPUT_SIZE = (320, 192)
#: How frames are shrunk to it (`hil.detect.resample`): every pixel counts, so a
#: target a dozen pixels wide at 30 m keeps its edges.
INPUT_INTERPOLATION = "pyramid"
#: Camera heights drawn, metres (0.6-30 m).
ALTITUDE_RANGE_M = (0.6, 30.0)
#: The altitude bands results are reported by (the paper's DroNet figures use them).
ALTITUDE_BANDS_M: tuple[tuple[float, float], ...] = (
    (0.0, 5.0),
    (5.0, 10.0),
    (10.0, 20.0),
    (20.0, 30.0),
)
#: Sensor noise levels drawn (8-bit standard deviations; the renderer keeps a tile each).
NOISE_LEVELS = (2.0, 4.0, 7.0, 10.0)
#: The conditions an image is grouped by, most telling first (`ImageSpec.condition`).
CONDITIONS = ("distractor", "red-ground", "jpeg", "dusk", "glare", "plain")
#: Images a rendering task makes (the unit of the seed streams).
CHUNK = 200
#: The ground texture's period, metres: the camera is placed anywhere over one tile.
_TILE_M = 10.24

Frame = NDArray[np.uint8]
Box = tuple[float, float, float, float]
T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True, slots=True)
class DataConfig:
    """What the images are drawn from.

    Attributes:
        grounds: Ground textures drawn from.
        texture_seed: The first ground-texture seed of stream 0; stream ``s`` draws
            from ``texture_seed + 1000 s`` on, so the held-out stream's grounds are
            never the training stream's.
        texture_seeds: Texture seeds per ground and stream.
        negative_share: Share of images whose platform is out of view.
        object_share: Share of images with random distractors and shadows.
    """

    grounds: tuple[str, ...] = GROUNDS
    texture_seed: int = 0
    texture_seeds: int = 20
    negative_share: float = 0.12
    object_share: float = 0.6


@dataclass(frozen=True, slots=True)
class ImageSpec:
    """Everything one image is made from.

    Attributes:
        camera: Camera centre, world metres.
        yaw_deg: Camera yaw.
        pitch_deg: Gimbal pitch.
        platform: Platform pose.
        ground: Ground texture name.
        texture_seed: Its seed.
        brightness: Light multiplier.
        warm_cast: Low sun's colour cast, 0-1.
        blur_sigma: Gaussian blur, pixels (0: none).
        noise_std: Additive noise, 8-bit levels (0: none).
        frame_seed: Seed of the frame's noise window.
        jpeg_quality: JPEG quality (0: raw).
        objects: Distractors and shadows on the ground.
    """

    camera: tuple[float, float, float]
    yaw_deg: float
    pitch_deg: float
    platform: PlatformPose
    ground: str
    texture_seed: int
    brightness: float
    warm_cast: float
    blur_sigma: float
    noise_std: float
    frame_seed: int
    jpeg_quality: int
    objects: tuple[SceneObject, ...]

    @property
    def altitude_m(self) -> float:
        """Camera height above the ground."""
        return self.camera[2]

    @property
    def condition(self) -> str:
        """The first of `CONDITIONS` the image meets."""
        if any(isinstance(obj, Distractor) for obj in self.objects):
            return "distractor"
        if self.ground == "red-clay":
            return "red-ground"
        if 0 < self.jpeg_quality <= 40:
            return "jpeg"
        if self.brightness < 0.7 or self.warm_cast > 0.4:
            return "dusk"
        if self.brightness > 1.3:
            return "glare"
        return "plain"

    def options(self) -> RenderOptions:
        """The renderer's options of this image."""
        return RenderOptions(
            brightness=self.brightness,
            noise_std=self.noise_std,
            blur_sigma=self.blur_sigma,
            ground=self.ground,
            warm_cast=self.warm_cast,
        )


def _uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def draw_spec(
    rng: np.random.Generator,
    data: DataConfig | None = None,
    ground: tuple[str, int] | None = None,
) -> ImageSpec:
    """Draw one image's spec.

    Args:
        rng: The generator (the only source of randomness).
        data: What to draw from (None: the defaults).
        ground: The ground texture and its seed; None to draw the texture from
            ``data.grounds`` with ``data.texture_seed``.

    Returns:
        The spec.
    """
    data = data or DataConfig()
    if ground is None:
        ground = (data.grounds[int(rng.integers(len(data.grounds)))], data.texture_seed)
    profile = MAVIC_AIR_LIVE
    lo, hi = ALTITUDE_RANGE_M
    if rng.random() < 0.5:
        z = math.exp(_uniform(rng, math.log(lo), math.log(hi)))
    else:
        z = _uniform(rng, lo, hi)
    camera = (_uniform(rng, 0.0, _TILE_M), _uniform(rng, 0.0, _TILE_M), z)
    pitch = -90.0 + 55.0 * float(rng.random()) ** 1.5  # mostly near straight down
    yaw = _uniform(rng, -180.0, 180.0)
    heading = _uniform(rng, -180.0, 180.0)
    platform = _place_platform(rng, profile, camera, yaw, pitch, heading, data.negative_share)
    objects: tuple[SceneObject, ...] = ()
    if rng.random() < data.object_share:
        centre = platform.x, platform.y
        if render_target_bbox(profile, camera, yaw, pitch, platform) is None:
            middle = ground_point_of_pixel(
                profile, camera, yaw, pitch, profile.width / 2, profile.height / 2
            )
            centre = middle if middle is not None else (camera[0], camera[1])
        reach = max(3.0, min(12.0, 0.5 * z))
        objects = random_objects(rng, centre[0], centre[1], reach_m=reach)
    warm = 0.0 if rng.random() < 0.75 else _uniform(rng, 0.2, 1.0)
    jpeg = 0 if rng.random() < 0.4 else int(rng.integers(10, 96))
    blur = 0.0 if rng.random() < 0.5 else _uniform(rng, 0.3, 2.0)
    noise = 0.0 if rng.random() < 0.4 else NOISE_LEVELS[int(rng.integers(len(NOISE_LEVELS)))]
    return ImageSpec(
        camera=camera,
        yaw_deg=yaw,
        pitch_deg=pitch,
        platform=platform,
        ground=ground[0],
        texture_seed=ground[1],
        brightness=_uniform(rng, 0.5, 1.5),
        warm_cast=warm,
        blur_sigma=blur,
        noise_std=noise,
        frame_seed=int(rng.integers(2**31)),
        jpeg_quality=jpeg,
        objects=objects,
    )


def _place_platform(
    rng: np.random.Generator,
    profile: CameraProfile,
    camera: tuple[float, float, float],
    yaw: float,
    pitch: float,
    heading: float,
    negative_share: float,
) -> PlatformPose:
    """A platform whose centre projects to a random pixel (or far out of view)."""
    w, h = profile.width, profile.height
    for _ in range(64):
        if rng.random() < negative_share:
            # Beyond the border by a third of the frame or more: out of view.
            side = int(rng.integers(4))
            far = _uniform(rng, 0.3, 1.0)
            u = _uniform(rng, 0, w) if side < 2 else (-far * w if side == 2 else (1 + far) * w)
            v = (-far * h if side == 0 else (1 + far) * h) if side < 2 else _uniform(rng, 0, h)
        else:
            u = _uniform(rng, -0.04 * w, 1.04 * w)
            v = _uniform(rng, -0.04 * h, 1.04 * h)
        ground = ground_point_of_pixel(profile, camera, yaw, pitch, u, v)
        if ground is not None and math.hypot(ground[0] - camera[0], ground[1] - camera[1]) < 150:
            return PlatformPose(ground[0], ground[1], heading)
    return PlatformPose(camera[0], camera[1], heading)  # straight below: on the ground


def render_spec(
    spec: ImageSpec, profile: CameraProfile = MAVIC_AIR_LIVE
) -> tuple[Frame, Box | None]:
    """The camera frame of a spec and its true target box, in frame pixels.

    Args:
        spec: The image's spec.
        profile: The camera.

    Returns:
        ``(frame, box)``: the full-size BGR frame as the runner gets it, and
        ``(xmin, ymin, xmax, ymax)`` or None when the target is not in view.
    """
    # A renderer per image is cheap: its texture and noise tiles are cached.
    renderer = Renderer(profile, spec.options(), spec.texture_seed)
    rng = np.random.default_rng(spec.frame_seed)
    frame = renderer.render(
        spec.camera, spec.yaw_deg, spec.pitch_deg, spec.platform, rng, objects=spec.objects
    )
    if spec.jpeg_quality:
        frame = decode_frame(*encode_frame(frame, spec.jpeg_quality))
    box = render_target_bbox(profile, spec.camera, spec.yaw_deg, spec.pitch_deg, spec.platform)
    return frame, box


def to_input(frame: Frame, box: Box | None) -> tuple[Frame, Box | None]:
    """Stretch a frame to `INPUT_SIZE` as the detector does, and its box with it."""
    h, w = frame.shape[:2]
    iw, ih = INPUT_SIZE
    small = cast(Frame, resample(frame, iw, ih, INPUT_INTERPOLATION))
    if box is None:
        return small, None
    sx, sy = iw / w, ih / h
    # Clipping the target to the frame can leave -1e-15 for 0: keep boxes inside.
    x0, x1 = (min(max(v * sx, 0.0), float(iw)) for v in (box[0], box[2]))
    y0, y1 = (min(max(v * sy, 0.0), float(ih)) for v in (box[1], box[3]))
    return small, (x0, y0, x1, y1)


@dataclass(frozen=True, slots=True)
class ImageSet:
    """Rendered network-input images, their true boxes and their specs.

    Attributes:
        images: ``[N, H, W, 3]`` BGR uint8.
        boxes: Per image, the target's box in input pixels, or None.
        specs: Per image, what it was made from.
    """

    images: NDArray[np.uint8]
    boxes: list[Box | None]
    specs: list[ImageSpec]


def chunk_ground(rng: np.random.Generator, data: DataConfig, stream: int) -> tuple[str, int]:
    """A chunk's ground texture and its seed (the chunk generator's first draws).

    One ground a chunk: building a texture costs more than a hundred frames. Stream
    ``s`` draws its seeds from ``texture_seed + 1000 s`` on.
    """
    return (
        data.grounds[int(rng.integers(len(data.grounds)))],
        data.texture_seed + 1000 * stream + int(rng.integers(data.texture_seeds)),
    )


def run_chunks(
    work: Callable[[T], R],
    tasks: list[T],
    workers: int,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
) -> list[R]:
    """Run one task a chunk, in ``workers`` spawned processes (or here for one).

    Args:
        work: The chunk's function (a module-level one: it is pickled by name).
        tasks: Its arguments, one a chunk.
        workers: Processes; the results do not depend on it.
        initializer: Run once in each process first (and here, for one).
        initargs: Its arguments.

    Returns:
        The results, in task order.
    """
    if workers > 1 and len(tasks) > 1:
        # Spawned, not forked: the parent may hold torch's and OpenCV's thread pools.
        ctx = get_context("spawn")
        with ctx.Pool(min(workers, len(tasks)), initializer, initargs) as pool:
            return pool.map(work, tasks)
    if initializer is not None:
        initializer(*initargs)
    return [work(t) for t in tasks]


def _render_chunk(
    task: tuple[int, int, int, int, DataConfig],
) -> tuple[NDArray[np.uint8], list[Box | None], list[ImageSpec]]:
    seed, stream, chunk, count, data = task
    rng = np.random.default_rng([seed, stream, chunk])
    ground = chunk_ground(rng, data, stream)
    iw, ih = INPUT_SIZE
    images = np.empty((count, ih, iw, 3), np.uint8)
    boxes: list[Box | None] = []
    specs: list[ImageSpec] = []
    for i in range(count):
        spec = draw_spec(rng, data, ground)
        images[i], box = to_input(*render_spec(spec))
        boxes.append(box)
        specs.append(spec)
    return images, boxes, specs


def render_images(
    seed: int,
    stream: int,
    count: int,
    workers: int = 1,
    data: DataConfig | None = None,
    chunk: int = CHUNK,
) -> ImageSet:
    """Render ``count`` images of one seed stream (0: training, 1: held out, ...).

    Args:
        seed: The set's seed.
        stream: Which stream of it.
        count: How many images.
        workers: Processes to render with (1: this one); the images do not depend on it.
        data: What to draw from (None: the defaults).
        chunk: Images a task makes; the images depend on it (each chunk has its generator).

    Returns:
        The images, in chunk order.
    """
    data = data or DataConfig()
    tasks = [
        (seed, stream, c, min(chunk, count - c * chunk), data)
        for c in range(math.ceil(count / chunk))
    ]
    parts = run_chunks(_render_chunk, tasks, workers)
    images = np.concatenate([p[0] for p in parts])
    return ImageSet(images, [b for p in parts for b in p[1]], [s for p in parts for s in p[2]])
