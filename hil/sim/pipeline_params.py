"""A scenario's ``[pipeline]`` table: the latencies, rate and frame drops of the loop.

::

    [pipeline]
    camera_latency_ms = 120                                  # capture -> frame at the runner
    process_latency_ms = {dist = "normal", mean = 50, sd = 8} # frame -> command decided
    command_latency_ms = {dist = "lognormal", mean = 40, sd = 15}  # decided -> acting
    processed_fps = 8                                        # the runner's rate
    frame_drop_rate = 0.05                                   # frames that never arrive

Each latency is a constant (ms), or a distribution drawn per camera frame from the
run's seed (`hil.sim.pipeline_timing`): ``normal`` and ``lognormal`` with the
latency's own ``mean`` and ``sd`` in ms, or ``empirical`` with ``samples`` in ms
(drawn uniformly: a measured profile); a draw below 0 is 0. A scenario without the
table, or with every knob at its default, flies exactly as before (same digest).
The timing rule is `hil.core.latency`'s.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Literal

from hil.core.schedule import CAMERA_FPS, PROCESSED_FPS
from hil.tomltable import BadValueError, Bound, Checker

__all__ = [
    "PIPELINE_BOUNDS",
    "PIPELINE_KEYS",
    "LatencyDist",
    "PipelineParams",
    "latency_toml",
    "pipeline_table",
]

DistKind = Literal["constant", "normal", "lognormal", "empirical"]

#: The range of the ``[pipeline]`` numbers (README.md, "Scenarios").
PIPELINE_BOUNDS: dict[str, Bound] = {
    "[pipeline] latency_ms mean, sd, samples": Bound(
        0.0, 10_000.0, "ms", "10 s: a link that stalls"
    ),
    "[pipeline] latency_ms samples count": Bound(
        1, 10_000, "samples", "a 20 min profile at 8 FPS", integer=True
    ),
    "[pipeline] processed_fps": Bound(
        1, CAMERA_FPS, "FPS", "at most the camera's 30 FPS", integer=True
    ),
    "[pipeline] frame_drop_rate": Bound(0.0, 1.0, "", "some frames must arrive", hi_open=True),
}
_MS = PIPELINE_BOUNDS["[pipeline] latency_ms mean, sd, samples"]
_COUNT = PIPELINE_BOUNDS["[pipeline] latency_ms samples count"]


@dataclass(frozen=True, slots=True)
class LatencyDist:
    """One latency: a constant or a distribution, in ms.

    Attributes:
        kind: ``constant``, ``normal``, ``lognormal`` or ``empirical``.
        mean_ms: The constant, or the distribution's mean.
        sd_ms: The standard deviation (normal, lognormal).
        samples_ms: The empirical profile's samples.
    """

    kind: DistKind = "constant"
    mean_ms: float = 0.0
    sd_ms: float = 0.0
    samples_ms: tuple[float, ...] = ()

    @property
    def is_zero(self) -> bool:
        """The latency is a constant 0."""
        return self.kind == "constant" and self.mean_ms == 0.0

    @property
    def is_random(self) -> bool:
        """The latency needs a random draw per frame."""
        return self.kind != "constant"


_DIST_WORDS = (
    f"a number in {_MS.interval} ms, or a table {{dist = 'normal' or 'lognormal', "
    f"mean = ms, sd = ms}} or {{dist = 'empirical', samples = [ms, ...]}}, every ms in "
    f"{_MS.interval}"
)


def _ms(value: Any) -> float:
    if not _MS.contains(value):
        raise BadValueError(_DIST_WORDS)
    return float(value)


def _latency(value: Any) -> LatencyDist:
    """A ``*_latency_ms`` value: a number, or a distribution's table."""
    if not isinstance(value, dict):
        return LatencyDist(mean_ms=_ms(value))
    dist = value.get("dist")
    if dist in ("normal", "lognormal") and set(value) == {"dist", "mean", "sd"}:
        mean, sd = _ms(value["mean"]), _ms(value["sd"])
        if dist == "lognormal" and mean == 0.0 and sd > 0.0:
            raise BadValueError(_DIST_WORDS + ", a lognormal's mean > 0", repr(value))
        return LatencyDist(dist, mean, sd)
    if dist == "empirical" and set(value) == {"dist", "samples"}:
        samples = value["samples"]
        if not isinstance(samples, list) or not _COUNT.contains(len(samples)):
            raise BadValueError(_DIST_WORDS + f", {_COUNT.interval} samples")
        return LatencyDist("empirical", samples_ms=tuple(_ms(s) for s in samples))
    raise BadValueError(_DIST_WORDS)


#: The ``[pipeline]`` keys and their checkers.
PIPELINE_KEYS: dict[str, Checker[Any]] = {
    "camera_latency_ms": _latency,
    "process_latency_ms": _latency,
    "command_latency_ms": _latency,
    "processed_fps": PIPELINE_BOUNDS["[pipeline] processed_fps"].check,
    "frame_drop_rate": PIPELINE_BOUNDS["[pipeline] frame_drop_rate"].check,
}


@dataclass(frozen=True, slots=True)
class PipelineParams:
    """The loop's latencies, rate and drops (the ``[pipeline]`` table).

    Attributes:
        camera_latency_ms: Capture → the frame at the runner.
        process_latency_ms: The frame at the runner → its command decided.
        command_latency_ms: Decided → the command acting on the aircraft.
        processed_fps: The runner's processing rate.
        frame_drop_rate: The chance that a camera frame never reaches the runner.
    """

    camera_latency_ms: LatencyDist = field(default_factory=LatencyDist)
    process_latency_ms: LatencyDist = field(default_factory=LatencyDist)
    command_latency_ms: LatencyDist = field(default_factory=LatencyDist)
    processed_fps: int = PROCESSED_FPS
    frame_drop_rate: float = 0.0

    @property
    def latencies(self) -> tuple[LatencyDist, LatencyDist, LatencyDist]:
        """Camera, process and command latencies, in that order."""
        return self.camera_latency_ms, self.process_latency_ms, self.command_latency_ms

    @property
    def is_default(self) -> bool:
        """No knob is set: the loop has no latency and takes frames at 8 FPS."""
        return self == PipelineParams()


def latency_toml(dist: LatencyDist) -> Any:
    """A latency as its TOML value reads (`hil.sim.scenario.scenario_toml`)."""
    if dist.kind == "constant":
        return dist.mean_ms
    if dist.kind == "empirical":
        return {"dist": "empirical", "samples": list(dist.samples_ms)}
    return {"dist": dist.kind, "mean": dist.mean_ms, "sd": dist.sd_ms}


def pipeline_table(params: PipelineParams) -> dict[str, Any]:
    """The knobs as the ``[pipeline]`` table reads, every key (plain TOML/JSON data)."""
    return {
        f.name: latency_toml(v) if isinstance(v, LatencyDist) else v
        for f in fields(params)
        for v in (getattr(params, f.name),)
    }
