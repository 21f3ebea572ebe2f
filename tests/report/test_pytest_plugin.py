"""The pytest plugin: each (scenario, seed) of a suite is a test item with a readable id."""

from importlib.metadata import entry_points

import pytest

from .conftest import drop_scenario

pytest_plugins = ["pytester"]


def plugin_args():
    """``-p hil.pytest_plugin`` unless the ``pytest11`` entry point already loads it."""
    if any(ep.value == "hil.pytest_plugin" for ep in entry_points(group="pytest11")):
        return []
    # The module is imported already (by this test), so pytest cannot rewrite it.
    return ["-p", "hil.pytest_plugin", "-W", "ignore::pytest.PytestAssertRewriteWarning"]


@pytest.fixture
def suite_path(pytester):
    return pytester.makefile(".toml", release='scenarios = ["static", "linear"]\nseeds = [1, 3]\n')


def test_every_scenario_and_seed_is_collected_with_a_readable_id(pytester, suite_path):
    result = pytester.runpytest(
        *plugin_args(), "--hil-suite", str(suite_path), "--collect-only", "-q"
    )
    assert result.ret == 0
    result.stdout.fnmatch_lines(
        [
            "release.toml::static-seed1",
            "release.toml::static-seed3",
            "release.toml::linear-seed1",
            "release.toml::linear-seed3",
        ]
    )


def test_seeds_can_be_overridden(pytester, suite_path):
    result = pytester.runpytest(
        *plugin_args(), "--hil-suite", str(suite_path), "--hil-seeds", "1", "--collect-only", "-q"
    )
    result.stdout.fnmatch_lines(["release.toml::static-seed1", "release.toml::linear-seed1"])
    result.stdout.no_fnmatch_line("*seed3*")


def test_a_landing_inside_the_target_passes(pytester):
    pytester.makefile(".toml", drop=drop_scenario("drop", jitter_m=0.0))
    suite = pytester.makefile(".toml", hits='scenarios = ["drop.toml"]\nseeds = [1]\n')
    result = pytester.runpytest(*plugin_args(), "--hil-suite", str(suite), "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1)


def test_a_landing_outside_the_target_and_one_that_never_lands_fail_with_one_line_each(
    pytester,
):
    near_miss = drop_scenario("near-miss", north=0.45, jitter_m=0.0)
    pytester.makefile(".toml", **{"near-miss": near_miss, "short": "[run]\ntimeout_s = 1.0\n"})
    suite = pytester.makefile(
        ".toml", misses='scenarios = ["near-miss.toml", "short.toml"]\nseeds = [1]\n'
    )
    result = pytester.runpytest(*plugin_args(), "--hil-suite", str(suite), "-p", "no:cacheprovider")
    result.assert_outcomes(failed=2)
    result.stdout.fnmatch_lines(
        [
            "near-miss-seed1: landed 45.0 cm from the centre, outside the target",
            "short-seed1: did not land within 1.0 s, outside the target",
        ],
        consecutive=False,
    )
    assert "Traceback" not in result.stdout.str()


def test_a_run_that_raises_fails_naming_the_exception(pytester, crashing_policy):
    suite = pytester.makefile(
        ".toml", crash=f'scenarios = ["static"]\nseeds = [1]\npolicy = "{crashing_policy}"\n'
    )
    result = pytester.runpytest(*plugin_args(), "--hil-suite", str(suite), "-p", "no:cacheprovider")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines(
        ["static-seed1: the run raised RuntimeError: the network fell over", "Traceback*"]
    )


def test_a_bad_suite_is_a_collection_error_of_one_line(pytester):
    bad = pytester.makefile(".toml", bad='scenarios = ["moon"]\n')
    result = pytester.runpytest(*plugin_args(), "--hil-suite", str(bad))
    assert result.ret != 0
    result.stdout.fnmatch_lines(["error: suite *bad.toml: scenarios?0?: expected a built-in*"])
