"""pytest plugin: ``pytest --hil-suite SUITE`` runs a suite's landings as test items.

Each (scenario, seed) of the suite becomes one item with a readable id, e.g.
``fixtures/suites/release.toml::linear-seed3``; it fails when the landing is not
inside the target (or the run raised). So a release gates in any CI that runs
pytest, with pytest's own reporting (``--junitxml``, ``-k linear``, ``--lf``), and
pytest-xdist spreads the items over processes (``-n auto``) or machines
(``--tx ssh=host//python=...``) with no further work: every worker collects the
same items from the same file, in the same order.

Registered as the ``hil`` ``pytest11`` entry point; without it, load it with
``pytest -p hil.pytest_plugin``.

Options: ``--hil-suite SUITE`` (repeatable), ``--hil-seeds N`` (seeds 1..N instead
of the file's), ``--hil-policy SPEC`` (another policy). When no test path is
given on the command line, only the suites run (not the ``testpaths``).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from hil.errors import HilError
from hil.report.runner import run_job
from hil.report.suite import Job, Suite
from hil.report.suite_file import load_suite
from hil.results import LandingResult, RunError

__all__ = ["LandingItem", "LandingMissedError", "SuiteFile"]

_SUITES = pytest.StashKey[set[Path]]()


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--hil-suite``, ``--hil-seeds`` and ``--hil-policy``."""
    group = parser.getgroup("hil", "hil regression suites")
    group.addoption(
        "--hil-suite",
        action="append",
        default=[],
        metavar="SUITE",
        help="collect every (scenario, seed) of this suite .toml as a test item",
    )
    group.addoption(
        "--hil-seeds", type=int, default=None, metavar="N", help="run seeds 1..N of each suite"
    )
    group.addoption(
        "--hil-policy", default=None, metavar="SPEC", help="policy spec, e.g. baseline:no-side"
    )


def pytest_configure(config: pytest.Config) -> None:
    """Add the suite files to the paths pytest collects."""
    suites = [Path(s) for s in config.getoption("hil_suite")]
    config.stash[_SUITES] = {p.resolve() for p in suites}
    if not suites:
        return
    seeds = config.getoption("hil_seeds")
    if seeds is not None and seeds < 1:
        raise pytest.UsageError(f"--hil-seeds: expected an integer >= 1, found {seeds}")
    if config.args_source != pytest.Config.ArgsSource.ARGS:
        config.args[:] = []  # no path given: run the suites only, not the testpaths
    for path in suites:
        if not path.is_file():
            raise pytest.UsageError(f"--hil-suite: no such suite file: {path}")
        if str(path) not in config.args:
            config.args.append(str(path))


def pytest_collect_file(file_path: Path, parent: pytest.Collector) -> SuiteFile | None:
    """Collect a file named by ``--hil-suite`` as a `SuiteFile`."""
    if file_path.resolve() in parent.config.stash.get(_SUITES, set()):
        return SuiteFile.from_parent(parent, path=file_path)
    return None


class LandingMissedError(Exception):
    """A suite item's landing missed the target, or its run raised."""


class SuiteFile(pytest.File):
    """A suite ``.toml``: one `LandingItem` per (scenario, seed)."""

    def collect(self) -> Iterator[LandingItem]:
        """Load the suite and yield its jobs in order."""
        suite = load_suite(self.path)
        seeds = self.config.getoption("hil_seeds")
        if seeds is not None:
            suite = suite.with_seeds(seeds)
        policy = self.config.getoption("hil_policy")
        if policy is not None:
            suite = suite.with_policy(policy)
        for job in suite.jobs():
            yield LandingItem.from_parent(self, name=job.id, job=job, suite=suite)

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        """A bad suite file is one line, as on the command line."""
        if isinstance(excinfo.value, HilError):
            return f"error: {excinfo.value}"
        return str(super().repr_failure(excinfo))


class LandingItem(pytest.Item):
    """One (scenario, seed) landing of a suite.

    Attributes:
        job: The run.
        suite: The suite it belongs to.
    """

    def __init__(self, *, job: Job, suite: Suite, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.job = job
        self.suite = suite

    def runtest(self) -> None:
        """Fly the landing; raise `LandingMissedError` unless it lands inside the target."""
        record, _ = run_job(self.job)
        self.user_properties.append(("policy", self.job.policy))
        if isinstance(record, RunError):
            raise LandingMissedError(f"{self.name}: the run raised {record.error}\n{record.detail}")
        self._record_properties(record)
        if not record.inside_target:
            if record.landed:
                what = f"landed {100 * record.deviation_m:.1f} cm from the centre"
            else:
                what = f"did not land within {record.time_s:.1f} s"
            raise LandingMissedError(f"{self.name}: {what}, outside the target")

    def _record_properties(self, record: LandingResult) -> None:
        for key in ("deviation_m", "time_s", "target_lost_frames", "digest"):
            self.user_properties.append((key, getattr(record, key)))

    def repr_failure(self, excinfo: pytest.ExceptionInfo[BaseException], style: Any = None) -> str:
        """A missed landing is its one-line message, not a traceback."""
        if isinstance(excinfo.value, LandingMissedError):
            return str(excinfo.value)
        return str(super().repr_failure(excinfo, style=style))

    def reportinfo(self) -> tuple[Path, int | None, str]:
        """Where the item comes from: the suite file and the run's id."""
        return self.path, None, f"hil suite {self.suite.name}: {self.name}"
