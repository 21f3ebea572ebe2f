"""The ``hil`` command.

Exit codes (docs/architecture.md §10): 0 success, 1 a failed verdict (the landing missed the
target), 2 bad input or usage. Bad input prints one line, ``error: <message>``, and
no traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

from hil import __version__
from hil.argtypes import (
    DETECTOR_HELP,
    GEOMETRY_HELP,
    POLICY_HELP,
    in_bound,
    number_above,
    number_at_least,
)
from hil.errors import HilError, UsageError
from hil.jsonout import dumps
from hil.live import add_foxglove_arguments
from hil.log.topic_presets import PRESETS
from hil.tomltable import SEED

if TYPE_CHECKING:
    from hil.detect.protocol import Detector
    from hil.pipeline import StepResult
    from hil.policy.protocol import Policy
    from hil.replay import ReplayResult
    from hil.results import LandingResult
    from hil.sim.scenario import Scenario

    #: `run_landing`'s ``on_step``: each processed frame's step and the world then.
    OnStep = Callable[[StepResult, Any], None]

__all__ = ["main"]

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

#: Modules that add subcommands (``add_commands(subparsers)``); kept light to import:
#: heavy imports belong inside the command functions.
_COMMAND_MODULES: tuple[str, ...] = (
    "hil.log.commands",
    "hil.report.commands",
    "hil.report.envelope_commands",
    "hil.commands.node",
    "hil.commands.up",
    "hil.bus.commands",
    "hil.learn.commands",
    "hil.learn.compress_command",
    "hil.learn.detector_command",
    "hil.policy.onnx_command",
    "hil.resim.commands",
    "hil.commands.plugins",
)


_POLICY_HELP = POLICY_HELP
_DETECTOR_HELP = DETECTOR_HELP
_DEVICE_HELP = "where the runner's detector and network run: auto (default), cpu or cuda"

#: ``hil --help``'s text: plain words, as a terminal shows them (no reST markup).
_DESCRIPTION = (
    "hil: a hardware-in-the-loop test harness, with record and replay, for a camera-only "
    "UAV landing controller."
)
_EPILOG = (
    "Exit codes: 0 success, 1 a failed verdict, 2 bad input or usage (one line, no "
    "traceback); hil log recover also exits 3 when some data was lost. "
    "HIL COMMAND --help describes each command."
)

_QUIET_HELP = "no progress on stderr (drawn only when stderr is a terminal)"

_seed = in_bound(SEED)
_positive = number_above(0.0, finite=True)
_non_negative = number_at_least(0.0, finite=True)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one-line `UsageError`s."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hil", description=_DESCRIPTION, epilog=_EPILOG)
    parser.add_argument("--version", action="version", version=f"hil {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    land = sub.add_parser("land", help="fly one closed-loop simulated landing")
    land.add_argument("--scenario", required=True, help="built-in name or path to a .toml")
    land.add_argument("--seed", type=_seed, help="overrides the scenario's [run] seed")
    land.add_argument(
        "--policy",
        default="baseline",
        help=_POLICY_HELP,
    )
    land.add_argument(
        "--geometry",
        choices=("linear", "exact"),
        default="linear",
        help=GEOMETRY_HELP,
    )
    land.add_argument("--detector", default="hsv", metavar="SPEC", help=_DETECTOR_HELP)
    land.add_argument("--json", action="store_true", help="print one JSON object")
    land.add_argument("--record", metavar="PATH.mcap", help="record every stream of the run")
    land.add_argument(
        "--all-frames", action="store_true", help="record every 30 FPS frame, not just processed"
    )
    land.add_argument("--force", action="store_true", help="let --record overwrite a file")
    land.add_argument("--quiet", action="store_true", help=_QUIET_HELP)
    add_foxglove_arguments(land)
    land.set_defaults(func=_cmd_land)

    rep = sub.add_parser("replay", help="replay a log's frames through the current pipeline")
    rep.add_argument("log", help="MCAP file, ROS 1 bag or ROS 2 bag folder")
    rep.add_argument("--rate", type=_positive, help="pace at R x real time (default: lockstep)")
    rep.add_argument("--start", type=_non_negative, help="window start, s from the log start")
    rep.add_argument("--end", type=_non_negative, help="window end, s from the log start")
    rep.add_argument(
        "--topic-map",
        metavar="FILE|PRESET",
        help=f"TOML naming the log's topics, or a preset: {', '.join(PRESETS)}",
    )
    rep.add_argument(
        "--topics", metavar="T1,T2", help="read only these topics (camera and telemetry included)"
    )
    rep.add_argument(
        "--policy",
        default="baseline",
        help=_POLICY_HELP,
    )
    rep.add_argument("--geometry", choices=("linear", "exact"), help="default: the log's")
    rep.add_argument(
        "--detector", metavar="SPEC", help="hsv, cnn or PATH.onnx (default: the log's, else hsv)"
    )
    rep.add_argument("--speed", type=_positive, help="branch speed, m/s (default: the log's)")
    rep.add_argument("--out", metavar="PATH.mcap", help="write recorded + replayed streams")
    rep.add_argument("--force", action="store_true", help="let --out overwrite a file")
    rep.add_argument("--strict", action="store_true", help="make a bad record fatal")
    rep.add_argument("--expect-digest", metavar="HEX", help="exit 1 when the digest differs")
    rep.add_argument(
        "--fail-on-divergence", action="store_true", help="exit 1 when any frame's outputs differ"
    )
    rep.add_argument("--json", action="store_true", help="print one JSON object")
    rep.add_argument("--quiet", action="store_true", help=_QUIET_HELP)
    add_foxglove_arguments(rep)
    rep.set_defaults(func=_cmd_replay)

    bud = sub.add_parser("budget", help="judge a log's stage timings against the FPS budget")
    bud.add_argument("log", nargs="?", help="a log carrying hil_msgs/msg/StageTiming")
    bud.add_argument(
        "--live",
        nargs="?",
        const="",
        metavar="LAUNCH",
        help="run hil up (optionally with LAUNCH.toml) and judge its timings instead",
    )
    bud.add_argument("--scenario", help="with --live: the scenario (default linear)")
    bud.add_argument("--seed", type=_seed, help="with --live: the seed")
    bud.add_argument("--detector", metavar="SPEC", help="with --live: " + _DETECTOR_HELP)
    bud.add_argument(
        "--device", choices=("auto", "cpu", "cuda"), help="with --live: " + _DEVICE_HELP
    )
    from hil.bus.config import add_zenoh_config_argument

    add_zenoh_config_argument(bud)  # used with --live
    bud.add_argument("--fps", type=_positive, default=8.0, help="processed frame rate (8)")
    bud.add_argument(
        "--stage-budget",
        action="append",
        default=[],
        metavar="STAGE=DURATION",
        help="e.g. detect=50ms; repeatable",
    )
    bud.add_argument("--json", action="store_true", help="print one JSON object")
    bud.set_defaults(func=_cmd_budget)

    scen = sub.add_parser("scenarios", help="list the built-in scenarios")
    scen.add_argument("--json", action="store_true", help="print a JSON list")
    scen.set_defaults(func=_cmd_scenarios)

    # Subpackages register their own commands: each module has
    # ``add_commands(sub)`` adding parsers whose ``func(args) -> int`` runs them.
    for name in _COMMAND_MODULES:
        module = importlib.import_module(name)
        if hasattr(module, "add_commands"):
            module.add_commands(sub)
            continue
        # hil/commands/<verb>.py: add_arguments and run, its docstring's first line the help.
        first = (module.__doc__ or "").strip().splitlines()[0].rstrip(".")
        verb = sub.add_parser(name.rsplit(".", 1)[1], help=first[0].lower() + first[1:])
        module.add_arguments(verb)
        verb.set_defaults(func=module.run)
    _describe(parser)
    return parser


def _describe(parser: argparse.ArgumentParser) -> None:
    """Give every subcommand without a description its one-line help as one.

    ``add_parser(help=...)`` shows in the parent's list only; without this a
    command's own ``--help`` would not say what it does.
    """
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                child = action.choices[choice.dest]
                if not child.description and choice.help:
                    child.description = choice.help[0].upper() + choice.help[1:] + "."
                _describe(child)


def _policy(spec: str) -> Policy:
    from hil.policy.registry import load_policy

    return load_policy(spec)


def _cmd_land(args: argparse.Namespace) -> int:
    from hil.detect.registry import load_detector
    from hil.sim.scenario import load_scenario

    if args.foxglove is not None:
        from hil.live import endpoint

        endpoint(args.foxglove)  # a bad one is one line before anything is written
    scenario = load_scenario(args.scenario)
    policy = _policy(args.policy)
    detector = load_detector(args.detector)
    with _landing_progress(scenario.timeout_s, args.quiet) as on_step:
        result = _fly(args, scenario, policy, detector, on_step)
    if args.json:
        print(dumps("hil-land", result.to_json()))
    else:
        print(_land_summary(result))
    return EXIT_OK if result.inside_target else EXIT_FAILED


@contextlib.contextmanager
def _landing_progress(timeout_s: float, quiet: bool) -> Iterator[OnStep | None]:
    """A bar of simulated time against the timeout, with the controller's phase.

    Yields the ``on_step`` callback of `run_landing`, or None when nothing is drawn
    (the loop then runs exactly as without a bar).
    """
    from hil.progress import progress

    with progress("landing", total=timeout_s, unit="s", quiet=quiet, fields=("phase",)) as bar:
        if not bar.enabled:
            yield None
            return

        def on_step(result: StepResult, _world: Any) -> None:
            bar.update(result.stamp_ns / 1e9, phase=result.output.phase.name)

        yield on_step


def _fly(
    args: argparse.Namespace,
    scenario: Scenario,
    policy: Policy,
    detector: Detector,
    on_step: OnStep | None,
) -> LandingResult:
    """Fly the landing, recording it with ``--record``, served live with ``--foxglove``."""
    from hil.core.camera import profile_by_name
    from hil.detect.registry import detector_device, detector_name
    from hil.land import run_landing
    from hil.log.writer import McapWriter
    from hil.record import LandingRecorder, recording_metadata

    if not args.record and args.foxglove is None:
        return run_landing(
            scenario, args.seed, policy, geometry=args.geometry, detector=detector, on_step=on_step
        )
    with contextlib.ExitStack() as stack:
        sinks: list[Any] = []
        writer = None
        if args.record:
            seed = scenario.seed if args.seed is None else args.seed
            meta = recording_metadata(
                scenario.name,
                args.scenario,  # the name or the path as given: no machine's absolute path
                seed,
                policy.name,
                args.geometry,
                scenario.uav.speed_mps,
                scenario.camera_profile,
                detector_name(detector),
                detector_device(detector)[0],
                start_time_ns=scenario.start_time_ns,
            )
            writer = stack.enter_context(
                McapWriter(args.record, overwrite=args.force, metadata=meta)
            )
            sinks.append(writer)
        if args.foxglove is not None:
            sinks.append(_serve(stack, args.foxglove, args.foxglove_wait, "hil land"))
        from hil.live import TeeSink

        profile = profile_by_name(scenario.camera_profile)
        recorder = LandingRecorder(
            TeeSink(sinks),
            profile,
            all_frames=args.all_frames,
            start_time_ns=scenario.start_time_ns,
        )
        result = run_landing(
            scenario,
            args.seed,
            policy,
            geometry=args.geometry,
            detector=detector,
            on_step=on_step,
            on_frame=recorder.record,
            on_camera=recorder.record_camera if args.all_frames else None,
        )
        if writer is not None:
            writer.write_metadata("hil.result", {k: str(v) for k, v in result.to_json().items()})
        return result


def _serve(
    stack: contextlib.ExitStack[Any],
    spec: str,
    wait_s: float,
    prog: str,
    extra: dict[str, str] | None = None,
) -> Any:
    """Start the Foxglove live view of ``--foxglove SPEC`` (closed with ``stack``).

    It advertises the recording's topics (and ``extra``) before the run, so that a
    client can subscribe before the first message.
    """
    from hil.live import FoxgloveSink, endpoint
    from hil.record import RECORDED_TOPICS

    host, port = endpoint(spec)
    channels = {**RECORDED_TOPICS, **(extra or {})}
    live = stack.enter_context(FoxgloveSink(host, port, channels=channels))
    print(f"{prog}: Foxglove live view on ws://{host}:{live.port}", file=sys.stderr, flush=True)
    if wait_s > 0 and not live.wait_for_subscriber(wait_s):
        print(f"{prog}: no Foxglove client subscribed within {wait_s:g} s", file=sys.stderr)
    return live


def _land_summary(r: LandingResult) -> str:
    if not r.landed:
        verdict = f"did not land within {r.time_s:.1f} s (timeout), final phase {r.final_phase}"
    else:
        where = (
            "inside the target"
            if r.inside_target
            else ("on the platform, outside the target" if r.on_platform else "off the platform")
        )
        verdict = f"landed {where}: {100 * r.deviation_m:.1f} cm from the platform centre"
    speed = r.time_s / r.wall_s if r.wall_s > 0 else float("inf")
    lines = [
        f"hil land: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}"
        f", detector {r.detector}",
        f"  result   {verdict}",
        f"  time     {r.time_s:.2f} s simulated in {r.wall_s:.2f} s wall "
        f"({real_time_factor(speed)} real time)",
        f"  frames   {r.frames_processed} processed at 8 FPS, "
        f"{r.target_lost_frames} with the target lost",
        f"  digest   {r.digest}",
        f"  verdict  {'PASS' if r.inside_target else 'FAIL'}",
    ]
    return "\n".join(lines)


def real_time_factor(speed: float) -> str:
    """``speed`` (simulated over wall seconds) as a summary prints it, e.g. ``0.28x``.

    Two significant figures below 10: a run slower than real time read as ``0x``.
    """
    if speed == float("inf"):
        return "infx"
    if speed >= 10:
        return f"{speed:.0f}x"
    return f"{speed:.2g}x"


def _cmd_replay(args: argparse.Namespace) -> int:
    from hil.replay import replay, write_replay

    if args.start is not None and args.end is not None and args.end <= args.start:
        raise UsageError(f"hil replay: --end {args.end:g} must be after --start {args.start:g}")
    kwargs = {
        "speed_mps": args.speed,
        "geometry": args.geometry,
        "topic_map": args.topic_map,
        "start_s": args.start,
        "end_s": args.end,
        "rate": args.rate,
        "only_topics": None if args.topics is None else [t for t in args.topics.split(",") if t],
        "strict": args.strict,
        "policy": _policy(args.policy),
        "detector": args.detector,
    }
    from hil.progress import progress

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
            from hil import topics
            from hil.replay import REPLAY_PREFIX

            replayed = (*topics.DIGEST_TOPICS, topics.IMAGE_ANNOTATIONS)
            extra = {REPLAY_PREFIX + t: topics.TOPIC_TYPES[t] for t in replayed}
            live = _serve(stack, args.foxglove, args.foxglove_wait, "hil replay", extra)
            watchers.append(_replay_view(live))
        if watchers:
            kwargs["on_step"] = lambda *a: [watch(*a) for watch in watchers]
        if args.out:
            result = write_replay(args.log, args.out, overwrite=args.force, **kwargs)
        else:
            result = replay(args.log, **kwargs)
    if args.json:
        body = result.to_json()
        body["log_format"] = body.pop("format")  # "format" names the document
        print(dumps("hil-replay", body))
    else:
        print(_replay_summary(result))
    if args.fail_on_divergence and result.divergent_frames:
        print(f"{result.divergent_frames} divergent frames", file=sys.stderr)
        return EXIT_FAILED
    if args.expect_digest and args.expect_digest.lower() != result.digest:
        print(
            f"digest mismatch: expected {args.expect_digest}, replayed {result.digest}",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def _replay_view(live: Any) -> Callable[..., None]:
    """``on_step`` of a replay served live to Foxglove.

    Each frame as the log holds it, the replayed outputs under ``/replay`` and the
    box the replay drew, at the frame's log time.
    """
    from hil import topics
    from hil.msgs.cdr import encode
    from hil.record import annotation_message
    from hil.replay import REPLAY_PREFIX

    box_topic = REPLAY_PREFIX + topics.IMAGE_ANNOTATIONS
    box_type = topics.TOPIC_TYPES[topics.IMAGE_ANNOTATIONS]

    def show(result: StepResult, encoded: list[tuple[str, str, bytes]], frame: Any) -> None:
        t = frame.log_time_ns
        live.write_message(frame.topic, frame.typename, frame.data, t, frame.publish_time_ns)
        for topic, typename, data in encoded:
            live.write_message(REPLAY_PREFIX + topic, typename, data, t, t)
        box = encode(annotation_message(result), box_type)
        live.write_message(box_topic, box_type, box, t, t)

    return show


def _replay_summary(r: ReplayResult) -> str:
    lines = [
        f"hil replay: {r.log} ({r.format}), detector {r.detector}",
        f"  frames      {r.frames} in the window, {r.frames_processed} processed, "
        f"{r.frames_without_telemetry} without telemetry",
        f"  compared    {r.compared_frames} frames with recorded outputs, "
        f"{r.divergent_frames} divergent",
    ]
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
    after = {e["frame_seq"] for e in r.divergences if e.get("recorded_frames_skipped_before")}
    if after:
        lines.append(
            f"    cause     {len(after)} divergent frames come after recorded frames that were "
            "not replayed (the controller's state differs from then on)"
        )
    if r.not_replayed:
        why = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in sorted(r.not_replayed.items()))
        lines.append(f"  not replayed {r.recorded_not_replayed} recorded frames: {why}")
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
    if r.problems:
        lines.append(f"  problems    {r.problems} bad records counted and skipped")
    lines.append(f"  digest      {r.digest}")
    speed = (r.frames / r.wall_s) if r.wall_s > 0 else float("inf")
    lines.append(f"  wall        {r.wall_s:.2f} s ({speed:.0f} frames/s)")
    return "\n".join(lines)


def _cmd_budget(args: argparse.Namespace) -> int:
    from hil.budget import budget_from_log, detector_of_log, parse_stage_budget

    budgets = dict(parse_stage_budget(text) for text in args.stage_budget)
    if (args.log is None) == (args.live is None):
        raise UsageError("hil budget: give a LOG or --live [LAUNCH], not both or neither")
    if args.live is not None:
        report, skipped, detector = _live_budget(args, budgets)
        args.log = "live run"
    else:
        report, skipped = budget_from_log(args.log, args.fps, budgets)
        detector = detector_of_log(args.log)
    if args.json:
        extra = {"skipped_messages": skipped, "detector": detector}
        print(dumps("hil-budget", {**report.to_json(), **extra}))
    else:
        print(f"hil budget: {args.log}, {args.fps:g} FPS, {report.period_ns / 1e6:.1f} ms a frame")
        print(
            f"  {'stage':<12} {'p50 ms':>8} {'p95 ms':>8} {'p99 ms':>8} {'max ms':>8} "
            f"{'p50 share':>9}  budget"
        )
        rows = [*report.stages.items(), ("end-to-end", report.e2e)]
        for name, st in rows:
            budget = "" if st.budget_ns is None else f"{st.budget_ns / 1e6:.2f} ms"
            if st.budget_ns is not None:
                budget += "  ok" if st.within_budget else "  OVER"
            share = f"{st.p50_ns / report.period_ns:.1%}"  # of the frame period
            print(
                f"  {name:<12} {st.p50_ns / 1e6:>8.2f} {st.p95_ns / 1e6:>8.2f} "
                f"{st.p99_ns / 1e6:>8.2f} {st.max_ns / 1e6:>8.2f} {share:>9}  {budget}"
            )
        print(f"  deadline misses {report.deadline_misses} of {report.e2e.count} frames")
        if detector:
            print(
                f"  detector  {detector['detector']} on {detector['device'] or 'an unknown device'}"
            )
        if skipped:
            print(f"  skipped   {skipped} malformed timing messages")
        verdict = "PASS" if report.passed else "FAIL"
        if report.failed_stages:
            verdict += ": over budget: " + ", ".join(report.failed_stages)
        elif not report.passed:
            verdict += ": deadline misses"
        print(f"  verdict {verdict}")
    return EXIT_OK if report.passed else EXIT_FAILED


def _live_budget(
    args: argparse.Namespace, budgets: dict[str, int]
) -> tuple[Any, int, dict[str, str]]:
    """Fly one `hil up` run, record its topics, and judge the recorded stage timings."""
    import tempfile
    from dataclasses import replace
    from pathlib import Path

    from hil.budget import budget_from_log, detector_of_log
    from hil.bus.config import ZenohConfig, config_file_from_env
    from hil.detect.registry import check_detector
    from hil.up import Launch, load_launch, run_up
    from hil.up.launch import with_runner_options

    launch = load_launch(args.live) if args.live else Launch()
    if args.scenario is not None or launch.scenario is None:
        launch = replace(launch, scenario=args.scenario or "linear")
    if args.seed is not None:
        launch = replace(launch, seed=args.seed)
    if args.detector is not None:
        check_detector(args.detector, args.device or "auto")  # one line, before any node
    launch = with_runner_options(launch, detector=args.detector, device=args.device)
    zenoh_config = args.zenoh_config or config_file_from_env()
    if zenoh_config is not None:
        ZenohConfig(file=zenoh_config)  # a bad file is one line, before any node starts
        launch = replace(launch, zenoh_config=zenoh_config)
    with tempfile.TemporaryDirectory(prefix="hil-budget-") as tmp:
        log = Path(tmp) / "live.mcap"
        run_up(launch, record=log)
        return (*budget_from_log(log, args.fps, budgets), detector_of_log(log))


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from hil.sim.scenario import builtin_scenarios, load_scenario

    names = builtin_scenarios()
    if args.json:
        items = [{"name": n, "description": load_scenario(n).description} for n in names]
        print(dumps("hil-scenarios", {"scenarios": items}))
    else:
        width = max(len(n) for n in names)
        for name in names:
            print(f"{name:<{width}}  {load_scenario(name).description}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``hil`` command.

    Args:
        argv: Arguments without the program name (default: ``sys.argv[1:]``).

    Returns:
        The exit code.
    """
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        code: int = args.func(args)
    except HilError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        # Reported, not wrapped: the OS's own words name the file and the reason.
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return code


if __name__ == "__main__":
    sys.exit(main())
