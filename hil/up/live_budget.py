"""The budget verdict of a live run: ``hil budget --live``.

`live_budget` flies one `hil.up.run.run_up` landing with the nodes live over Zenoh,
records its topics to a temporary MCAP file and judges the stage timings the runner
and the bridge published there (`hil.budget.budget_from_log`): capture to command
applied, across the processes, rather than one process's own work.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from pathlib import Path

from hil.budget import budget_from_log, detector_of_log
from hil.core.budget import BudgetReport
from hil.up.launch import Launch
from hil.up.run import run_up

__all__ = ["live_budget"]


def live_budget(
    launch: Launch, fps: float, stage_budgets_ns: Mapping[str, int]
) -> tuple[BudgetReport, int, dict[str, str]]:
    """Fly one live `run_up` landing, record its topics, and judge the stage timings.

    Args:
        launch: The launch (``launch.scenario`` set).
        fps: The processed frame rate the budget is for.
        stage_budgets_ns: ``{stage: budget}`` (``--stage-budget``).

    Returns:
        The report, the malformed timing messages skipped (as `budget_from_log`'s),
        and the detector the runner flew (`detector_of_log`).

    Raises:
        UpError: A node failed.
        UsageError: The run published no usable stage timings.
    """
    with tempfile.TemporaryDirectory(prefix="hil-budget-") as tmp:
        log = Path(tmp) / "live.mcap"
        run_up(launch, record=log)
        report, skipped = budget_from_log(log, fps, stage_budgets_ns)
        return report, skipped, detector_of_log(log)
