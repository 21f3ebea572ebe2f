"""Shared fixtures of the report tests: one real smoke-suite run, synthetic records."""

import contextlib
import dataclasses
import io
import json
import math
from pathlib import Path

import pytest

from hil.cli import main
from hil.policy.registry import policy_names, register_policy
from hil.results import FORMAT, FORMAT_VERSION, LandingResult, RunError, Tolerances

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "fixtures" / "suites" / "smoke.toml"


@dataclasses.dataclass
class CliRun:
    code: int
    out: str
    err: str
    json_path: Path
    junit_path: Path
    html_path: Path


def drop_scenario(name, *, east=0.0, north=0.0, jitter_m=0.05):
    """A 4-second drop: the aircraft starts 0.7 m over (east, north) of a static helipad.

    Below the final-stage height at once, it lands about 2 s later: inside the target
    over the centre, outside it 0.45 m beside it (the target's half side is 0.3 m).
    """
    return f"""name = "{name}"
[uav]
start_m = [{east}, {north}, 0.7]
start_jitter_m = {jitter_m}
yaw_jitter_deg = 0.0
gimbal_pitch_deg = -90.0
[platform]
motion = "static"
[run]
timeout_s = 4.0
"""


def call_cli(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture
def cli():
    """Run ``hil`` in process: returns (exit code, stdout, stderr)."""
    return call_cli


@pytest.fixture(scope="session")
def smoke_suite_path():
    return SMOKE


@pytest.fixture(scope="session")
def smoke_cli_run(tmp_path_factory):
    """``hil suite smoke.toml --jobs 2`` with every output, run once (4 real landings)."""
    out = tmp_path_factory.mktemp("smoke")
    paths = {"json": out / "r.json", "junit": out / "r.xml", "report": out / "r.html"}
    code, stdout, stderr = call_cli(
        "suite",
        SMOKE,
        "--jobs",
        "2",
        *[x for key, path in paths.items() for x in (f"--{key}", path)],
    )
    return CliRun(code, stdout, stderr, paths["json"], paths["junit"], paths["report"])


@pytest.fixture(scope="session")
def smoke_one_job_json(tmp_path_factory):
    """``hil suite smoke.toml --jobs 1 --json``, run once: the serial reference records.

    Shared by the tests that compare another way of running the suite (two workers,
    a Ray cluster) against one job, so the four serial landings are flown only once.
    """
    path = tmp_path_factory.mktemp("smoke-one-job") / "r.json"
    code, out, err = call_cli("suite", SMOKE, "--jobs", "1", "--quiet", "--json", path)
    assert code == 0, out + err
    return path


def make_landing(scenario="static", seed=1, *, inside=True, deviation=0.05, time_s=20.0, **kw):
    landed = kw.pop("landed", True)
    values = {
        "scenario": scenario,
        "seed": seed,
        "policy": "baseline",
        "geometry": "linear",
        "landed": landed,
        "inside_target": inside and landed,
        "on_platform": landed and deviation < 0.5,
        "deviation_m": deviation if landed else math.nan,
        "dx_m": deviation if landed else math.nan,
        "dy_m": 0.0 if landed else math.nan,
        "time_s": time_s,
        "frames_processed": round(8 * time_s),
        "target_lost_frames": 0,
        "bbox_rejected": 0,
        "final_phase": "LANDED" if landed else "DESCEND",
        "digest": f"{scenario}-{seed}-digest",
        "wall_s": 1.0,
    }
    values.update(kw)
    return LandingResult(**values)


@pytest.fixture
def landing():
    """Build a synthetic `LandingResult` (keyword overrides)."""
    return make_landing


@pytest.fixture
def results_file(tmp_path):
    """Write synthetic records as a hil-suite results file; returns its path."""
    count = 0

    def write(records, tolerances=None, **doc_overrides):
        nonlocal count
        count += 1
        doc = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "suite": {"name": "synthetic", "tolerances": (tolerances or Tolerances()).to_json()},
            "totals": {},
            "results": [r.to_json() for r in records],
        }
        doc.update(doc_overrides)
        path = tmp_path / f"results{count}.json"
        path.write_text(json.dumps(doc))
        return path

    return write


@pytest.fixture
def run_error():
    def make(scenario="static", seed=1, error="RuntimeError: boom"):
        return RunError(scenario, seed, "baseline", error, "Traceback ...\nRuntimeError: boom")

    return make


class CrashingPolicy:
    """A policy whose network falls over on its first observation: a run that raises."""

    name = "crashing"

    def act(self, observation):
        raise RuntimeError("the network fell over")


@pytest.fixture(scope="session")
def crashing_policy():
    """The name of `CrashingPolicy` in the policy registry (registered once)."""
    if CrashingPolicy.name not in policy_names():
        register_policy(CrashingPolicy.name, CrashingPolicy)
    return CrashingPolicy.name
