"""The outcome of one landing: `LandingResult`, the fields of ``hil land --json``.

Its words live here too: `LandingResult.outcome` is the result line of ``hil land``'s
and ``hil up``'s summaries and of every failed run in a suite's reports (the reason
in words: what the controller was following, how far from the platform),
`LandingResult.miss` the JUnit failure of a miss. `FLY_AWAY_M` is the excursion
that flags a run as a fly-away (docs/decisions.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from hil import __version__

__all__ = ["FLY_AWAY_M", "ON_TARGET_M", "LandingResult", "is_fly_away"]

#: A run is a fly-away when, after the detector first saw something, the aircraft
#: got this much farther from the platform than it was at that first sight, m
#: (docs/decisions.md: a normal approach only closes in; a chase of red ground or a
#: distractor opens tens of metres).
FLY_AWAY_M = 5.0
#: An estimate whose ground point is within this of the platform's true centre
#: was following the platform (the platform's half-diagonal, 0.71 m, plus the
#: estimate's error at the start altitudes), m; farther, it followed something else.
ON_TARGET_M = 2.0


def is_fly_away(excursion_m: float, first_seen_distance_m: float) -> bool:
    """Whether an excursion flags a fly-away (`FLY_AWAY_M` beyond the first sight).

    Args:
        excursion_m: Largest aircraft-platform distance after first sight (NaN: unknown).
        first_seen_distance_m: That distance at first sight.

    Returns:
        True when the aircraft got more than `FLY_AWAY_M` farther away.
    """
    growth = excursion_m - first_seen_distance_m
    return math.isfinite(growth) and growth > FLY_AWAY_M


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
        first_seen_s: Stream time of the first frame on which the detector found
            something (NaN: never, or not known, as from ``hil up``).
        first_seen_distance_m: Horizontal aircraft-platform distance (simulator
            truth) at that first sight.
        excursion_m: The largest horizontal aircraft-platform distance from the
            first sight to the end (truth, sampled at every processed frame).
        fly_away: `excursion_m` exceeded `first_seen_distance_m` by `FLY_AWAY_M`.
        end_distance_m: Horizontal aircraft-platform distance at the end (truth).
        estimate_error_m: Distance between the ground point of the controller's
            last target estimate and the platform's true centre at that frame's
            capture (NaN: it never had one): where the controller was heading.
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
    first_seen_s: float = math.nan
    first_seen_distance_m: float = math.nan
    excursion_m: float = math.nan
    fly_away: bool = False
    end_distance_m: float = math.nan
    estimate_error_m: float = math.nan
    version: str = __version__

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict (NaN becomes None)."""
        out: dict[str, object] = asdict(self)
        for key, value in out.items():
            if isinstance(value, float) and not math.isfinite(value):
                out[key] = None
        return out

    def outcome(self) -> str:
        """Where the landing ended and, when it failed, why, in words.

        The result line of ``hil land`` and ``hil up``, and the reason of a failed
        run in the suite's summary, JUnit and HTML reports.

        Returns:
            E.g. ``landed inside the target: 3.2 cm from the platform centre``,
            ``landed off the platform: 9.1 m from the platform centre``, ``did not
            land within 75.0 s (timeout): never saw the target``, or ``did not land
            within 75.0 s (timeout) in TRACKING, following a red object 70.2 m from
            the platform, the aircraft 69.8 m from it``; a fly-away says so at the end.
        """
        if not self.landed:
            return self._timeout() + self._fly_away()
        if self.inside_target:
            where = "inside the target"
        elif self.on_platform:
            where = "on the platform, outside the target"
        else:
            where = "off the platform"
        return f"landed {where}: {_length(self.deviation_m)} from the platform centre" + (
            self._fly_away()
        )

    def miss(self) -> str:
        """Why a landing outside the target failed, as a JUnit ``<failure>`` says it.

        Returns:
            E.g. ``landed 42.0 cm from the centre, outside the target (on the
            platform)``, or the timeout as `outcome` words it.
        """
        if not self.landed:
            return self._timeout() + self._fly_away()
        where = "on the platform" if self.on_platform else "off the platform"
        return (
            f"landed {_length(self.deviation_m)} from the centre, outside the target ({where})"
            + self._fly_away()
        )

    def _timeout(self) -> str:
        head = f"did not land within {self.time_s:.1f} s (timeout)"
        if self.frames_processed > 0 and self.target_lost_frames >= self.frames_processed:
            return f"{head}: never saw the target"
        aircraft = (
            f", the aircraft {_length(self.end_distance_m)} from it"
            if math.isfinite(self.end_distance_m)
            else ""
        )
        if not math.isfinite(self.estimate_error_m):
            return f"{head}, final phase {self.final_phase}"
        if self.estimate_error_m > ON_TARGET_M:
            what = "a red object" if self.detector == "hsv" else "an object"
            return (
                f"{head} in {self.final_phase}, following {what} "
                f"{_length(self.estimate_error_m)} from the platform{aircraft}"
            )
        return (
            f"{head} in {self.final_phase}, following the platform (estimate "
            f"{_length(self.estimate_error_m)} off){aircraft}"
        )

    def _fly_away(self) -> str:
        if not self.fly_away:
            return ""
        return (
            f"; fly-away: up to {_length(self.excursion_m)} from the platform after first "
            f"sight at {_length(self.first_seen_distance_m)}"
        )


def _length(metres: float) -> str:
    """A distance in the unit a reader expects: cm under a metre, m above."""
    if not math.isfinite(metres):
        return "-"
    return f"{100 * metres:.1f} cm" if abs(metres) < 1.0 else f"{metres:.1f} m"
