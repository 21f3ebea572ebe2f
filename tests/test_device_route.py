"""tools/device_route.py: a device's own stage timings recorded, judged and flown (issue 32)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
#: fixture-hop (a 4.8 s landing) for both flights: the route's three steps are what is
#: tested, and linear's 25 s in lockstep and in hil land took most of the test's time.
HOP = ROOT / "fixtures" / "scenarios" / "fixture-hop.toml"


def test_the_route_records_the_devices_timings_and_flies_them(tmp_path):
    profile = tmp_path / "profile.mcap"
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "device_route.py"), "--device", "cpu",
         "--seeds", "1", "--keep", str(profile), "--json",
         "--record-scenario", str(HOP), "--fly", str(HOP)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-800:]
    doc = json.loads(done.stdout)
    # Step 1: the policy network and the detector ran where asked, and were recorded.
    assert doc["record"]["device"] == "cpu"
    assert doc["record"]["detector_device"] == "cpu"
    assert doc["record"]["frames_processed"] > 10
    assert profile.stat().st_size > 0
    # Step 2: the recording's own end to end, from its stage timings.
    budget = doc["budget"]
    assert 0 < budget["e2e_p50_ms"] <= budget["e2e_p99_ms"]
    assert budget["stage_p99_ms"]["detect"] > 0
    # Step 3: one landing flown with that latency in the loop.
    assert doc["fly"]["scenario"] == str(HOP)
    (run,) = doc["fly"]["runs"]
    assert run["seed"] == 1
    assert isinstance(run["inside"], bool)


def test_a_count_of_seeds_below_one_is_refused_before_any_run():
    done = subprocess.run(
        [sys.executable, str(ROOT / "tools" / "device_route.py"), "--seeds", "0"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert done.returncode == 2
    assert "--seeds: 0" in done.stderr
