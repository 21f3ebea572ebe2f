"""Issue 35's table: every speed figure as a ratio to this run's reference, against its goal.

Usage: python tools/bench_all.py [--quick] [--suite-json RESULTS.json]

Measures, with the other benches' own functions (tools/bench_pipeline.py's timer,
tools/bench_detect.py's held-out frames, tools/bench_loop.py, tools/bench_start.py):

* closed loop, warm, rendered, HSV (linear): real-time factor scaled to a 50 ms python
  reference (goal >= 50x, i.e. 60 s of flight in <= 1.2 s x reference / 50 ms);
* render one 1280x720 frame / the blur (goal <= 0.4);
* per decision, outside render + detect: the warm landings' wall time less the time
  spent in `Renderer.render` and the detector's ``detect`` (each timed as the landings
  call them), as % of their wall time (goal <= 10 %);
* the CNN on one core, p50 / the blur (goal <= 1.0), with its recall;
* the loop over Zenoh, capture -> command applied, p99 / the blur (goal <= 3, 0 lost);
* ``hil up`` (lockstep and live), start to the first camera frame (goal <= 1.5 s);
* the full release suite on 2 cores, read from ``--suite-json`` (a ``hil suite`` /
  ``tools/bench_landing.py --json`` results file: it takes minutes), else skipped.

Then the reference figures (tools/benchref.py) measured in the same run. ``--quick``
measures each row on a few samples, ``hil up``'s start on fixture-hop (for the test of
the table's shape, not a figure).
Exit 0 whatever is met: the table is the result.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_detect
import bench_loop
import bench_start
import cv2
from bench_pipeline import timed
from benchref import reference_line, reference_ms

#: The short complete landing ``--quick`` starts ``hil up`` on.
QUICK_START_SCENARIO = Path(__file__).resolve().parents[1] / "fixtures/scenarios/fixture-hop.toml"

#: The table's columns.
COLUMNS = ("figure", "measured", "ratio", "goal", "met")


@dataclass(frozen=True)
class Row:
    """One line of the table: what, the figure, its ratio to the reference, the goal."""

    figure: str
    measured: str
    ratio: str
    goal: str
    met: str


def _met(ok: bool) -> str:
    return "met" if ok else "not met"


class _Timed:
    """A detector that adds the wall time of each ``detect`` to ``spent_s``."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.spent_s = 0.0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def detect(self, image: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return self.inner.detect(image)
        finally:
            self.spent_s += time.perf_counter() - t0


@contextlib.contextmanager
def _timed_render() -> Iterator[list[float]]:
    """While open, every `Renderer.render` adds its wall time to the list's one item."""
    from hil.sim.render import Renderer

    spent = [0.0]
    original = Renderer.render

    def render(self: Any, *args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return original(self, *args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0

    Renderer.render = render  # type: ignore[method-assign]
    try:
        yield spent
    finally:
        Renderer.render = original  # type: ignore[method-assign]


def landing_rows(quick: bool, py_ms: float, blur_ms: float) -> list[Row]:
    """The closed loop, render and per-decision rows (one set of warm landings)."""
    from hil.core.camera import MAVIC_AIR_LIVE
    from hil.detect.hsv import HsvDetector
    from hil.land import run_landing
    from hil.sim.render import PlatformPose, Renderer
    from hil.sim.scenario import load_scenario
    from hil.sim.world import STREAM_RENDER, stream_rng

    scenario = load_scenario("linear")
    detector = _Timed(HsvDetector())
    run_landing(scenario, 100, detector=detector)  # cold: builds the ground texture
    sim_s = wall_s = 0.0
    decisions, seed = 0, 1
    detector.spent_s = 0.0
    with _timed_render() as render_spent:
        while sim_s < (1.0 if quick else 60.0):
            result = run_landing(scenario, seed, detector=detector)
            sim_s, wall_s = sim_s + result.time_s, wall_s + result.wall_s
            decisions += result.frames_processed
            seed += 1
    inside_s = render_spent[0] + detector.spent_s
    factor = sim_s / wall_s * py_ms / 50.0  # scaled to a 50 ms python reference
    per_60 = 60.0 * wall_s / sim_s

    n = 20 if quick else 200
    renderer = Renderer(MAVIC_AIR_LIVE, scenario.render, 1)
    rng = stream_rng(1, STREAM_RENDER)
    poses = [((-2.0 + 0.01 * k, 0.3, 2.0 + 0.14 * k), 0.0, -60.0 - 0.15 * k) for k in range(n)]
    platform = PlatformPose(0.0, 0.0, 10.0)
    it = iter(range(10**9))
    render_ms, _ = timed(lambda: renderer.render(*poses[next(it) % n][:3], platform, rng), n)
    decision_ms = 1e3 * wall_s / max(1, decisions)
    outside_ms = 1e3 * (wall_s - inside_s) / max(1, decisions)
    outside = 100.0 * outside_ms / decision_ms
    return [
        Row(
            "closed loop, warm, rendered, HSV (x real time)",
            f"{sim_s / wall_s:.1f}x; 60 s in {per_60:.2f} s",
            f"{factor:.1f}x at 50 ms",
            ">= 50x at 50 ms",
            _met(factor >= 50.0),
        ),
        Row(
            "render one 1280x720 frame / blur",
            f"{render_ms:.2f} ms",
            f"{render_ms / blur_ms:.2f}",
            "<= 0.4",
            _met(render_ms / blur_ms <= 0.4),
        ),
        Row(
            "per decision, outside render + detect",
            f"{outside_ms:.2f} of {decision_ms:.2f} ms",
            f"{outside:.0f} %",
            "<= 10 %",
            _met(outside <= 10.0),
        ),
    ]


def cnn_row(quick: bool, blur_ms: float) -> Row:
    """The CNN's p50 on one core over bench_detect's held-out frames, with its recall."""
    import statistics

    from hil.detect.registry import load_detector

    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # one core, as bench_detect holds it
    try:
        scores, times = bench_detect.score_detectors(
            {"cnn": load_detector("cnn", "cpu")}, 4 if quick else 60, 1000
        )
    finally:
        cv2.setNumThreads(threads)
    p50 = statistics.median(times["cnn"]) * 1e3
    recall = scores["cnn"]["all"].recall
    return Row(
        "CNN detector, one core, p50 / blur",
        f"{p50:.2f} ms, recall {100 * recall:.1f} % of {len(times['cnn'])}",
        f"{p50 / blur_ms:.2f}",
        "<= 1.0 at recall >= 97.9 %",
        _met(p50 / blur_ms <= 1.0 and recall >= 0.979),
    )


def loop_row(quick: bool, blur_ms: float) -> Row:
    """tools/bench_loop.py's p99 (capture -> command applied) and lost count."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        bench_loop.main(["--duration", "5" if quick else "20", "--json"])
    doc = json.loads(out.getvalue())
    p99, lost = doc["e2e"]["p99_ms"], doc["lost"]["total"]
    if p99 is None:
        return Row("loop over Zenoh, p99 / blur", "no frame timed", "-", "<= 3, 0 lost", "not met")
    return Row(
        "loop over Zenoh, capture -> command, p99 / blur",
        f"{p99:.2f} ms, {lost} lost",
        f"{p99 / blur_ms:.2f}",
        "<= 3, 0 lost",
        _met(p99 / blur_ms <= 3.0 and lost == 0),
    )


def start_rows(quick: bool) -> list[Row]:
    """``hil up`` start to first frame, lockstep and live (tools/bench_start.py)."""
    # --quick: fixture-hop (4.8 s), as the start does not depend on the flight; the
    # figure is static's, whose live run is its whole landing in real time (17 s).
    scenario = str(QUICK_START_SCENARIO) if quick else "static"
    rows = []
    for mode in ("lockstep", "live"):
        s = bench_start.median_start(scenario, mode == "lockstep", 1)
        rows.append(
            Row(
                f"hil up {mode}, start -> first frame",
                f"{s.first_frame_s:.2f} s (run {s.wall_s:.1f} s)",
                "-",
                f"<= {bench_start.GOAL_S} s",
                _met(s.first_frame_s <= bench_start.GOAL_S),
            )
        )
    return rows


def suite_row(path: Path | None) -> Row:
    """The release suite's wall time from a results file, or the row skipped."""
    name = "full release suite on 2 cores"
    if path is None:
        why = "skipped: takes minutes; give --suite-json (make bench SUITE_JSON=FILE)"
        return Row(name, why, "-", "<= 10 min", "-")
    doc = json.loads(path.read_text(encoding="utf-8"))
    wall_s, jobs = float(doc["wall_s"]), int(doc["jobs"])
    return Row(
        name,
        f"{wall_s / 60:.1f} min on {jobs} jobs ({path.name})",
        "-",
        "<= 10 min",
        _met(wall_s <= 600.0),
    )


def format_table(rows: Sequence[Row]) -> str:
    """The rows as one aligned text table under `COLUMNS`."""
    cells = [COLUMNS, *((r.figure, r.measured, r.ratio, r.goal, r.met) for r in rows)]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    lines = ["  ".join(c[i].ljust(widths[i]) for i in range(len(COLUMNS))).rstrip() for c in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure every row and print the table and the reference figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few samples: the table's shape")
    parser.add_argument("--suite-json", type=Path, help="a hil-suite results file")
    args = parser.parse_args(argv)
    if args.suite_json is not None and not args.suite_json.is_file():
        print(f"bench_all: --suite-json {args.suite_json}: no such file", file=sys.stderr)
        return 2
    py_ms, blur_ms = reference_ms()
    rows = landing_rows(args.quick, py_ms, blur_ms)
    rows.append(cnn_row(args.quick, blur_ms))
    rows.append(loop_row(args.quick, blur_ms))
    rows.extend(start_rows(args.quick))
    rows.append(suite_row(args.suite_json))
    print(format_table(rows))
    print(reference_line(py_ms, blur_ms) + " (before the rows)")
    print(reference_line(*reference_ms()) + " (after the rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
