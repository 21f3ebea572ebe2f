"""What a SIGKILL costs a recording: kill recorders at moments, recover, tabulate.

Usage: python tools/bench_crash.py [--land N] [--record N] [--writer N] [--seed S]

Three kinds of recorder, each a real process that reports every message its
`McapWriter` accepted (tests/log/crashkit.py):

* ``land``: ``hil land --scenario linear --seed 1 --record ... --all-frames``
  (raw 30 FPS frames, about 1x real time here), killed 1 to 14 s after its first
  message;
* ``record``: ``hil record`` against a live ``hil up`` run (fixture-landing),
  both joined to this tool's Zenoh peer on loopback, ``hil up`` started once the
  recorder's file is open, the recorder killed 2 to 8 s after its first message;
* ``writer``: the synthetic writer child, killed 0.3 to 3 s after its first
  message.

Per kill it prints: the kind, the moment (s after the first message), messages
handed to the writer, messages recovered, the gap in log time from the last
recovered message to the last handed one (for ``record``, whose log time is the
real-time clock, also to the kill itself), ``recover``'s exit code and whether
the crash bound held (`crashkit.check`). Outside CI: it takes a few minutes.
"""

from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "log"))

from crashkit import Outcome, check, run_and_kill  # noqa: E402

FIXTURE = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"


def _row(kind: str, moment: float, outcome: Outcome, kill_ns: int | None = None) -> str:
    try:
        check(outcome)
        held = "yes"
    except AssertionError as exc:
        held = f"NO ({str(exc)[:60]})"
    gap = outcome.gap_ns
    gap_s = "-" if gap is None else f"{gap / 1e9:.3f}"
    to_kill = "-"
    if kill_ns is not None and outcome.recovered:
        to_kill = f"{(kill_ns - max(r.log_ns for r in outcome.recovered)) / 1e9:.3f}"
    return (
        f"| {kind} | {moment:.2f} | {len(outcome.handed)} | {len(outcome.recovered)} | "
        f"{gap_s} | {to_kill} | {outcome.exit_code} | {held} |"
    )


def bench_land(n: int, rng: random.Random, tmp: Path) -> list[str]:
    rows = []
    for i in range(n):
        moment = rng.uniform(1.0, 14.0)
        out = tmp / f"land{i}.mcap"
        args = ["--", "land", "--scenario", "linear", "--seed", "1", "--record", str(out)]
        outcome = run_and_kill(
            [*args, "--all-frames"], out, moment, tmp / f"land{i}.r.mcap", from_first=True
        )
        rows.append(_row("land --all-frames", moment, outcome))
        print(rows[-1], flush=True)
        out.unlink()
    return rows


def bench_record(n: int, rng: random.Random, tmp: Path) -> list[str]:
    from hil.bus.config import ZenohConfig, free_loopback_port
    from hil.bus.zenoh_transport import ZenohTransport

    port = free_loopback_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    rows: list[str] = []
    with ZenohTransport(ZenohConfig.loopback(port), node="bench_crash"):
        for i in range(n):
            moment = rng.uniform(2.0, 8.0)
            out = tmp / f"rec{i}.mcap"
            up_cmd = [sys.executable, "-m", "hil.cli", "up", "--scenario", str(FIXTURE)]
            up: list[subprocess.Popen[bytes]] = []

            def start_up(cmd: list[str] = up_cmd, up: list[subprocess.Popen[bytes]] = up) -> None:
                # The run starts once the recorder is listening: every kill is mid-run.
                up.append(
                    subprocess.Popen(
                        [*cmd, "--connect", endpoint],
                        stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL,
                        cwd=tmp,
                    )
                )

            kill: list[int] = []
            outcome = run_and_kill(
                ["--", "record", "-o", str(out), "--connect", endpoint],
                out,
                moment,
                tmp / f"rec{i}.r.mcap",
                from_first=True,
                on_open=start_up,
                on_kill=kill.append,
            )
            rows.append(_row("record (live hil up)", moment, outcome, kill[0]))
            print(rows[-1], flush=True)
            for proc in up:
                proc.wait(timeout=300)  # a whole run: it ends by itself
    return rows


def bench_writer(n: int, rng: random.Random, tmp: Path) -> list[str]:
    rows = []
    for i in range(n):
        moment = rng.uniform(0.3, 3.0)
        out = tmp / f"w{i}.mcap"
        outcome = run_and_kill(
            ["--synthetic", str(out), str(i)], out, moment, tmp / f"w{i}.r.mcap", from_first=True
        )
        rows.append(_row("writer child", moment, outcome))
        print(rows[-1], flush=True)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--land", type=int, default=8, help="kills of hil land (8)")
    parser.add_argument("--record", type=int, default=6, help="kills of hil record (6)")
    parser.add_argument("--writer", type=int, default=10, help="kills of the writer child (10)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    print(
        "| recorder | killed at (s after 1st msg) | handed | recovered | "
        "gap to last handed (s, log time) | gap to kill (s) | recover exit | bound held |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |", flush=True)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        rows = bench_writer(args.writer, rng, tmp)
        rows += bench_land(args.land, rng, tmp)
        rows += bench_record(args.record, rng, tmp)
    held = sum(r.endswith("| yes |") for r in rows)
    print(f"\n{len(rows)} kills, bound held in {held}, {time.monotonic() - t0:.0f} s")
    return 0 if held == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
