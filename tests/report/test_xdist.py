"""The xdist path of the pytest plugin: ``pytest -n 2 --hil-suite`` gives the serial run.

Real xdist workers (processes) collect the same items from the same file and fly
each landing; their JUnit file holds the same items, outcomes and per-run digests as
a serial run's. A tiny suite of its own (two drops of 2 s, two seeds: one scenario
lands inside the target, one beside it) keeps the test short; smoke.toml takes
about four times as long and tests nothing more.
"""

import xml.etree.ElementTree as ET

import pytest

from .conftest import drop_scenario
from .test_pytest_plugin import plugin_args

pytest.importorskip("xdist")

pytest_plugins = ["pytester"]


def junit_runs(path):
    """Each test case of a JUnit file: name -> (outcome, digest)."""
    runs = {}
    for case in ET.parse(path).getroot().iter("testcase"):
        props = {p.get("name"): p.get("value") for p in case.iter("property")}
        outcome = "failed" if case.find("failure") is not None else "passed"
        if case.find("error") is not None or case.find("skipped") is not None:
            outcome = "other"
        runs[case.get("name")] = (outcome, props.get("digest"))
    return runs


def test_two_xdist_workers_give_the_serial_runs_items_outcomes_and_digests(pytester):
    pytester.makefile(
        ".toml",
        centre=drop_scenario("centre"),
        beside=drop_scenario("beside", north=0.45),
    )
    suite = pytester.makefile(
        ".toml", tiny='scenarios = ["centre.toml", "beside.toml"]\nseeds = [1, 2]\n'
    )
    common = [*plugin_args(), "-p", "no:cacheprovider", "--hil-suite", str(suite)]

    serial = pytester.runpytest(*common, "--junitxml", "serial.xml")
    parallel = pytester.runpytest_subprocess(*common, "-n", "2", "--junitxml", "xdist.xml")

    serial.assert_outcomes(passed=2, failed=2)
    parallel.assert_outcomes(passed=2, failed=2)
    parallel.stdout.fnmatch_lines(["*2 workers*"])  # it did run on xdist workers
    expected = {"centre-seed1", "centre-seed2", "beside-seed1", "beside-seed2"}
    one, two = junit_runs(pytester.path / "serial.xml"), junit_runs(pytester.path / "xdist.xml")
    assert set(one) == expected
    assert one == two
    assert {outcome for outcome, _ in one.values()} == {"passed", "failed"}
    assert all(len(digest) == 64 for _, digest in one.values())
    assert one["centre-seed1"][1] != one["centre-seed2"][1]  # the seeds are different runs
