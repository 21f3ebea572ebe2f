"""hil: a hardware-in-the-loop harness for a camera-only UAV landing controller.

The controller is the one of Piponidis et al. (KIOS): a red helipad detector,
bounding-box geometry, a discrete policy and DJI virtual-stick commands at 8
processed frames per second. hil runs it closed-loop against a simulated DJI
Mavic Air, records and replays its streams, and checks its latency budget.
"""

from __future__ import annotations

__all__ = ["__version__"]

__version__ = "0.1.0"
