"""Shared helper of the bus tests: run the hil command as a process."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_hil(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    """Run ``hil ARGS`` as its own process from the repository root."""
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        cwd=REPO,
    )
