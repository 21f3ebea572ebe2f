"""The device's own latency flown in the simulator (issue 32, item 7), in one short run.

Three steps, each a real ``hil`` process:

1. ``hil up --lockstep --device DEVICE --record PROFILE.mcap``: hil's runner with the
   detector and the policy network (``--policy``, default ``ppo-float``) on DEVICE
   (``cuda`` on a GPU machine or a Jetson; ``cpu`` shows the route anywhere), its
   stage timings measured on that device and recorded;
2. ``hil budget PROFILE.mcap``: the device's stage and end-to-end figures;
3. ``hil land --latency-profile PROFILE.mcap`` over ``--seeds`` seeds of
   ``--fly``: the landings with that measured latency in the loop.

Prints one table and, with ``--json``, one JSON object (the three steps' figures).

    python tools/device_route.py --device cuda --seeds 5
    python tools/device_route.py --device cpu --seeds 2 --record-scenario fixture-landing
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any


def hil_json(*argv: str) -> tuple[int, dict[str, Any]]:
    """Run ``python -m hil.cli ARGV --json``; its exit code and JSON (exit 2: the error)."""
    done = subprocess.run(
        [sys.executable, "-m", "hil.cli", *argv, "--json"], capture_output=True, text=True
    )
    if done.returncode == 2 or not done.stdout.strip():
        sys.exit(f"device_route: hil {' '.join(argv)}: {done.stderr.strip() or 'no output'}")
    return done.returncode, json.loads(done.stdout)


def record_profile(device: str, scenario: str, policy: str, path: Path) -> dict[str, Any]:
    """Step 1: a lockstep ``hil up`` on DEVICE, recorded; what the runner ran on."""
    launch = path.with_suffix(".launch.toml")  # the runner's policy: a launch-file key
    launch.write_text(f"[nodes.jetson_runner]\npolicy = {json.dumps(policy)}\n")
    _, doc = hil_json(
        "up", str(launch), "--lockstep", "--device", device, "--scenario", scenario,
        "--record", str(path), "--quiet",
    )  # fmt: skip
    keys = ("verdict", "device", "device_note", "detector", "detector_device", "frames_processed")
    return {key: doc.get(key) for key in keys}


def budget(path: Path) -> dict[str, Any]:
    """Step 2: ``hil budget`` of the recording: end to end and per stage."""
    _, doc = hil_json("budget", str(path))
    stages = {name: s.get("p99_ms") for name, s in doc.get("stages", {}).items()}
    e2e = doc.get("e2e", {})
    return {"pass": doc.get("pass"), "e2e_p50_ms": e2e.get("p50_ms"),
            "e2e_p99_ms": e2e.get("p99_ms"), "stage_p99_ms": stages}  # fmt: skip


def fly(path: Path, scenario: str, policy: str, seeds: int) -> dict[str, Any]:
    """Step 3: ``hil land`` with the recording's latency over seeds 1..``seeds``."""
    runs = []
    for seed in range(1, seeds + 1):
        _, doc = hil_json(
            "land", "--scenario", scenario, "--seed", str(seed), "--policy", policy,
            "--latency-profile", str(path), "--quiet",
        )  # fmt: skip
        runs.append({"seed": seed, "inside": bool(doc.get("inside_target")),
                     "deviation_m": doc.get("deviation_m")})  # fmt: skip
    landed = [r["deviation_m"] for r in runs if r["deviation_m"] is not None]
    mean = sum(landed) / len(landed) if landed else None
    inside = sum(r["inside"] for r in runs)
    return {"scenario": scenario, "runs": runs, "inside": inside, "mean_deviation_m": mean}


def main(argv: list[str] | None = None) -> int:
    """Run the three steps; print the table (or the JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cuda")
    parser.add_argument("--record-scenario", default="linear", help="what step 1 flies")
    parser.add_argument("--fly", default="linear", help="the scenario step 3 flies")
    parser.add_argument("--policy", default="ppo-float", help="the runner's (a network)")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--keep", type=Path, help="keep the recording at this path")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds: {args.seeds} is not a count of runs (at least 1)")
    with tempfile.TemporaryDirectory(prefix="hil-device-") as tmp:
        path = args.keep or Path(tmp) / "profile.mcap"
        out = {
            "device": args.device,
            "record": record_profile(args.device, args.record_scenario, args.policy, path),
        }
        out["budget"] = budget(path)
        out["fly"] = fly(path, args.fly, args.policy, args.seeds)
    if args.json:
        print(json.dumps(out))
        return 0
    rec, bud, flown = out["record"], out["budget"], out["fly"]
    print(f"asked {args.device}: policy on {rec['device']} ({rec['device_note']}), "
          f"detector {rec['detector']} on {rec['detector_device']}; "
          f"{rec['frames_processed']} frames, hil up {rec['verdict']}")  # fmt: skip
    stages = ", ".join(f"{k} {v:.1f}" for k, v in bud["stage_p99_ms"].items() if v is not None)
    print(f"end to end p50 {bud['e2e_p50_ms']:.1f} ms, p99 {bud['e2e_p99_ms']:.1f} ms "
          f"(p99 per stage: {stages}); budget {'PASS' if bud['pass'] else 'FAIL'}")  # fmt: skip
    mean = flown["mean_deviation_m"]
    shown = "no touchdown" if mean is None else f"{100 * mean:.1f} cm mean"
    print(f"{flown['scenario']} with that latency: {flown['inside']}/{len(flown['runs'])} "
          f"inside, {shown}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
