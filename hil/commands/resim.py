"""Re-fly a log closed loop against its reconstructed platform path and wind.

Re-fly a log closed loop against its reconstructed platform path and wind (exit 0
the re-flight lands inside the target, 1 not, 2 bad input).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from hil.argtypes import in_bound
from hil.commands.options import (
    add_detector_argument,
    add_geometry_argument,
    add_json_argument,
    add_policy_argument,
    add_topic_map_argument,
)
from hil.log.topic_presets import field_presets
from hil.tomltable import SEED

__all__ = ["add_arguments", "run", "summary"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``hil resim``'s options."""
    parser.add_argument("log", metavar="LOG", help="an .mcap file, a .bag file or a bag folder")
    add_topic_map_argument(
        parser,
        presets=tuple(field_presets()),
        use="the aircraft from its [telemetry] position, else its velocity integrated; "
        "the detections recorded, else --detector run over its frames",
    )
    parser.add_argument(
        "--platform-topic",
        metavar="TOPIC",
        help="the platform's own pose (PoseStamped, PoseWithCovarianceStamped, PointStamped "
        "or Odometry), used instead of the detections",
    )
    add_policy_argument(parser)
    add_detector_argument(parser)
    add_geometry_argument(parser)
    parser.add_argument(
        "--seed", type=in_bound(SEED), default=0, help="the re-flight's seed (its gusts)"
    )
    parser.add_argument(
        "-o", "--output", metavar="SCENARIO.toml", help="write the reconstructed scenario here"
    )
    parser.add_argument("--force", action="store_true", help="let -o replace a file")
    add_json_argument(parser)


def run(args: argparse.Namespace) -> int:
    """Run ``hil resim`` (`hil.resim.run.resim`).

    Returns:
        0 when the re-flight lands inside the target, 1 when it does not.
    """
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
        print(summary(result.to_json()))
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


def summary(d: dict[str, Any]) -> str:
    """The text ``hil resim`` prints, from its result's JSON (`ResimResult.to_json`)."""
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
        no_commands = any("no commands in the log" in n for n in d.get("notes", []))
        wind = (
            "no commands in the log: still air" if no_commands else "no usable interval: still air"
        )
    else:
        skipped = ", ".join(f"{k} {v}" for k, v in sorted(w["skipped"].items())) or "none"
        gust = (
            f"gusts {w['gust_mps']:.2f} m/s std (tau {w['gust_tau_s']:.1f} s)"
            if w["gust_mps"] > 0
            else f"no gusts (scatter {w['scatter_mps']:.3f} m/s, under the floor)"
        )
        if w.get("noise_mps"):
            gust += f", stamp jitter's share {w['noise_mps']:.3f} m/s"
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
