"""The outcome of one landing: `LandingResult`, the fields of ``hil land --json``.

Its words live here too: `LandingResult.outcome` is the result line of ``hil land``'s
and ``hil up``'s summaries, `LandingResult.miss` the JUnit failure of a miss.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from hil import __version__

__all__ = ["LandingResult"]


@dataclass(frozen=True, slots=True)
class LandingResult:
    """The outcome of one landing (the fields of ``hil land --json``).

    Attributes:
        scenario: Scenario name.
        seed: Seed used.
        policy: Policy name.
        geometry: ``linear`` or ``exact``.
        landed: Touchdown happened before the timeout.
        inside_target: Touchdown inside the 60x60 cm target.
        on_platform: Touchdown on the 100x100 cm platform.
        deviation_m: Horizontal distance from the platform centre at touchdown
            (NaN when it did not land).
        dx_m: Touchdown offset along the platform's heading.
        dy_m: Touchdown offset to the platform's left.
        time_s: Stream time of touchdown (or of the timeout).
        frames_processed: Frames the pipeline processed.
        target_lost_frames: Processed frames on which the target was not seen.
        bbox_rejected: Frames whose detector box the geometry rejected.
        final_phase: Controller phase at the end.
        digest: sha256 of the output stream (docs/architecture.md §4).
        wall_s: Wall-clock duration of the run (not part of the digest).
        detector: The detector spec (`hil.detect.registry`): ``hsv``, or an ONNX path.
        version: hil version.
    """

    scenario: str
    seed: int
    policy: str
    geometry: str
    landed: bool
    inside_target: bool
    on_platform: bool
    deviation_m: float
    dx_m: float
    dy_m: float
    time_s: float
    frames_processed: int
    target_lost_frames: int
    bbox_rejected: int
    final_phase: str
    digest: str
    wall_s: float
    detector: str = "hsv"
    version: str = __version__

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict (NaN becomes None)."""
        out: dict[str, object] = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out

    def outcome(self) -> str:
        """Where the landing ended, as the summaries of ``hil land`` and ``hil up`` say it.

        Returns:
            E.g. ``landed inside the target: 3.2 cm from the platform centre``, or
            ``did not land within 75.0 s (timeout), final phase DESCEND``.
        """
        if not self.landed:
            return self._timeout()
        if self.inside_target:
            where = "inside the target"
        elif self.on_platform:
            where = "on the platform, outside the target"
        else:
            where = "off the platform"
        return f"landed {where}: {100 * self.deviation_m:.1f} cm from the platform centre"

    def miss(self) -> str:
        """Why a landing outside the target failed, as a JUnit ``<failure>`` says it.

        Returns:
            E.g. ``landed 42.0 cm from the centre, outside the target (on the
            platform)``, or the timeout as `outcome` words it.
        """
        if not self.landed:
            return self._timeout()
        where = "on the platform" if self.on_platform else "off the platform"
        cm = 100 * self.deviation_m
        return f"landed {cm:.1f} cm from the centre, outside the target ({where})"

    def _timeout(self) -> str:
        return f"did not land within {self.time_s:.1f} s (timeout), final phase {self.final_phase}"
