"""What a replay returns (``hil replay --json``, docs/json.md) and the error it raises."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from hil.detect.registry import DEFAULT_DETECTOR
from hil.errors import HilError

__all__ = ["Divergence", "ReplayError", "ReplayResult"]


class ReplayError(HilError):
    """A log that cannot be replayed (no camera topic, no telemetry...)."""


@dataclass(frozen=True, slots=True)
class Divergence:
    """Where a replayed output first differs from the recorded one.

    Attributes:
        stamp_ns: Capture stamp of the frame.
        frame_seq: Its sequence number.
        topic: The output stream.
        field: The first differing field (dotted path).
        recorded: The recorded value.
        replayed: The replayed value.
    """

    stamp_ns: int
    frame_seq: int
    topic: str
    field: str
    recorded: object
    replayed: object


@dataclass(frozen=True, slots=True)
class ReplayResult:
    """The outcome of a replay (``hil replay --json``).

    Attributes:
        log: Path of the log.
        format: Its format.
        frames: Camera frames in the window.
        frames_processed: Frames run through the pipeline.
        frames_without_telemetry: Frames skipped for lack of telemetry.
        digest: sha256 of the replayed output stream.
        compared_frames: Processed frames that had recorded outputs to compare.
        divergent_frames: Of those, frames where any output differs.
        divergent_by_topic: Count of differing frames per output stream.
        first_divergence: The first difference, or None.
        problems: Bad records counted and skipped (by the reader, or frames whose
            image could not be used).
        recorded_not_replayed: Frames the recording processed that the replay could
            not (no telemetry, unusable image).
        wall_s: Wall-clock duration.
        notes: What the replay assumed (defaults it fell back to).
        detector: The detector replayed (its spec, `hil.detect.registry`).
        frames_in_telemetry_gap: Frames skipped because they fall in a telemetry
            gap longer than the map's ``max_gap_s`` (a ``[telemetry]`` section).
        frames_with_nan_telemetry: Frames skipped because their state holds NaN
            or inf (a note names the topic and the first time).
        telemetry_gaps: Those gaps: ``field``, ``topic``, ``start_s`` (from the log
            start) and ``length_s``.
        frame_gaps: Gaps between consecutive camera frames (by stamp) longer than
            three frame periods (dropped frames): ``start_s``, ``length_s``.
        out_of_order_frames: Camera frames stamped before the frame logged before.
        divergences: Every divergent frame's first difference per output stream:
            ``stamp_s`` (from the log start), ``frame_seq``, ``topic``, ``field``,
            ``recorded``, ``replayed``; a replay through a ``[telemetry]`` section
            adds the state it interpolated (``telemetry``) and the widest interval
            it interpolated over (``telemetry_span_s``); every entry says how many
            recorded frames before it were not replayed
            (``recorded_frames_skipped_before``: the controller's state then differs).
        not_replayed: Why recorded frames were not replayed: ``no_frame`` (the
            recorded frame is not in the log: dropped), ``telemetry_gap``,
            ``no_telemetry``, ``nan_telemetry``, ``bad_image``.
        frames_lost: Camera frames in the window missing from the log's sequence
            numbers (`hil.log.info.sequence_lost`: a ROS 1 bag's ``header.seq``, an
            MCAP's ``sequence``), as ``hil info`` counts them; None when the log
            numbers nothing.
        lost_source: What ``frames_lost`` counts from: ``header-seq``,
            ``mcap-sequence``, or None.
        frames_warm_up: Frames before the window's start run through the pipeline,
            not compared nor in the digest, to warm the controller's state up.
    """

    log: str
    format: str
    frames: int
    frames_processed: int
    frames_without_telemetry: int
    digest: str
    compared_frames: int
    divergent_frames: int
    divergent_by_topic: dict[str, int]
    first_divergence: Divergence | None
    problems: int
    recorded_not_replayed: int = 0
    wall_s: float = 0.0
    notes: list[str] = field(default_factory=list)
    detector: str = DEFAULT_DETECTOR
    frames_in_telemetry_gap: int = 0
    frames_with_nan_telemetry: int = 0
    telemetry_gaps: list[dict[str, object]] = field(default_factory=list)
    frame_gaps: list[dict[str, float]] = field(default_factory=list)
    out_of_order_frames: int = 0
    divergences: list[dict[str, object]] = field(default_factory=list)
    not_replayed: dict[str, int] = field(default_factory=dict)
    frames_lost: int | None = None
    lost_source: str | None = None
    frames_warm_up: int = 0

    def to_json(self) -> dict[str, object]:
        """Return a JSON-ready dict."""
        out = asdict(self)
        if self.first_divergence is not None:
            fd = out["first_divergence"]
            for key in ("recorded", "replayed"):
                fd[key] = _jsonable(fd[key])
        for d in out["divergences"]:
            for key in ("recorded", "replayed"):
                d[key] = _jsonable(d[key])
        return out


def _jsonable(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, int | float | str | bool) or value is None:
        return value
    return repr(value)
