"""``hil resim``: the command line of `hil.resim.run`."""

from __future__ import annotations

import argparse
import math
from typing import Any

from hil.argtypes import DETECTOR_HELP, GEOMETRY_HELP, POLICY_HELP, in_bound
from hil.log.topic_presets import field_presets
from hil.tomltable import SEED

__all__ = ["add_commands"]

_seed = in_bound(SEED)


def add_commands(sub: Any) -> None:
    """Add ``resim`` to the ``hil`` parser.

    Args:
        sub: The ``add_subparsers`` object of the ``hil`` parser.
    """
    p = sub.add_parser(
        "resim",
        help="re-fly a log closed loop against its reconstructed platform path and wind "
        "(exit 0 the re-flight lands inside the target, 1 not, 2 bad input)",
    )
    p.add_argument("log", metavar="LOG", help="an .mcap file, a .bag file or a bag folder")
    p.add_argument(
        "--topic-map",
        metavar="MAP",
        help="a field log's topic map (a TOML file or a preset: "
        f"{', '.join(field_presets())}): the "
        "aircraft from its [telemetry] position, else its velocity integrated; the "
        "detections recorded, else --detector run over its frames",
    )
    p.add_argument(
        "--platform-topic",
        metavar="TOPIC",
        help="the platform's own pose (PoseStamped, PoseWithCovarianceStamped, PointStamped "
        "or Odometry), used instead of the detections",
    )
    p.add_argument("--policy", default="baseline", help=POLICY_HELP)
    p.add_argument("--detector", default="hsv", metavar="SPEC", help=DETECTOR_HELP)
    p.add_argument("--geometry", choices=("linear", "exact"), default="linear", help=GEOMETRY_HELP)
    p.add_argument("--seed", type=_seed, default=0, help="the re-flight's seed (its gusts)")
    p.add_argument(
        "-o", "--output", metavar="SCENARIO.toml", help="write the reconstructed scenario here"
    )
    p.add_argument("--force", action="store_true", help="let -o replace a file")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_resim)


def _cmd_resim(args: argparse.Namespace) -> int:
    from hil.detect.registry import load_detector
    from hil.jsonout import dumps
    from hil.policy.registry import load_policy
    from hil.resim.run import resim

    policy = load_policy(args.policy)
    detector = load_detector(args.detector)
    result = resim(
        args.log,
        topic_map=args.topic_map,
        platform_topic=args.platform_topic,
        policy=policy,
        detector=detector,
        detector_spec=args.detector,
        geometry=args.geometry,
        seed=args.seed,
        out=args.output,
        overwrite=args.force,
    )
    if args.json:
        print(dumps("hil-resim", result.to_json()))
    else:
        print(_summary(result.to_json()))
    return 0 if result.reflown.inside_target else 1


def _cm(value: float | None) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{100 * value:.1f} cm"


def _landing(d: dict[str, Any]) -> str:
    if not d["landed"]:
        return "did not land" + (f" within {d['time_s']:.1f} s" if d.get("time_s") else "")
    where = "inside the target" if d["inside_target"] else "outside the target"
    return (
        f"landed {where}, {_cm(d['deviation_m'])} from the platform centre at {d['time_s']:.2f} s"
    )


def _summary(d: dict[str, Any]) -> str:
    rec = d["reconstruction"]
    source = "detections" if rec["source"] == "detections" else "the platform topic"
    error = (
        f"error vs truth {_cm(rec['rms_m'])} RMS, {_cm(rec['max_m'])} max"
        if rec["truth"]
        else "no truth in this log"
    )
    aircraft = {
        "uav_state": f"the logged state ({rec['aircraft_topic']})",
        "position": f"the position stream {rec['aircraft_topic']}",
        "velocity": f"the velocity stream {rec['aircraft_topic']} integrated (drifts with time)",
    }[rec["aircraft_source"]]
    detections = (
        "recorded"
        if rec["detections_source"] == "recorded"
        else f"detected by {rec['detections_detector']}"
    )
    recon = (
        f"{rec['points']} points from {source} ({rec['outliers']} outliers dropped, "
        f"{rec['cut']} cut at the image border, {rec['unseen']} frames unseen), "
        f"tracked {rec['tracked_span_s']:.1f} s; {error}"
    )
    w = d["wind"]
    if w is None:
        wind = "no usable interval: still air"
    else:
        skipped = ", ".join(f"{k} {v}" for k, v in sorted(w["skipped"].items())) or "none"
        gust = (
            f"gusts {w['gust_mps']:.2f} m/s std (tau {w['gust_tau_s']:.1f} s)"
            if w["gust_mps"] > 0
            else f"no gusts (scatter {w['scatter_mps']:.3f} m/s, under the floor)"
        )
        wind = (
            f"mean ({w['mean_mps'][0]:.2f}, {w['mean_mps'][1]:.2f}) m/s east, north; {gust}; "
            f"{w['intervals']} intervals (skipped: {skipped})"
        )
    logged = d["logged"]
    frm = "the simulator's truth" if logged["platform_from"] == "truth" else "the track"
    r = d["reflown"]
    lines = [
        f"hil resim: {d['log']}",
        f"  aircraft        from {aircraft}; detections {detections}",
        f"  reconstruction  {recon}",
        f"  wind            {wind}",
        f"  logged          {_landing(logged)} (platform from {frm})",
        f"  re-flown        {_landing(r)}; policy {d['policy']}, detector {d['detector']}",
        f"  scenario        {d['scenario'] or 'not written (-o PATH writes it)'}",
        *(f"  note            {n}" for n in d["notes"]),
        f"  verdict         {'PASS' if r['inside_target'] else 'FAIL'}: {d['verdict']}",
    ]
    return "\n".join(lines)
