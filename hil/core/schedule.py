"""Frame timing: the 30 FPS camera clock and the 8 FPS processing clock.

Stream time is int nanoseconds. Camera frame ``n`` is captured at
``floor(n · 1e9 / camera_fps)`` and decision ``k`` happens at ``k · period``; at each
decision the pipeline takes the newest frame captured at or before it (DESIGN §5),
so frames in between are skipped, never queued.
"""

from __future__ import annotations

__all__ = [
    "NS_PER_S",
    "decision_period_ns",
    "frame_stamp_ns",
    "newest_frame_index",
]

NS_PER_S = 1_000_000_000


def frame_stamp_ns(index: int, fps: int) -> int:
    """Capture stamp of camera frame ``index`` at ``fps`` frames per second."""
    return (index * NS_PER_S) // fps


def newest_frame_index(t_ns: int, fps: int) -> int:
    """Index of the newest frame whose capture stamp is ``<= t_ns`` (t_ns >= 0).

    ``floor(n·1e9/fps) <= t``  ⟺  ``n·1e9 < fps·(t + 1)``, so the answer is the
    largest ``n`` below ``fps·(t + 1) / 1e9``.
    """
    if t_ns < 0:
        raise ValueError(f"t_ns={t_ns}, expected >= 0")
    return (fps * (t_ns + 1) - 1) // NS_PER_S


def decision_period_ns(processed_fps: int) -> int:
    """The processing period; 8 FPS gives exactly 125 ms."""
    if processed_fps <= 0:
        raise ValueError(f"processed_fps={processed_fps}, expected > 0")
    return NS_PER_S // processed_fps
