"""``hil up``'s start: wall time from the command to the first camera frame and command.

Usage: python tools/bench_start.py [--scenario static] [--runs 3] [--mode lockstep,live]
       [--detector SPEC]

Runs ``hil up --scenario S [--lockstep] --record RUN.mcap`` as the user does (a new
process: its own imports count), ``--runs`` times per mode, and reads the recording:
the receive time (``log_time``, the real-time clock, `hil.bus.record`) of the first
camera frame and of the first flight command, each minus the real-time clock just
before the process started. Prints the median of each and the whole run's wall time
per mode (goal, issue 35: <= 1.5 s to the first frame), then the machine's reference
figure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil import topics

#: The goal of issue 35, seconds from ``hil up`` to the first frame.
GOAL_S = 1.5


@dataclass(frozen=True)
class Start:
    """One ``hil up``: seconds from its start to the first frame, command and its end."""

    first_frame_s: float
    first_command_s: float
    wall_s: float


def first_times(record: Path) -> tuple[int, int]:
    """The receive times (ns) of the first camera frame and first command in ``record``."""
    from mcap.reader import make_reader

    frames = {topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_RAW}
    first = {"frame": 0, "command": 0}
    with record.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            key = "frame" if channel.topic in frames else None
            key = "command" if channel.topic == topics.FLIGHT_CONTROL else key
            if key is not None and (first[key] == 0 or message.log_time < first[key]):
                first[key] = message.log_time
    if not first["frame"] or not first["command"]:
        raise RuntimeError(f"{record}: no camera frame or no command recorded")
    return first["frame"], first["command"]


def measure(scenario: str, lockstep: bool, detector: str | None = None) -> Start:
    """Run one ``hil up`` in a new process; its start figures."""
    with tempfile.TemporaryDirectory(prefix="bench-start-") as tmp:
        record = Path(tmp) / "run.mcap"
        cmd = [sys.executable, "-m", "hil.cli", "up", "--scenario", scenario, "--quiet"]
        cmd += ["--record", str(record), *(["--lockstep"] if lockstep else [])]
        cmd += ["--detector", detector] if detector else []
        t0 = time.time_ns()
        done = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
        wall_s = (time.time_ns() - t0) / 1e9
        if done.returncode not in (0, 1):
            raise RuntimeError(f"hil up exited {done.returncode}: {done.stderr.strip()[-400:]}")
        frame_ns, command_ns = first_times(record)
    return Start((frame_ns - t0) / 1e9, (command_ns - t0) / 1e9, wall_s)


def median_start(scenario: str, lockstep: bool, runs: int, detector: str | None = None) -> Start:
    """The median of each figure over ``runs`` runs of `measure`."""
    got = [measure(scenario, lockstep, detector) for _ in range(runs)]
    return Start(
        statistics.median(s.first_frame_s for s in got),
        statistics.median(s.first_command_s for s in got),
        statistics.median(s.wall_s for s in got),
    )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="static")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--mode", default="lockstep,live")
    parser.add_argument("--detector")
    args = parser.parse_args()
    print(
        f"{'hil up ' + args.scenario:<28} {'first frame s':>14} {'first command s':>16} "
        f"{'whole run s':>12}  goal"
    )
    for mode in args.mode.split(","):
        s = median_start(args.scenario, mode == "lockstep", args.runs, args.detector)
        print(
            f"{mode:<28} {s.first_frame_s:>14.2f} {s.first_command_s:>16.2f} "
            f"{s.wall_s:>12.2f}  first frame <= {GOAL_S} s"
        )
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
