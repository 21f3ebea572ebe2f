"""The suite runner: every (scenario, seed) of a suite, in process or in worker processes.

`run_suite` runs every (scenario, seed) as an independent job, in process for
``jobs=1`` or in a `ProcessPoolExecutor`, and returns the records in job order
(scenario order, then seed order) whatever the number of workers, so that the
output is the same for any ``jobs``. A job that raises becomes a `RunError`
record; the suite goes on.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass

from hil.detect.registry import load_detector
from hil.land import run_landing
from hil.policy.registry import load_policy
from hil.report.suite import Job, Suite
from hil.report.trace import Trace, TraceRecorder
from hil.results import Record, RunError

__all__ = ["Progress", "SuiteRun", "run_job", "run_suite"]


def run_job(job: Job) -> tuple[Record, Trace | None]:
    """Run one job; an exception becomes a `RunError` record.

    Module-level so that worker processes can import it.

    Args:
        job: The job.

    Returns:
        The record, and the trace when the job asked for one and the run finished.
    """
    recorder = TraceRecorder() if job.trace else None
    try:
        policy = load_policy(job.policy)
        detector = load_detector(job.detector)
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
    ray: str | None = None,
) -> SuiteRun:
    """Run every (scenario, seed) of a suite.

    Args:
        suite: The suite.
        jobs: Worker processes; 1 runs in this process.
        trace: Record a `Trace` per run (for the HTML report).
        progress: Called after each run, in completion order.
        ray: Run every job as a task on this Ray cluster (``auto`` or the head's
            ``HOST:PORT``; `hil.report.ray_runner`) instead of local processes.

    Returns:
        The records in job order, identical for any ``jobs``.
    """
    work = suite.jobs(trace=trace)
    outcomes: list[tuple[Record, Trace | None] | None] = [None] * len(work)
    t0 = time.perf_counter()
    done = 0
    jobs = max(1, min(jobs, len(work)))
    if ray is not None:
        from hil.report.ray_runner import run_on_ray

        def on_done(job: Job, outcome: tuple[Record, Trace | None]) -> None:
            nonlocal done
            outcomes[job.index] = outcome
            done += 1
            if progress is not None:
                progress(done, len(work), outcome[0])

        jobs = run_on_ray(work, ray, run_job, on_done)
    elif jobs == 1:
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
