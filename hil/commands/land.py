"""Fly one closed-loop simulated landing."""

from __future__ import annotations

import argparse
import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

from hil.argtypes import in_bound
from hil.commands.options import (
    add_detector_argument,
    add_geometry_argument,
    add_json_argument,
    add_latency_profile_argument,
    add_policy_argument,
    add_quiet_argument,
    add_rate_argument,
)
from hil.live import add_foxglove_arguments, check_foxglove_options
from hil.tomltable import SEED

if TYPE_CHECKING:
    from hil.pipeline import StepResult
    from hil.results import LandingResult

    #: `run_landing`'s ``on_step``: each processed frame's step and the world then.
    OnStep = Callable[[StepResult, Any], None]

__all__ = ["add_arguments", "real_time_factor", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil land``'s options."""
    parser.add_argument("--scenario", required=True, help="built-in name or path to a .toml")
    parser.add_argument("--seed", type=in_bound(SEED), help="overrides the scenario's [run] seed")
    add_policy_argument(parser)
    add_geometry_argument(parser)
    add_detector_argument(parser)
    add_latency_profile_argument(parser)
    add_json_argument(parser)
    parser.add_argument("--record", metavar="PATH.mcap", help="record every stream of the run")
    parser.add_argument(
        "--all-frames", action="store_true", help="record every 30 FPS frame, not just processed"
    )
    parser.add_argument("--force", action="store_true", help="let --record overwrite a file")
    add_quiet_argument(parser)
    add_foxglove_arguments(parser)
    add_rate_argument(parser, unwatched="as fast as it goes")


def run(args: argparse.Namespace) -> int:
    """Run ``hil land``: ``--record`` writes every stream to MCAP, ``--foxglove`` serves them.

    Returns:
        0 when the aircraft landed inside the target, 1 when it did not (the
        summary's verdict line).
    """
    from hil.detect.registry import load_detector
    from hil.jsonout import dumps
    from hil.policy.registry import load_policy
    from hil.sim.scenario import load_scenario

    check_foxglove_options(args, "hil land")
    if args.foxglove is not None:
        from hil.live import endpoint

        endpoint(args.foxglove)  # a bad one is one line before anything is written
    scenario = load_scenario(args.scenario)
    if args.latency_profile is not None:
        from hil.budget import latency_profile

        scenario = scenario.with_process_latency(latency_profile(args.latency_profile))
    policy = load_policy(args.policy)
    detector = load_detector(args.detector)
    with _landing_progress(scenario.timeout_s, args.quiet) as on_step:
        result = _fly(args, scenario, policy, detector, _paced(args, on_step))
    if args.json:
        print(dumps("hil-land", result.to_json()))
    else:
        print(_summary(result))
    return 0 if result.inside_target else 1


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


def _paced(args: argparse.Namespace, on_step: OnStep | None) -> OnStep | None:
    """``on_step`` holding the loop to ``--rate`` when no live view paces it.

    A live view paces each message at its own log time (`hil.live.FoxgloveSink`);
    without one, ``--rate R`` holds each processed frame to its stamp.
    """
    from hil.live import Pacer, watch_rate

    rate = watch_rate(args.rate, watched=args.foxglove is not None)
    if rate is None or args.foxglove is not None:
        return on_step
    pacer = Pacer(rate)

    def paced(result: StepResult, world: Any) -> None:
        pacer.wait(result.stamp_ns)
        if on_step is not None:
            on_step(result, world)

    return paced


def _fly(
    args: argparse.Namespace, scenario: Any, policy: Any, detector: Any, on_step: OnStep | None
) -> LandingResult:
    """Fly the landing, recording it with ``--record``, served live with ``--foxglove``."""
    from hil.land import run_landing

    if not args.record and args.foxglove is None:
        return run_landing(
            scenario, args.seed, policy, geometry=args.geometry, detector=detector, on_step=on_step
        )
    from hil.live import live_view, watch_rate
    from hil.log.writer import McapWriter
    from hil.record import RECORDED_TOPICS, fly_recorded, landing_metadata

    with contextlib.ExitStack() as stack:
        writer = None
        if args.record:
            # The scenario's name or path as given: no machine's absolute path.
            meta = landing_metadata(
                scenario, args.scenario, args.seed, policy, detector, args.geometry
            )
            writer = stack.enter_context(
                McapWriter(args.record, overwrite=args.force, metadata=meta)
            )
        live = None
        if args.foxglove is not None:
            rate = watch_rate(args.rate, watched=True)
            view = live_view(
                args.foxglove, args.foxglove_wait, "hil land", RECORDED_TOPICS, rate=rate
            )
            live = stack.enter_context(view)
        return fly_recorded(
            scenario,
            args.seed,
            policy,
            detector,
            geometry=args.geometry,
            writer=writer,
            live=live,
            all_frames=args.all_frames,
            on_step=on_step,
        )


def _summary(r: LandingResult) -> str:
    speed = r.time_s / r.wall_s if r.wall_s > 0 else float("inf")
    lines = [
        f"hil land: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}"
        f", detector {r.detector}",
        f"  result   {r.outcome()}",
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
