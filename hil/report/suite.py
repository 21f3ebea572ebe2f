"""Regression suites: a TOML file of scenarios x seeds, run in worker processes.

A suite file (every key but ``scenarios`` is optional)::

    name = "release"                   # default: the file's stem
    description = "every built-in scenario, the release gate"
    scenarios = ["static", "linear", "my/custom.toml"]   # built-in names or paths
    seeds = 10                         # a count N (seeds 1..N) or a list [3, 7, 11]
    policy = "baseline"                # a `hil.policy.registry` spec
    disable_branches = []              # e.g. ["yaw"]: the degraded candidate
    detector = "hsv"                   # hsv
    geometry = "linear"                # linear | exact

    [tolerances]                       # the verdict (see `Tolerances`)
    min_success_rate = 0.9
    max_success_drop = 0.05
    max_deviation_increase_m = 0.02
    max_time_increase_s = 2.0
    max_new_errors = 0
    alpha = 0.05

Paths in ``scenarios`` are relative to the suite file. Any problem raises one
`SuiteError` naming the file and the key, e.g. ``suite s.toml: scenarios[2]:
expected a built-in scenario (...) or the path of a .toml file, found 'nope' (no
such file)``.

`run_suite` runs every (scenario, seed) as an independent job, in process for
``jobs=1`` or in a `ProcessPoolExecutor`, and returns the records in job order
(scenario order, then seed order) whatever the number of workers, so that the
output is the same for any ``jobs``. A job that raises becomes a `RunError`
record; the suite goes on.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hil.detect.hsv import HsvDetector
from hil.detect.protocol import Detector
from hil.land import run_landing
from hil.pipeline import STAGES, StepResult
from hil.policy.registry import PolicySpecError, load_policy
from hil.policy.wrappers import BRANCHES
from hil.report.errors import SuiteError
from hil.report.table import paper_table
from hil.results import Record, RunError, Tolerances, landings, record_totals, run_id
from hil.results.tolerances import TOLERANCE_KEYS
from hil.results.values import BadValueError
from hil.sim.errors import ScenarioError
from hil.sim.scenario import Scenario, load_scenario
from hil.sim.world import World
from hil.tomlfile import parse_toml

__all__ = [
    "DETECTORS",
    "GEOMETRIES",
    "Job",
    "Suite",
    "SuiteRun",
    "Trace",
    "format_suite_summary",
    "load_suite",
    "parse_suite",
    "run_job",
    "run_suite",
    "suite_verdict",
]

#: Detector names a suite may ask for, and how each is built.
DETECTORS: dict[str, Callable[[], Detector]] = {"hsv": HsvDetector}
#: Geometry models of the controller.
GEOMETRIES: tuple[str, ...] = ("linear", "exact")


# --- records -------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Trace:
    """What the plots need from one run, sampled at each processed frame.

    Attributes:
        t_s: Stream time of each sample (the decision tick), s.
        uav: (N, 3) aircraft x, y, z (ENU, m).
        platform: (N, 2) platform centre x, y (m).
        latency_ms: Per stage of `hil.pipeline.STAGES` and ``total``: the (N,)
            wall-clock durations, ms.
        touchdown: Aircraft (x, y) at touchdown, or None.
    """

    t_s: NDArray[np.float64]
    uav: NDArray[np.float64]
    platform: NDArray[np.float64]
    latency_ms: dict[str, NDArray[np.float64]]
    touchdown: tuple[float, float] | None


class _TraceRecorder:
    """The ``on_step`` callback of `run_landing` that builds a `Trace`."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, float, float, float, float, float]] = []
        self.latency: dict[str, list[float]] = {name: [] for name in (*STAGES, "total")}
        self.world: World | None = None

    def __call__(self, step: StepResult, world: World) -> None:
        state = world.state
        uav, platform = state.uav, state.platform
        self.rows.append((world.t_ns / 1e9, uav.x, uav.y, uav.z, platform.x, platform.y))
        total = 0.0
        for timing in step.timings:
            ms = timing.duration_ns / 1e6
            self.latency.setdefault(timing.name, []).append(ms)
            total += ms
        self.latency["total"].append(total)
        self.world = world

    def trace(self) -> Trace:
        rows = np.array(self.rows, dtype=np.float64).reshape(-1, 6)
        touchdown = self.world.touchdown if self.world is not None else None
        return Trace(
            t_s=rows[:, 0],
            uav=rows[:, 1:4],
            platform=rows[:, 4:6],
            latency_ms={k: np.array(v, dtype=np.float64) for k, v in self.latency.items()},
            touchdown=(touchdown.uav_x, touchdown.uav_y) if touchdown is not None else None,
        )


# --- suite files ---------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Job:
    """One (scenario, seed) run of a suite; picklable, for a worker process.

    Attributes:
        index: Position in the suite's job order.
        scenario: The scenario.
        seed: The seed.
        policy: Policy spec (`hil.policy.registry.load_policy`).
        detector: A name of `DETECTORS`.
        geometry: One of `GEOMETRIES`.
        trace: Also record a `Trace` for the plots.
    """

    index: int
    scenario: Scenario
    seed: int
    policy: str
    detector: str = "hsv"
    geometry: str = "linear"
    trace: bool = False

    @property
    def id(self) -> str:
        """Readable id, e.g. ``linear-seed3``."""
        return run_id(self.scenario.name, self.seed)


def _combine_policy(policy: str, disabled: Sequence[str]) -> str:
    """Append ``no-<branch>`` modifiers to a policy spec."""
    if not disabled:
        return policy
    name, _, modifiers = policy.partition(":")
    mods = [m for m in modifiers.split(",") if m]
    mods += [f"no-{b}" for b in disabled if f"no-{b}" not in mods]
    return f"{name}:{','.join(mods)}"


@dataclass(frozen=True, slots=True)
class Suite:
    """A parsed suite file.

    Attributes:
        name: Suite name.
        source: The file it came from.
        description: Free text.
        scenarios: The scenarios, in file order.
        scenario_specs: How the file names each (built-in name or path as written).
        seeds: Seeds run for every scenario, in order.
        policy: Policy spec as written.
        disable_branches: Branches forced to 0 on top of ``policy``.
        detector: Detector name.
        geometry: Geometry model.
        tolerances: Verdict thresholds.
    """

    name: str
    source: str
    scenarios: tuple[Scenario, ...]
    scenario_specs: tuple[str, ...]
    seeds: tuple[int, ...] = tuple(range(1, 11))
    description: str = ""
    policy: str = "baseline"
    disable_branches: tuple[str, ...] = ()
    detector: str = "hsv"
    geometry: str = "linear"
    tolerances: Tolerances = field(default_factory=Tolerances)

    @property
    def policy_spec(self) -> str:
        """The policy under test: ``policy`` with the disabled branches appended."""
        return _combine_policy(self.policy, self.disable_branches)

    def with_seeds(self, count: int) -> Suite:
        """The same suite with seeds 1..count."""
        return dataclasses.replace(self, seeds=tuple(range(1, count + 1)))

    def with_policy(self, spec: str) -> Suite:
        """The same suite with another policy (and no disabled branches).

        Raises:
            PolicySpecError: The spec names no policy.
        """
        load_policy(spec)
        return dataclasses.replace(self, policy=spec, disable_branches=())

    def jobs(self, *, trace: bool = False) -> list[Job]:
        """Every (scenario, seed), in scenario order then seed order."""
        pairs = [(s, seed) for s in self.scenarios for seed in self.seeds]
        spec = self.policy_spec
        return [
            Job(i, s, seed, spec, self.detector, self.geometry, trace)
            for i, (s, seed) in enumerate(pairs)
        ]

    def to_json(self) -> dict[str, object]:
        """Return the suite's settings as recorded in the results file."""
        return {
            "name": self.name,
            "source": self.source,
            "description": self.description,
            "scenarios": [s.name for s in self.scenarios],
            "scenario_specs": list(self.scenario_specs),
            "seeds": list(self.seeds),
            "policy": self.policy_spec,
            "detector": self.detector,
            "geometry": self.geometry,
            "tolerances": self.tolerances.to_json(),
        }


def _seeds(value: Any) -> tuple[int, ...]:
    expected = "a count >= 1 or a non-empty list of distinct integers >= 0"
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise BadValueError(expected)
        return tuple(range(1, value + 1))
    if not isinstance(value, list) or not value:
        raise BadValueError(expected)
    if not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in value):
        raise BadValueError(expected)
    if len(set(value)) != len(value):
        raise BadValueError(expected)
    return tuple(value)


def _text(value: Any) -> str:
    if not isinstance(value, str):
        raise BadValueError("a string")
    return value


def _name(value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise BadValueError("a non-empty string")
    return value


def _policy(value: Any) -> str:
    if not isinstance(value, str):
        raise BadValueError("a policy spec such as 'baseline' or 'baseline:no-yaw'")
    try:
        load_policy(value)
    except PolicySpecError as exc:
        raise BadValueError(exc.expected) from None
    return value


def _branches(value: Any) -> tuple[str, ...]:
    expected = "a list of branches among " + ", ".join(repr(b) for b in BRANCHES)
    if not isinstance(value, list) or not all(isinstance(b, str) and b in BRANCHES for b in value):
        raise BadValueError(expected)
    return tuple(b for b in BRANCHES if b in value)


def _choice(choices: Sequence[str]) -> Callable[[Any], str]:
    def parse(value: Any) -> str:
        if not isinstance(value, str) or value not in choices:
            raise BadValueError("one of " + ", ".join(repr(c) for c in choices))
        return value

    return parse


def _scenario_list(value: Any) -> list[str]:
    if not isinstance(value, list) or not value:
        raise BadValueError("a non-empty list of built-in scenario names or .toml paths")
    return list(value)


_TOP_KEYS: dict[str, Callable[[Any], Any]] = {
    "name": _name,
    "description": _text,
    "scenarios": _scenario_list,
    "seeds": _seeds,
    "policy": _policy,
    "disable_branches": _branches,
    "detector": _choice(sorted(DETECTORS)),
    "geometry": _choice(GEOMETRIES),
}


def _is_bare_name(text: str) -> bool:
    """The rule of `hil.sim.scenario.load_scenario`: no directory, no ``.toml``."""
    return not text.endswith(".toml") and "/" not in text and os.sep not in text


def _load_scenarios(
    source: str, base: Path, specs: list[Any]
) -> tuple[tuple[Scenario, ...], tuple[str, ...]]:
    scenarios: list[Scenario] = []
    seen: dict[str, int] = {}
    for i, spec in enumerate(specs):
        key = f"scenarios[{i}]"
        if not isinstance(spec, str) or not spec:
            raise SuiteError(source, key, "a built-in scenario name or a .toml path", spec)
        where: str | Path = spec if _is_bare_name(spec) else base / spec
        try:
            scenario = load_scenario(where)
        except ScenarioError as exc:
            if exc.key:  # a problem inside the scenario file: pass its words on
                text = f"{exc.source}: {exc.key}: expected {exc.expected}, found {exc.found_text}"
                raise SuiteError(source, key, "a valid scenario", spec, found_text=text) from None
            found = f"{spec!r} ({exc.found_text})" if exc.found_text != repr(spec) else None
            raise SuiteError(source, key, exc.expected, spec, found_text=found) from None
        if scenario.name in seen:
            raise SuiteError(
                source,
                key,
                f"a scenario whose name is not already used by scenarios[{seen[scenario.name]}]",
                spec,
                found_text=f"{spec!r} (named {scenario.name!r})",
            )
        seen[scenario.name] = i
        scenarios.append(scenario)
    return tuple(scenarios), tuple(specs)


def _toml(text: str, source: str) -> dict[str, Any]:
    return parse_toml(text, source, SuiteError)


def parse_suite(
    text: str, source: str = "<string>", base: Path | None = None, default_name: str = "suite"
) -> Suite:
    """Parse the TOML text of a suite and load its scenarios.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.
        base: Directory that relative scenario paths start from (default: cwd).
        default_name: The name when the text sets none.

    Returns:
        The suite.

    Raises:
        SuiteError: Bad TOML, unknown key, bad value, or a scenario that cannot be
            loaded.
    """
    doc = _toml(text, source)
    values: dict[str, Any] = {}
    tolerances: dict[str, Any] = {}
    for key, raw in doc.items():
        if key == "tolerances":
            if not isinstance(raw, dict):
                raise SuiteError(source, "[tolerances]", "a table", raw)
            for tkey, traw in raw.items():
                parser = TOLERANCE_KEYS.get(tkey)
                if parser is None:
                    expected = "one of the keys " + ", ".join(sorted(TOLERANCE_KEYS))
                    raise SuiteError(
                        source,
                        f"[tolerances] {tkey}",
                        expected,
                        tkey,
                        found_text=f"unknown key {tkey!r}",
                    )
                try:
                    tolerances[tkey] = parser(traw)
                except BadValueError as bad:
                    raise SuiteError(
                        source,
                        f"[tolerances] {tkey}",
                        bad.expected,
                        traw,
                        found_text=bad.found_text,
                    ) from None
            continue
        parser = _TOP_KEYS.get(key)
        if parser is None:
            expected = "one of the keys " + ", ".join(sorted(_TOP_KEYS)) + " or [tolerances]"
            raise SuiteError(source, key, expected, key, found_text=f"unknown key {key!r}")
        try:
            values[key] = parser(raw)
        except BadValueError as bad:
            raise SuiteError(source, key, bad.expected, raw, found_text=bad.found_text) from None
    if "scenarios" not in values:
        raise SuiteError(
            source,
            "scenarios",
            "a non-empty list of built-in scenario names or .toml paths",
            None,
            found_text="no scenarios key",
        )
    scenarios, specs = _load_scenarios(source, base or Path.cwd(), values.pop("scenarios"))
    return Suite(
        name=values.pop("name", default_name),
        source=source,
        scenarios=scenarios,
        scenario_specs=specs,
        tolerances=Tolerances(**tolerances),
        **values,
    )


def load_suite(path: str | os.PathLike[str]) -> Suite:
    """Load a suite file.

    Args:
        path: The ``.toml`` file.

    Returns:
        The suite; relative scenario paths are resolved against its directory.

    Raises:
        SuiteError: Missing file or a bad suite (see `parse_suite`).
    """
    p = Path(path)
    source = str(p)
    if not p.is_file():
        what = "no such file" if not p.exists() else "not a file"
        raise SuiteError(source, "", "a suite .toml file", source, found_text=what)
    try:
        text = p.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SuiteError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_suite(text, source, p.resolve().parent, p.stem)


# --- running -------------------------------------------------------------------------


def run_job(job: Job) -> tuple[Record, Trace | None]:
    """Run one job; an exception becomes a `RunError` record.

    Module-level so that worker processes can import it.

    Args:
        job: The job.

    Returns:
        The record, and the trace when the job asked for one and the run finished.
    """
    recorder = _TraceRecorder() if job.trace else None
    try:
        policy = load_policy(job.policy)
        detector = DETECTORS[job.detector]()
        result = run_landing(
            job.scenario,
            job.seed,
            policy,
            geometry=job.geometry,
            detector=detector,
            on_step=recorder,
        )
    except Exception as exc:  # any crash of one run is reported, not fatal
        message = f"{type(exc).__name__}: {exc}".replace("\n", " ")
        return (
            RunError(job.scenario.name, job.seed, job.policy, message, traceback.format_exc()),
            None,
        )
    return result, (recorder.trace() if recorder is not None else None)


@dataclass(frozen=True, slots=True)
class SuiteRun:
    """The outcome of `run_suite`.

    Attributes:
        suite: The suite that ran.
        records: One per job, in job order.
        traces: One per job (None without tracing or for an error).
        wall_s: Wall-clock duration.
        jobs: Worker processes used (1: in process).
    """

    suite: Suite
    records: tuple[Record, ...]
    traces: tuple[Trace | None, ...]
    wall_s: float
    jobs: int


#: Called after each finished run with (finished count, total, the record).
Progress = Callable[[int, int, Record], None]


def run_suite(
    suite: Suite,
    *,
    jobs: int = 1,
    trace: bool = False,
    progress: Progress | None = None,
) -> SuiteRun:
    """Run every (scenario, seed) of a suite.

    Args:
        suite: The suite.
        jobs: Worker processes; 1 runs in this process.
        trace: Record a `Trace` per run (for the HTML report).
        progress: Called after each run, in completion order.

    Returns:
        The records in job order, identical for any ``jobs``.
    """
    work = suite.jobs(trace=trace)
    outcomes: list[tuple[Record, Trace | None] | None] = [None] * len(work)
    t0 = time.perf_counter()
    done = 0
    jobs = max(1, min(jobs, len(work)))
    if jobs == 1:
        for job in work:
            outcome = run_job(job)
            outcomes[job.index] = outcome
            done += 1
            if progress is not None:
                progress(done, len(work), outcome[0])
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures: dict[Future[tuple[Record, Trace | None]], Job] = {
                pool.submit(run_job, job): job for job in work
            }
            for future in as_completed(futures):
                job = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # the worker itself died (BrokenProcessPool)
                    error = f"{type(exc).__name__}: {exc}".replace("\n", " ")
                    outcome = (RunError(job.scenario.name, job.seed, job.policy, error), None)
                outcomes[job.index] = outcome
                done += 1
                if progress is not None:
                    progress(done, len(work), outcome[0])
    wall = time.perf_counter() - t0
    finished = [o for o in outcomes if o is not None]
    return SuiteRun(
        suite=suite,
        records=tuple(o[0] for o in finished),
        traces=tuple(o[1] for o in finished),
        wall_s=wall,
        jobs=jobs,
    )


# --- totals, summary and verdict -------------------------------------------------------


def suite_verdict(records: Sequence[Record], tolerances: Tolerances) -> list[str]:
    """The reasons a suite fails on its own (no baseline); empty when it passes.

    A suite fails when any run raised, or when its success rate is below
    ``min_success_rate``. Single landings outside the target do not fail it.
    """
    reasons = []
    errors = len(records) - len(landings(records))
    if errors:
        reasons.append(f"errors: {errors} run(s) raised")
    t = record_totals(records)
    if t.runs and t.success_rate < tolerances.min_success_rate:
        reasons.append(
            f"success_rate: {100 * t.success_rate:.1f}% is below min_success_rate "
            f"{100 * tolerances.min_success_rate:.1f}%"
        )
    return reasons


def _cm(value: float) -> str:
    return f"{100 * value:.1f} cm" if math.isfinite(value) else "-"


def _scenario_row(name: str, records: Sequence[Record]) -> str:
    t = record_totals(records)
    errors = len(records) - len(landings(records))
    rate = f"{100 * t.success_rate:.0f}%" if t.runs else "-"
    time_s = f"{t.mean_time_s:.1f} s" if math.isfinite(t.mean_time_s) else "-"
    return (
        f"{name:<16} {t.runs:>5} {errors:>6} {t.inside_target:>7} {rate:>6} "
        f"{_cm(t.mean_deviation_m):>9} {_cm(t.p95_deviation_m):>9} {time_s:>8} "
        f"{t.target_lost_frames:>6}"
    )


def format_suite_summary(run: SuiteRun) -> str:
    """The text `hil suite` prints: per scenario the paper's table, then the totals."""
    suite, records = run.suite, run.records
    lines = [
        f"hil suite {suite.name}: {len(suite.scenarios)} scenarios x {len(suite.seeds)} seeds "
        f"= {len(records)} runs, policy {suite.policy_spec}, detector {suite.detector}, "
        f"geometry {suite.geometry}"
    ]
    by_scenario = {s.name: [r for r in records if r.scenario == s.name] for s in suite.scenarios}
    for name, mine in by_scenario.items():
        done = landings(mine)
        t = record_totals(mine)
        lines += ["", f"## {name}: {t.inside_target}/{t.runs} inside the target"]
        lines.append(paper_table(done) if done else "(no landing finished)")
        errors = [r for r in mine if isinstance(r, RunError)]
        if errors:
            lines.append(f"errors: {', '.join(run_id(r.scenario, r.seed) for r in errors)}")
    header = (
        f"{'scenario':<16} {'runs':>5} {'errors':>6} {'inside':>7} {'rate':>6} "
        f"{'mean dev':>9} {'p95 dev':>9} {'time':>8} {'lost':>6}"
    )
    lines += ["", header, "-" * len(header)]
    lines += [_scenario_row(name, mine) for name, mine in by_scenario.items()]
    lines += ["-" * len(header), _scenario_row("all", records)]
    t = record_totals(records)
    n_err = len(records) - len(landings(records))
    rate = (
        f"{100 * t.success_rate:.1f}%, 95% CI {100 * t.ci95[0]:.1f}-{100 * t.ci95[1]:.1f}%"
        if t.runs
        else "-"
    )
    lines += [
        "",
        f"runs {t.runs} ({n_err} errors), landed {t.landed}, "
        f"inside target {t.inside_target} ({rate})",
        f"deviation mean {_cm(t.mean_deviation_m)}, median {_cm(t.median_deviation_m)}, "
        f"p95 {_cm(t.p95_deviation_m)}",
        f"mean time to land {t.mean_time_s:.1f} s, target-lost frames {t.target_lost_frames}",
        f"wall {run.wall_s:.1f} s with {run.jobs} job(s)",
    ]
    missed = [
        f"{run_id(r.scenario, r.seed)} ({_cm(r.deviation_m) if r.landed else 'timeout'})"
        for r in landings(records)
        if not r.inside_target
    ]
    if missed:
        lines.append("outside the target: " + ", ".join(missed))
    for r in records:
        if isinstance(r, RunError):
            lines.append(f"error {run_id(r.scenario, r.seed)}: {r.error}")
    return "\n".join(lines)
