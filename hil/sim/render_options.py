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
        jpeg_quality: JPEG quality 1-100 of the transported frame; 0 sends the frame
            losslessly (PNG) instead.
        ground: Ground texture: ``grass``, ``asphalt`` or ``sand``.
    """

    brightness: float = 1.0
    noise_std: float = 0.0
    blur_sigma: float = 0.0
    jpeg_quality: int = 85
    ground: str = "grass"
