"""``hil up`` from parsed options: `cmd_up`, and the summary it prints.

The summary has the fields and ``--json`` keys of ``hil land`` (`hil.up.run.run_up`'s
result), with the nodes' device, transport latency and lost frames.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hil import topics
from hil.jsonout import dumps
from hil.up.errors import UpError
from hil.up.launch import Launch, load_launch, with_runner_options
from hil.up.run import run_up
from hil.up.supervisor import sigterm_as_interrupt

if TYPE_CHECKING:
    from hil.results import LandingResult

__all__ = ["cmd_up"]


def _summary(result: LandingResult, extras: dict[str, Any]) -> str:
    r = result
    transport = extras.get("transport") or {}
    p50, p99 = transport.get("p50_ms"), transport.get("p99_ms")
    latency = "n/a" if p50 is None else f"p50 {p50:.2f} ms, p99 {p99:.2f} ms"
    lines = [
        f"hil up: scenario {r.scenario}, seed {r.seed}, policy {r.policy}, geometry {r.geometry}"
        f", detector {r.detector}",
        "  nodes    dji_bridge, virtual_camera, jetson_runner over Zenoh "
        f"(runner device {extras.get('device', 'cpu')}, "
        f"detector on {extras.get('detector_device', 'cpu')})",
        f"  result   {r.outcome()}",
        f"  time     {r.time_s:.2f} s simulated in {r.wall_s:.2f} s wall "
        f"({extras.get('mode', 'live')})",
        f"  frames   {r.frames_processed} processed at 8 FPS, "
        f"{r.target_lost_frames} with the target lost, "
        f"{extras.get('frames_lost', 0)} lost in transport, "
        f"{extras.get('frames_not_rendered', 0)} not rendered by the camera",
        f"  transport {latency}",
        f"  digest   {r.digest}",
        f"  verdict  {'PASS' if passed(r, extras) else 'FAIL'}",
    ]
    for stall in extras.get("stalls") or ():
        still = ", still silent at the end" if stall.get("ongoing") else ""
        lines.insert(
            -1,
            f"  stall    {stall['node']} ({stall['topic']}) silent {stall['length_s']:.2f} s "
            f"from {stall['at_s']:.2f} s{still}",
        )
    rejected = sum((extras.get("commands_rejected") or {}).values())
    ignored = int(extras.get("touchdowns_ignored", 0)) + int(extras.get("states_ignored", 0))
    if rejected or ignored:
        lines.insert(
            -1,
            f"  bus      {rejected} commands rejected by the bridge, {ignored} state or "
            "touchdown messages from other publishers ignored",
        )
    return "\n".join(lines)


def passed(result: LandingResult, extras: dict[str, Any] | None = None) -> bool:
    """The verdict: inside the target, decided by the controller, no node stalled.

    A landing with 0 frames processed was not flown by the controller under test; a
    landing during which a node stalled (`hil.up.supervisor.StallWatch`) was not the
    loop under test either, whatever it gave.
    """
    stalled = bool((extras or {}).get("stalls"))
    return result.inside_target and result.frames_processed > 0 and not stalled


def cmd_up(args: argparse.Namespace) -> int:
    """Run ``hil up`` from parsed options.

    Args:
        args: ``launch``, ``scenario``, ``seed``, ``timeout``, ``json``, ``lockstep``.

    Returns:
        0 when the aircraft landed inside the target, 1 otherwise.

    Raises:
        UpError: A node failed, or ``--lockstep`` was asked for.
        LaunchError: The launch file is malformed.
    """
    from dataclasses import replace

    launch = load_launch(args.launch) if args.launch else Launch()
    if args.scenario is not None:
        launch = replace(launch, scenario=args.scenario)
    if args.seed is not None:
        launch = replace(launch, seed=args.seed)
    if args.timeout is not None:
        launch = replace(launch, timeout_s=args.timeout)
    detector, device = getattr(args, "detector", None), getattr(args, "device", None)
    if detector is not None:
        from hil.detect.registry import check_detector

        check_detector(detector, device or "auto")  # a bad one is one line, before any node
    launch = with_runner_options(launch, detector=detector, device=device)
    from hil.bus.config import ZenohConfig, config_file_from_env, validate_endpoint

    zenoh_config = getattr(args, "zenoh_config", None) or config_file_from_env()
    if zenoh_config is not None:
        ZenohConfig(file=zenoh_config)  # a bad file is one line, before any node starts
        launch = replace(launch, zenoh_config=zenoh_config)
    secure = getattr(args, "secure", None)
    if secure is not None:
        from hil.bus.certs import ROLES, check_secure_dir

        for role in ROLES:  # every node's files, before any node starts
            if role != "recorder":
                check_secure_dir(secure, role)
        launch = replace(launch, secure=secure)
    connect = tuple(validate_endpoint(ep) for ep in getattr(args, "connect", None) or ())
    if connect:
        launch = replace(launch, connect=(*launch.connect, *connect))
    if launch.scenario is None:
        raise UpError("hil up: no scenario: give --scenario or [run] scenario in the launch file")
    record = getattr(args, "record", None)
    from hil.progress import progress
    from hil.sim.scenario import load_scenario

    total = load_scenario(launch.scenario).timeout_s  # a bad one is the one-line error here
    bar = progress("landing", total=total, unit="s", quiet=args.quiet, fields=("phase",))
    foxglove = getattr(args, "foxglove", None)
    if foxglove is not None:
        from hil.live import endpoint

        endpoint(foxglove)  # a bad one is one line before any node starts
    with sigterm_as_interrupt(), bar, contextlib.ExitStack() as stack:
        live = None
        if foxglove is not None:
            from hil.live import FoxgloveSink

            host, port = endpoint(foxglove)
            live = stack.enter_context(FoxgloveSink(host, port, channels=topics.TOPIC_TYPES))
            print(f"hil up: Foxglove live view on ws://{host}:{live.port}", file=sys.stderr)
            wait_s = float(getattr(args, "foxglove_wait", 0.0) or 0.0)
            if wait_s > 0:
                live.wait_for_subscriber(wait_s)
        result, extras = run_up(
            launch,
            lockstep=bool(args.lockstep),
            record=None if record is None else Path(record),
            on_progress=(lambda t, phase: bar.update(t, phase=phase)) if bar.enabled else None,
            live=live,
        )
    if args.json:
        out = result.to_json()
        out.update({k: v for k, v in extras.items() if k != "nodes"})
        print(dumps("hil-up", out))
    else:
        print(_summary(result, extras))
    return 0 if passed(result, extras) else 1
