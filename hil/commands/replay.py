"""Replay a log's frames through the current pipeline."""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from hil.argtypes import in_bound
from hil.commands.options import (
    add_detector_argument,
    add_geometry_argument,
    add_json_argument,
    add_policy_argument,
    add_quiet_argument,
    add_rate_argument,
    add_topic_map_argument,
)
from hil.errors import UsageError
from hil.live import add_foxglove_arguments, check_foxglove_options, watch_rate
from hil.tomltable import Bound

if TYPE_CHECKING:
    from hil.pipeline import StepResult
    from hil.replay import ReplayResult

__all__ = ["REPLAY_BOUNDS", "add_arguments", "run"]

#: The range of each number option (1e300 s overflowed the clock; ``--rate``'s range is
#: `hil.commands.options.add_rate_argument`'s).
REPLAY_BOUNDS: dict[str, Bound] = {
    "--start, --end": Bound(0.0, 1e9, "s", "about 31 years of log"),
    "--speed": Bound(0.05, 15.0, "m/s", "the DJI horizontal limit, as [uav] speed_mps"),
    "--join-timeout": Bound(1.0, 3600.0, "s", "an hour for the ROS controller to start"),
}
_WINDOW = in_bound(REPLAY_BOUNDS["--start, --end"])
_THE_LOGS = "unless the log names one"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil replay``'s options."""
    parser.add_argument("log", help="MCAP file, ROS 1 bag or ROS 2 bag folder")
    parser.add_argument("--start", type=_WINDOW, help="window start, s from the log start")
    parser.add_argument("--end", type=_WINDOW, help="window end, s from the log start")
    parser.add_argument(
        "--cold",
        action="store_true",
        help="start the window cold (default: warm up on the frames before --start)",
    )
    add_topic_map_argument(parser)
    parser.add_argument(
        "--topics", metavar="T1,T2", help="read only these topics (camera and telemetry included)"
    )
    add_policy_argument(parser)
    add_geometry_argument(parser, default=None, when=_THE_LOGS)
    add_detector_argument(parser, default=None, when=_THE_LOGS)
    parser.add_argument(
        "--speed",
        type=in_bound(REPLAY_BOUNDS["--speed"]),
        help="branch speed, 0.05-15 m/s (default: the log's)",
    )
    parser.add_argument("--out", metavar="PATH.mcap", help="write recorded + replayed streams")
    parser.add_argument("--force", action="store_true", help="let --out overwrite a file")
    parser.add_argument("--strict", action="store_true", help="make a bad record fatal")
    parser.add_argument("--expect-digest", metavar="HEX", help="exit 1 when the digest differs")
    parser.add_argument(
        "--fail-on-divergence", action="store_true", help="exit 1 when any frame's outputs differ"
    )
    parser.add_argument(
        "--ros1",
        action="store_true",
        help="play the ROS 1 bag to the ROS controller that joins the master, in lockstep, "
        "and compare its setpoints with the log's (docs/ros1.md)",
    )
    parser.add_argument(
        "--join-timeout",
        type=in_bound(REPLAY_BOUNDS["--join-timeout"]),
        default=60.0,
        help="with --ros1: seconds to wait for the controller (default 60)",
    )
    add_json_argument(parser)
    add_quiet_argument(parser)
    add_foxglove_arguments(parser)
    add_rate_argument(parser, unwatched="as fast as it goes")


def run(args: argparse.Namespace) -> int:
    """Run ``hil replay``.

    Returns:
        0, or 1 with ``--fail-on-divergence`` when a frame's outputs differ from the
        recorded ones or with ``--expect-digest`` when the digest is another.
    """
    from hil.policy.registry import load_policy
    from hil.progress import progress
    from hil.replay import replay, write_replay

    check_foxglove_options(args, "hil replay")
    if args.ros1:
        return _run_ros1(args)
    if args.start is not None and args.end is not None and args.end <= args.start:
        raise UsageError(f"hil replay: --end {args.end:g} must be after --start {args.start:g}")
    kwargs = {
        "speed_mps": args.speed,
        "geometry": args.geometry,
        "topic_map": args.topic_map,
        "start_s": args.start,
        "end_s": args.end,
        "rate": watch_rate(args.rate, watched=args.foxglove is not None),
        "only_topics": None if args.topics is None else [t for t in args.topics.split(",") if t],
        "strict": args.strict,
        "policy": load_policy(args.policy),
        "detector": args.detector,
        "warm_up": not args.cold,
    }
    if args.foxglove is not None:
        from hil.live import endpoint

        endpoint(args.foxglove)  # a bad one is one line before anything is written
    with (
        progress("replay", total=None, unit="frames", quiet=args.quiet) as bar,
        contextlib.ExitStack() as stack,
    ):
        watchers: list[Callable[..., None]] = []
        if bar.enabled:
            done = iter(range(1, 2**63))
            watchers.append(lambda *_: bar.update(next(done)))
        if args.foxglove is not None:
            watchers.append(_replay_view(stack, args.log, args.foxglove, args.foxglove_wait))
        if watchers:
            kwargs["on_step"] = lambda *a: [watch(*a) for watch in watchers]
        if args.out:
            result = write_replay(args.log, args.out, overwrite=args.force, **kwargs)
        else:
            result = replay(args.log, **kwargs)
    _print(result, args.json)
    if args.fail_on_divergence and result.divergent_frames:
        print(f"{result.divergent_frames} divergent frames", file=sys.stderr)
        return 1
    if args.expect_digest and args.expect_digest.lower() != result.digest:
        print(
            f"digest mismatch: expected {args.expect_digest}, replayed {result.digest}",
            file=sys.stderr,
        )
        return 1
    return 0


#: What ``--ros1`` replaces: the pipeline's options and the outputs it alone writes.
_NOT_WITH_ROS1 = (
    "start",
    "end",
    "topics",
    "policy",
    "geometry",
    "detector",
    "speed",
    "out",
    "expect_digest",
    "foxglove",
)


def _run_ros1(args: argparse.Namespace) -> int:
    """``hil replay --ros1``: the ROS controller decides; its setpoints are compared."""
    from hil.ros1_replay import replay_ros1

    plain = argparse.ArgumentParser()
    add_arguments(plain)
    defaults = vars(plain.parse_args([args.log]))
    given = [n for n in _NOT_WITH_ROS1 if getattr(args, n, None) != defaults.get(n)]
    if given:
        name = "--" + given[0].replace("_", "-")
        raise UsageError(
            f"hil replay: --ros1: {name} is the pipeline's: the ROS controller decides"
        )
    if args.topic_map is None:
        raise UsageError("hil replay: --ros1 needs --topic-map (the log's topics, e.g. dji-osdk)")
    body = replay_ros1(args.log, args.topic_map, join_timeout_s=args.join_timeout)
    if args.json:
        from hil.jsonout import dumps

        print(dumps("hil-replay-ros1", body))
    else:
        n, d = body["compared_frames"], body["divergent_frames"]
        print(
            f"{body['log']}: {n} frames compared with {body['decided_by']}, {d} divergent "
            f"({d / n:.0%}; tolerance {body['tolerance']:g} per axis), "
            f"{body['unanswered_frames']} unanswered"
        )
        if body["first_divergence"] is not None:
            f = body["first_divergence"]
            print(
                f"first divergence: stamp {f['stamp_ns']} {f['field']}: "
                f"recorded {f['recorded']}, replayed {f['replayed']}"
            )
    if args.fail_on_divergence and body["divergent_frames"]:
        print(f"{body['divergent_frames']} divergent frames", file=sys.stderr)
        return 1
    return 0


def _print(result: ReplayResult, as_json: bool) -> None:
    if as_json:
        from hil.jsonout import dumps

        body = result.to_json()
        body["log_format"] = body.pop("format")  # "format" names the document
        print(dumps("hil-replay", body))
    else:
        print(summary(result))


def _replay_view(
    stack: contextlib.ExitStack[Any], log: str, spec: str, wait_s: float
) -> Callable[..., None]:
    """``on_step`` of a replay served live to Foxglove (the view closes with ``stack``).

    Each frame as the log holds it, the log's own messages of the recording's other
    topics up to it (its state, outputs, timings, box: what the layout plots), the
    replayed outputs under ``/replay`` and the box the replay drew, at the frame's
    log time. The replay itself paces the frames (``--rate``, 1x when watched).
    """
    from hil import topics
    from hil.live import live_view
    from hil.log.reader import open_log
    from hil.msgs.cdr import encode
    from hil.record import RECORDED_TOPICS, annotation_message
    from hil.replay import REPLAY_PREFIX

    replayed = (*topics.DIGEST_TOPICS, topics.IMAGE_ANNOTATIONS)
    extra = {REPLAY_PREFIX + t: topics.TOPIC_TYPES[t] for t in replayed}
    live = stack.enter_context(live_view(spec, wait_s, "hil replay", {**RECORDED_TOPICS, **extra}))
    box_topic = REPLAY_PREFIX + topics.IMAGE_ANNOTATIONS
    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]
    # The frames come from the replay; the rest of the recording from a reader of its own.
    cameras = {topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW}
    others = [t for t in RECORDED_TOPICS if t not in cameras]
    reader = stack.enter_context(open_log(log))
    logged = iter(reader.messages(topics=others))
    pending: list[Any] = []
    last = [-1]

    def forward_until(t_ns: int) -> None:
        """Send the log's messages of the other topics logged up to ``t_ns``."""
        while True:
            msg = pending.pop() if pending else next(logged, None)
            if msg is None:
                return
            if msg.log_time_ns > t_ns:
                pending.append(msg)
                return
            if RECORDED_TOPICS.get(msg.topic) == msg.typename:
                live.write_message(
                    msg.topic, msg.typename, msg.data, msg.log_time_ns, msg.publish_time_ns
                )

    def show(result: StepResult, encoded: list[tuple[str, str, bytes]], frame: Any) -> None:
        t = last[0] = frame.log_time_ns
        forward_until(t)
        live.write_message(frame.topic, frame.typename, frame.data, t, frame.publish_time_ns)
        for topic, typename, data in encoded:
            live.write_message(REPLAY_PREFIX + topic, typename, data, t, t)
        box = encode(annotation_message(result), box_type)
        live.write_message(box_topic, box_type, box, t, t)

    # The last frame's recorded outputs come after it (the decision's latency): sent
    # before the view closes, up to a second past the last frame (not past a window).
    def flush() -> None:
        if last[0] >= 0:
            forward_until(last[0] + 1_000_000_000)

    stack.callback(flush)
    return show


def summary(r: ReplayResult) -> str:
    """The text ``hil replay`` prints: the frames compared, what differs and why."""
    from hil.replay.session import WARM_UP_NOTE
    from hil.replay.settings import SPEED_DEFAULTED

    lines = [f"hil replay: {r.log} ({r.format}), detector {r.detector}"]
    # What the replay assumed comes first: a default speed alone makes most frames differ.
    lines += [f"  assumed     {note}" for note in r.notes if not note.startswith(WARM_UP_NOTE)]
    lines += [
        f"  frames      {r.frames} in the window, {r.frames_processed} processed, "
        f"{r.frames_without_telemetry} without telemetry",
        f"  compared    {r.compared_frames} frames with recorded outputs, "
        f"{r.divergent_frames} divergent",
    ]
    if r.frames_warm_up:
        lines.insert(
            -1,
            f"  warm-up     {r.frames_warm_up} frames before the window replayed, not compared",
        )
    for topic, n in r.divergent_by_topic.items():
        if n:
            lines.append(f"    {topic:<24} {n} frames differ")
    if r.first_divergence is not None:
        d = r.first_divergence
        lines.append(
            f"  first diff  t={d.stamp_ns / 1e9:.3f} s frame {d.frame_seq} {d.topic} {d.field}: "
            f"recorded {d.recorded!r}, replayed {d.replayed!r}"
        )
    spans = [float(str(e["telemetry_span_s"])) for e in r.divergences if "telemetry_span_s" in e]
    if spans:
        lines.append(
            f"    cause     the state is interpolated to each frame's stamp (docs/field-logs.md): "
            f"over at most {max(spans):.3f} s at the divergent frames"
        )
    speed = next((n for n in r.notes if n.startswith(SPEED_DEFAULTED)), None)
    if r.divergent_frames and speed is not None:
        lines.append(
            "    cause     the log records no speed: replayed at the default branch speed "
            "(above); give the recording's with --speed M/S"
        )
    after = {e["frame_seq"] for e in r.divergences if e.get("recorded_frames_skipped_before")}
    if after:
        lines.append(
            f"    cause     {len(after)} divergent frames come after recorded frames that were "
            "not replayed (the controller's state differs from then on)"
        )
    if r.not_replayed:
        why = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(r.not_replayed.items()))
        lines.append(f"  not replayed {r.recorded_not_replayed} recorded frames: {why}")
    if r.frames_with_nan_telemetry:
        lines += [f"  telemetry   {n}" for n in r.notes if "NaN telemetry" in n]
    if r.frames_in_telemetry_gap or r.telemetry_gaps:
        lines.append(
            f"  telemetry   {len(r.telemetry_gaps)} gaps over the map's max_gap_s, "
            f"{r.frames_in_telemetry_gap} frames in them skipped"
        )
        for g in r.telemetry_gaps[:10]:
            lines.append(
                f"    {g['field']:<9} {g['topic']} at {g['start_s']:.3f} s: {g['length_s']:.3f} s"
            )
    if r.frame_gaps or r.out_of_order_frames:
        lines.append(
            f"  camera      {len(r.frame_gaps)} gaps (dropped frames), "
            f"{r.out_of_order_frames} frames out of order"
        )
        for fg in r.frame_gaps[:10]:
            lines.append(f"    at {fg['start_s']:.3f} s: {fg['length_s']:.3f} s")
    if r.frames_lost:
        lines.append(f"  lost        {r.frames_lost} camera frames ({r.lost_source} gaps)")
    if r.problems:
        lines.append(f"  problems    {r.problems} bad records counted and skipped")
    lines.append(f"  digest      {r.digest}")
    fps = (r.frames / r.wall_s) if r.wall_s > 0 else float("inf")
    lines.append(f"  wall        {r.wall_s:.2f} s ({fps:.0f} frames/s)")
    return "\n".join(lines)
