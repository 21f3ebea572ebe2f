"""Options of the virtual camera renderer (the ``[render]`` scenario section)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RenderOptions"]


@dataclass(frozen=True, slots=True)
class RenderOptions:
    """How the virtual camera degrades its image.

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
        ground: Ground texture: ``grass``, ``asphalt`` or ``sand``.
    """

    brightness: float = 1.0
    noise_std: float = 0.0
    blur_sigma: float = 0.0
    jpeg_quality: int = 0
    ground: str = "grass"
