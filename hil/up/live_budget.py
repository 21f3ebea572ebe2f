"""The budget verdict of a live run: ``hil budget --live``.

`live_budget` flies one `hil.up.run.run_up` landing with the nodes live over Zenoh,
records its topics to a temporary MCAP file and judges the stage timings the runner
and the bridge published there (`hil.budget.budget_from_log`): capture to command
applied, across the processes, rather than one process's own work. A fault of the
run itself fails the verdict too (`LiveBudget.faults`): a node's stall or camera
frames lost in transport leave the timings of frames that never came out of the
figures, so the stamps alone would pass a run that missed its rate.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil.budget import budget_from_log, detector_of_log
from hil.core.budget import BudgetReport
from hil.up.launch import Launch
from hil.up.run import run_up
from hil.up.supervisor import stall_span

__all__ = ["LiveBudget", "live_budget"]


@dataclass(frozen=True)
class LiveBudget:
    """The budget of a live run and what went wrong in the run itself.

    Attributes:
        report: The stage timings judged (`budget_from_log`).
        skipped: The malformed timing messages skipped.
        detector: The detector the runner flew (`detector_of_log`).
        stalls: The nodes' stalls (`hil.up.supervisor.Stall.to_json`'s objects).
        frames_lost: Camera frames lost in transport (the runner's sequence gaps).
    """

    report: BudgetReport
    skipped: int
    detector: dict[str, str]
    stalls: list[dict[str, Any]] = field(default_factory=list)
    frames_lost: int = 0

    @property
    def faults(self) -> list[str]:
        """One line per fault of the run (each fails the verdict), in time order."""
        lines = [f"stall: {s['node']} ({s['topic']}) {stall_span(s)}" for s in self.stalls]
        if self.frames_lost:
            lines.append(f"frames lost: {self.frames_lost} camera frames lost in transport")
        return lines

    @property
    def passed(self) -> bool:
        """The timings within budget and the run without a fault."""
        return self.report.passed and not self.faults


def live_budget(launch: Launch, fps: float, stage_budgets_ns: Mapping[str, int]) -> LiveBudget:
    """Fly one live `run_up` landing, record its topics, and judge the stage timings.

    Args:
        launch: The launch (``launch.scenario`` set).
        fps: The processed frame rate the budget is for.
        stage_budgets_ns: ``{stage: budget}`` (``--stage-budget``).

    Returns:
        The budget, with the run's stalls and frames lost.

    Raises:
        UpError: A node failed.
        UsageError: The run published no usable stage timings.
    """
    with tempfile.TemporaryDirectory(prefix="hil-budget-") as tmp:
        log = Path(tmp) / "live.mcap"
        _, extras = run_up(launch, record=log)
        report, skipped = budget_from_log(log, fps, stage_budgets_ns)
        return LiveBudget(
            report,
            skipped,
            detector_of_log(log),
            list(extras.get("stalls") or ()),
            int(extras.get("frames_lost", 0)),
        )
