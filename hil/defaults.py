"""What every command uses unless told otherwise: the detector, the policy, the geometry.

One home, so that the registries (`hil.detect.registry`, `hil.policy.registry`), the
options of every command (`hil.commands.options`) and the nodes' own options agree,
and so that the command line can name the defaults without importing a detector.
"""

from __future__ import annotations

__all__ = ["DEFAULT_DETECTOR", "DEFAULT_GEOMETRY", "DEFAULT_POLICY", "DEVICES", "GEOMETRIES"]

#: The detector every command and node uses unless told otherwise: the CNN's box with
#: the colour mask's edge (`hil.detect.fused`; docs/detectors.md says why).
DEFAULT_DETECTOR = "fused"
#: The controller every command and node flies unless told otherwise.
DEFAULT_POLICY = "baseline"
#: Bounding box to bearing and distance: the paper's linear approximation or the exact model.
GEOMETRIES: tuple[str, ...] = ("linear", "exact")
#: The geometry unless told otherwise: the paper's.
DEFAULT_GEOMETRY = "linear"
#: Where a detector's and a policy network's inference may run (`hil.detect.device`).
DEVICES: tuple[str, ...] = ("auto", "cpu", "cuda")
