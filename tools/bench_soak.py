"""A soak: one long live ``hil up`` run, each node's memory sampled, its slope fitted.

Usage: python tools/bench_soak.py [--minutes 30] [--interval 5] [--warmup 60]
       [--scenario PATH] [--json]

Starts ``hil up --json`` (live mode: every node a process of its own over Zenoh on
loopback) on a scenario that keeps it flying for ``--minutes``: the bench writes
``bench-soak``, the aircraft 150 m from a static platform at 8 m, so the target is
never in view: the controller hovers, sweeps on the spot and climbs its few
metres (the acquisition search, ``SEARCH`` / ``LOST_CLIMB`` / ``LOST_HOVER``), never
moving horizontally, for the whole run. Every node still does its whole
work for the whole run: the bridge steps the world and publishes its state at
30 Hz, the camera renders and publishes 30 frames a second, the runner decodes and
runs the detector on every frame it takes and sends its commands at 8 Hz. The
scenario's timeout is ``--minutes``, so the run ends by itself with the timeout's
verdict (``hil up`` exits 1: not landed, as intended); ``--scenario`` runs another.

Every ``--interval`` seconds it reads ``VmRSS`` of ``hil up`` and of each node it
started (its child processes, from ``/proc``). Printed (``--json``: one object):

* per node: RSS at the first sample after ``--warmup`` seconds, at the end, the
  peak, and the **slope** (MB/min, least squares over the samples after the
  warm-up), with the slope of the second half beside it (a growth that levels off
  has a second-half slope near 0);
* lost messages and stalls, as ``hil up --json`` counts them: frames lost in
  transport, frames the camera could not render in time, states, frames and
  touchdowns ignored, commands refused by reason, and the stalls list;
* the machine's reference figure (`benchref.reference_figure`), measured in the
  same run after the nodes stopped.

Not part of ``make test``: it takes ``--minutes`` (30 by default). Exit 0 when the
run ended with a JSON report, 2 for bad options or a run that printed none.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from benchref import reference_figure

#: The longest soak: the scenario's ``[run] timeout_s`` bound is an hour.
MAX_MINUTES = 59.0


def soak_scenario(minutes: float, folder: Path) -> Path:
    """Write ``bench-soak``: the target never in view, a hover held for ``minutes``."""
    path = folder / "bench-soak.toml"
    path.write_text(
        f"""name = "bench-soak"
description = "the platform 150 m away, out of view: hover and search on the spot"

[uav]
start_m = [150.0, 150.0, 8.0]
yaw_deg = 0.0
speed_mps = 1.0
gimbal_pitch_deg = -60.0

[platform]
motion = "static"

[run]
seed = 0
timeout_s = {minutes * 60.0:.1f}
""",
        encoding="utf-8",
    )
    return path


def children(pid: int) -> dict[int, str]:
    """The live child processes of ``pid``: pid -> its node name (or its command)."""
    found: dict[int, str] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            # The command name (field 2) may hold spaces: the ppid follows its ')'.
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid != pid:
                continue
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except (OSError, ValueError, IndexError):
            continue
        words = [a.decode(errors="replace") for a in argv if a]
        # `python -P -m hil.nodes ADAPTER NAME ...` (NodeSpec.start_command).
        if "hil.nodes" in words and len(words) > words.index("hil.nodes") + 2:
            found[int(entry)] = words[words.index("hil.nodes") + 2]
        else:
            found[int(entry)] = " ".join(words[:3])
    return found


def rss_mb(pid: int) -> float | None:
    """``VmRSS`` of ``pid`` in MB (None once it is gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        return None
    return None


def slope_per_min(points: Sequence[tuple[float, float]]) -> float | None:
    """The least-squares slope of (seconds, MB) points, in MB/min (None: under 3 points)."""
    if len(points) < 3:
        return None
    n = len(points)
    mean_t = sum(t for t, _ in points) / n
    mean_y = sum(y for _, y in points) / n
    var = sum((t - mean_t) ** 2 for t, _ in points)
    if var == 0:
        return None
    cov = sum((t - mean_t) * (y - mean_y) for t, y in points)
    return cov / var * 60.0


def node_figures(series: Sequence[tuple[float, float]], warmup_s: float) -> dict[str, Any]:
    """First (after the warm-up), last, peak, slope and second-half slope of one node."""
    kept = [p for p in series if p[0] >= warmup_s] or list(series)
    half = [p for p in kept if p[0] >= (kept[0][0] + kept[-1][0]) / 2]
    return {
        "samples": len(kept),
        "first_mb": round(kept[0][1], 1) if kept else None,
        "last_mb": round(kept[-1][1], 1) if kept else None,
        "peak_mb": round(max(y for _, y in series), 1) if series else None,
        "slope_mb_per_min": _round(slope_per_min(kept)),
        "second_half_slope_mb_per_min": _round(slope_per_min(half)),
    }


def _round(value: float | None) -> float | None:
    return None if value is None else round(value, 3)


def soak(scenario: str, minutes: float, interval_s: float, warmup_s: float) -> dict[str, Any]:
    """Run ``hil up`` on ``scenario`` and sample its processes until it ends."""
    limit_s = minutes * 60.0 + 180.0  # start-up and the final report beside the run
    command = [sys.executable, "-m", "hil.cli", "up", "--scenario", scenario, "--json"]
    command += ["--quiet", "--timeout", f"{limit_s:.0f}"]
    series: dict[str, list[tuple[float, float]]] = {}
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        up = subprocess.Popen(command, stdout=out, stderr=err)
        t0 = time.monotonic()
        try:
            while up.poll() is None:
                now = time.monotonic() - t0
                for pid, name in {up.pid: "hil_up", **children(up.pid)}.items():
                    mb = rss_mb(pid)
                    if mb is not None:
                        series.setdefault(name, []).append((now, mb))
                with contextlib.suppress(subprocess.TimeoutExpired):
                    up.wait(timeout=interval_s)
        finally:
            if up.poll() is None:
                up.terminate()
                up.wait(timeout=30)
        wall_s = time.monotonic() - t0
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(errors="replace"), err.read().decode(errors="replace")
    try:
        report = json.loads(stdout)
    except ValueError:
        tail = stderr.strip().splitlines()[-1:] or ["no output"]
        raise SystemExit(f"error: hil up exited {up.returncode} with no JSON: {tail[0]}") from None
    return {
        "scenario": report.get("scenario"),
        "minutes": minutes,
        "wall_s": round(wall_s, 1),
        "exit_code": up.returncode,
        "final_phase": report.get("final_phase"),
        "time_s": report.get("time_s"),
        "nodes": {name: node_figures(points, warmup_s) for name, points in series.items()},
        "lost": {
            key: report.get(key)
            for key in (
                "frames_lost",
                "frames_not_rendered",
                "frames_ignored",
                "states_ignored",
                "touchdowns_ignored",
                "commands_rejected",
            )
        },
        "frames_processed": report.get("frames_processed"),
        "stalls": report.get("stalls"),
    }


def format_report(out: Mapping[str, Any]) -> str:
    """The figures as text (module docstring)."""
    lines = [
        f"soak: {out['scenario']}, {out['minutes']:g} min asked, {out['wall_s']:.0f} s wall, "
        f"sim {out['time_s']} s, final phase {out['final_phase']}, hil up exit "
        f"{out['exit_code']}, {out['frames_processed']} frames processed",
        "| node | samples | RSS after warm-up (MB) | RSS at end (MB) | peak (MB) | "
        "slope (MB/min) | 2nd-half slope (MB/min) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, fig in out["nodes"].items():
        lines.append(
            f"| {name} | {fig['samples']} | {fig['first_mb']} | {fig['last_mb']} | "
            f"{fig['peak_mb']} | {_signed(fig['slope_mb_per_min'])} | "
            f"{_signed(fig['second_half_slope_mb_per_min'])} |"
        )
    lost = ", ".join(f"{k} {v}" for k, v in out["lost"].items())
    lines += [f"lost: {lost}", f"stalls: {out['stalls']}", out["reference"]]
    return "\n".join(lines)


def _signed(value: float | None) -> str:
    return "-" if value is None else f"{value:+.3f}"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0, help="run length (30)")
    parser.add_argument("--interval", type=float, default=5.0, help="sampling period, s (5)")
    parser.add_argument("--warmup", type=float, default=60.0, help="s left out of the fit (60)")
    parser.add_argument("--scenario", help="another scenario (its own timeout ends the run)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    for name, value, lo, hi in (
        ("--minutes", args.minutes, 0.1, MAX_MINUTES),
        ("--interval", args.interval, 0.1, 600.0),
        ("--warmup", args.warmup, 0.0, MAX_MINUTES * 60.0),
    ):
        if not (math.isfinite(value) and lo <= value <= hi):
            expected = f"expected a number in [{lo:g}, {hi:g}]"
            print(f"error: {name} {value!r}: {expected}", file=sys.stderr)
            return 2
    if args.scenario is not None and not os.path.isfile(args.scenario):
        print(f"error: --scenario {args.scenario}: no such file", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as folder:
        scenario = args.scenario or str(soak_scenario(args.minutes, Path(folder)))
        try:
            out = soak(scenario, args.minutes, args.interval, args.warmup)
        except SystemExit as exc:
            print(exc, file=sys.stderr)
            return 2
    out["reference"] = reference_figure()
    print(json.dumps(out, indent=2) if args.json else format_report(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
