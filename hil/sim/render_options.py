"""Options of the virtual camera renderer (the ``[render]`` scenario section)."""

from __future__ import annotations

from dataclasses import dataclass

from hil.sim.scene_objects import SceneObject

__all__ = ["RenderOptions"]


@dataclass(frozen=True, slots=True)
class RenderOptions:
    """How the virtual camera degrades its image, and what lies on the ground.

    Attributes:
        brightness: Multiplier on the scene's light, 0.5 (dusk) to 1.5 (glare).
        noise_std: Standard deviation of additive Gaussian sensor noise, in 8-bit
            levels (0 = none).
        blur_sigma: Gaussian blur sigma in pixels (0 = none), for motion/defocus.
        jpeg_quality: JPEG quality 1-100 of the transported frame (a
            ``sensor_msgs/CompressedImage``); 0, the default, sends it raw and
            lossless (a ``sensor_msgs/Image``, bgr8). A JPEG encode and decode costs
            about 5.5 ms a frame here, more than rendering and detection together,
            so the default keeps the closed loop fast; set a quality to model the
            compressed live view.
        ground: Ground texture: ``grass``, ``asphalt``, ``sand`` or ``red-clay``.
        warm_cast: The warm colour cast of a low sun, 0 (none) to 1 (sunset: blue
            light x 0.7, green x 0.88), on top of ``brightness``.
        objects: Distractors and shadows on the ground
            (`hil.sim.scene_objects`), in world coordinates; drawn in order.
    """

    brightness: float = 1.0
    noise_std: float = 0.0
    blur_sigma: float = 0.0
    jpeg_quality: int = 0
    ground: str = "grass"
    warm_cast: float = 0.0
    objects: tuple[SceneObject, ...] = ()
