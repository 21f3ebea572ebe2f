"""Where a warm landing's time goes: cProfile's top functions, by cumulative and own time.

Usage: python tools/profile_landing.py [--scenario linear] [--seed 1] [--detector SPEC]
       [--policy SPEC] [--top 25] [--runs 1]

Flies one landing first (unprofiled: it builds the ground texture and loads the
detector's graph, which a warm run does not pay), then ``--runs`` landings of the same
scenario and seed under `cProfile`, in this process (`hil.land.run_landing`, what
``hil land`` runs). Prints the landings' simulated and wall time, then the top
``--top`` functions by cumulative time and by own time (``tottime``), then the
machine's reference figure. The profiler's own overhead inflates Python-heavy
functions (a call costs more under cProfile): read the shares, not the absolute times.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
from collections.abc import Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from benchref import reference_figure

from hil.argtypes import integer_at_least
from hil.errors import HilError


def top_table(profile: cProfile.Profile, sort: str, top: int) -> str:
    """The ``top`` rows of ``profile`` sorted by ``sort`` (``cumulative`` or ``tottime``)."""
    out = io.StringIO()
    stats = pstats.Stats(profile, stream=out)
    stats.strip_dirs().sort_stats(sort).print_stats(top)
    # pstats' preamble (the call count, "Ordered by") is kept: it says what the rows are.
    return out.getvalue().strip("\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Profile warm landings and print the top costs; 2 on a bad option."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="linear", help="built-in name or .toml path")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--detector", help="detector spec (default: hil's default)")
    parser.add_argument("--policy", default="baseline", help="policy spec")
    parser.add_argument("--top", type=integer_at_least(1), default=25, help="rows per table")
    parser.add_argument("--runs", type=integer_at_least(1), default=1, help="profiled landings")
    args = parser.parse_args(argv)

    from hil.detect.registry import DEFAULT_DETECTOR, load_detector
    from hil.land import run_landing
    from hil.policy.registry import load_policy
    from hil.sim.scenario import load_scenario

    try:
        scenario = load_scenario(args.scenario)
        detector = load_detector(args.detector or DEFAULT_DETECTOR)
        policy = load_policy(args.policy)
    except HilError as exc:
        print(f"profile_landing: {exc}", file=sys.stderr)
        return 2

    def land() -> tuple[float, float]:
        result = run_landing(scenario, args.seed, policy, detector=detector)
        return result.time_s, result.wall_s

    land()  # warm: ground texture, the detector's session, first-call caches
    profile = cProfile.Profile()
    sim_s = wall_s = 0.0
    for _ in range(args.runs):
        profile.enable()
        s, w = land()
        profile.disable()
        sim_s += s
        wall_s += w
    print(
        f"{args.runs} warm landing(s) of {args.scenario} (seed {args.seed}, detector "
        f"{args.detector or DEFAULT_DETECTOR}): {sim_s:.1f} s simulated in {wall_s:.2f} s "
        "wall under the profiler"
    )
    print(f"\n== top {args.top} by cumulative time ==")
    print(top_table(profile, "cumulative", args.top))
    print(f"\n== top {args.top} by own time (tottime) ==")
    print(top_table(profile, "tottime", args.top))
    print()
    print(reference_figure())
    return 0


if __name__ == "__main__":
    sys.exit(main())
