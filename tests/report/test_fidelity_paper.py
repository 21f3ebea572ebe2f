"""tools/fidelity_paper.py: the paper's network with the laptop's and the Jetson's latency.

The network itself (``AutoLanding.onnx``) is not redistributable: the flights need
``HIL_PAPER_ONNX`` naming a local copy and skip without it.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hil.report.runner import run_job
from hil.results import LandingResult

from ..tool_module import load_tool

fidelity = load_tool("fidelity_paper")

ONNX = os.environ.get("HIL_PAPER_ONNX", "")
needs_onnx = pytest.mark.skipif(
    not ONNX or not Path(ONNX).is_file(),
    reason="HIL_PAPER_ONNX does not name a local copy of the paper's AutoLanding.onnx "
    "(not redistributable: fetch it from the paper's Unity project)",
)


def test_the_setups_are_the_documented_totals() -> None:
    assert fidelity.mean_total_ms(fidelity.SETUPS["laptop"]) == pytest.approx(550.0)
    assert fidelity.mean_total_ms(fidelity.SETUPS["onboard"]) == pytest.approx(115.0)
    assert fidelity.SETUPS["none"].is_default
    # on board drops the camera-to-laptop link: every stage is shorter
    for lap, jet in zip(
        fidelity.SETUPS["laptop"].latencies, fidelity.SETUPS["onboard"].latencies, strict=True
    ):
        assert jet.mean_ms < lap.mean_ms


def test_forty_runs_in_eight_groups_of_five() -> None:
    suite = fidelity.setup_suite("baseline", "laptop", 5)
    jobs = suite.jobs()
    assert len(jobs) == 40
    assert len({j.scenario.name for j in jobs}) == 8
    assert all(j.scenario.pipeline == fidelity.SETUPS["laptop"] for j in jobs)


def test_a_missing_network_is_one_line_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert fidelity.main(["no/such.onnx"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "no/such.onnx" in err


@needs_onnx
def test_the_paper_network_flies_each_setup_repeatably() -> None:
    for setup in ("laptop", "onboard"):
        job = fidelity.setup_suite(ONNX, setup, 1).jobs()[0]  # linear, seed 1
        first, _ = run_job(job)
        again, _ = run_job(job)
        assert isinstance(first, LandingResult), first  # flown, not a crash
        assert isinstance(again, LandingResult)
        assert first.digest == again.digest  # the latencies are drawn from the seed
        assert first.frames_processed == again.frames_processed
