"""The hand-written baseline controller: the reference later releases regress against.

It reads exactly what the neural policy reads (``[θ/180, (d2+2.5)/30, h/7]``) and
answers with the same four discrete branches, so the two are interchangeable in
the policy slot. It is memoryless, like the paper's MLP.

From the observation it rebuilds the target's offset, assuming the gimbal keeps the
target vertically centred (φ ≈ 0, which the controller's gimbal tracking ensures):
``forward = d1 = d2·cos θ`` and ``right = tan θ · sqrt(h² + d1²)`` (see
`hil.core.geometry.relative_position` with φ = 0). Then, per branch:

* side / forward: move towards the target when the offset exceeds a dead band that
  grows with height (pixel noise grows with range);
* altitude: descend only while the horizontal offset is within an alignment cone
  (a radius growing with height), otherwise hold height;
* yaw: turn towards the target only when it is far off to a side, to keep it in view.

It declares ``feed_forward``: the controller adds the platform's estimated velocity
to its ±v branches in TRACKING and holds height while the relative velocity is
large (`hil.core.controller`), so it catches platforms faster than its branches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from hil.core.command import Action
from hil.core.observation import denormalize

__all__ = ["BaselineParams", "BaselinePolicy"]


@dataclass(frozen=True, slots=True)
class BaselineParams:
    """Tuning of the baseline controller.

    Attributes:
        deadband_m: Horizontal dead band at zero height; inside it, no move.
        deadband_per_m: Growth of the dead band per metre of height.
        align_radius_m: Horizontal offset below which descending is allowed, at
            zero height.
        align_per_m: Growth of the alignment radius per metre of height.
        yaw_threshold_deg: |θ| beyond which the baseline turns towards the target.
        yaw_min_range_m: Only turn when the target is at least this far away
            (close in, sideways moves are cheaper than turning).
    """

    deadband_m: float = 0.03
    deadband_per_m: float = 0.01
    align_radius_m: float = 0.15
    align_per_m: float = 0.12
    yaw_threshold_deg: float = 25.0
    yaw_min_range_m: float = 3.0


def _towards(offset: float, deadband: float, positive: int, negative: int) -> int:
    """Choose the branch value that reduces ``offset``, or 0 inside the dead band."""
    if offset > deadband:
        return positive
    if offset < -deadband:
        return negative
    return 0


@dataclass(frozen=True, slots=True)
class BaselinePolicy:
    """Geometric bang-bang controller over the paper's observation."""

    params: BaselineParams = BaselineParams()

    @property
    def name(self) -> str:
        """Name reported in summaries."""
        return "baseline"

    @property
    def feed_forward(self) -> bool:
        """The controller adds the platform's velocity to these branches in TRACKING.

        They are a correction around it (``ControllerParams.tracking_feed_forward``):
        the dead bands and the alignment cone hold relative to a moving platform.
        """
        return True

    def act(self, observation: Sequence[float]) -> Action:
        """Choose the four branches for one observation."""
        theta_deg, d2, h = denormalize((observation[0], observation[1], observation[2]))
        p = self.params
        theta = math.radians(theta_deg)
        forward = d2 * math.cos(theta)
        right = math.tan(theta) * math.hypot(h, forward)
        deadband = p.deadband_m + p.deadband_per_m * max(h, 0.0)
        align = p.align_radius_m + p.align_per_m * max(h, 0.0)
        yaw = 0
        if abs(theta_deg) > p.yaw_threshold_deg and abs(d2) > p.yaw_min_range_m:
            yaw = 1 if theta_deg > 0 else 2
        return Action(
            yaw=yaw,
            altitude=2 if math.hypot(forward, right) <= align else 0,
            forward=_towards(forward, deadband, 1, 2),
            side=_towards(right, deadband, 1, 2),
        )
