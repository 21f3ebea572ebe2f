"""Plugins that cross processes: an installed distribution's detector and policy.

fixtures/plugins/hil-example-plugin is installed with pip (``--target`` a throwaway
folder, put on ``PYTHONPATH`` for every process the test starts, rather than into the
venv: the venv is shared by whatever else runs at the time, whose detector and policy
lists an installed entry point would change; ``importlib.metadata`` finds the entry
points on ``sys.path`` all the same, and nothing is left to uninstall) and flown by
entry-point name and by ``pkg.mod:factory`` through ``hil land``, ``hil up
--lockstep`` (three node processes) and ``hil suite --jobs 2`` (worker processes):
the digests agree, and differ from the built-in hsv/baseline run, so the plugins
really ran. fixtures/plugins/hil-broken-plugin, installed beside it, gives every
error a plugin can cause. The loader alone is tested last, with a module on
``PYTHONPATH`` and nothing installed.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from importlib.util import find_spec
from pathlib import Path

import pytest

from hil.detect import detector_name, detector_names, load_detector
from hil.land import run_landing
from hil.plugins import PluginError, is_import_spec, load_import_spec
from hil.policy.registry import load_policy, policy_names, split_spec
from hil.policy.wrappers import DisabledBranches
from hil.sim.scenario import load_scenario

from .json_contract import check_documented

ROOT = Path(__file__).resolve().parents[1]
PLUGINS = ROOT / "fixtures" / "plugins"
HOP = str(ROOT / "fixtures" / "scenarios" / "fixture-hop.toml")
DETECTOR_PATH = "hil_example_plugin.detector:make_detector"
POLICY_PATH = "hil_example_plugin.policy:make_policy"
#: pip, offline: the fixture needs only setuptools, which the venv has.
PIP_INSTALL = (sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation",
               "--no-index", "--quiet", "--disable-pip-version-check")  # fmt: skip
#: (detector, policy) by entry-point name and by import path.
SPECS = {
    "entry point": ("example-hsv", "example-gentle"),
    "import path": (DETECTOR_PATH, POLICY_PATH),
}


def _install(work: Path, name: str) -> Path:
    """pip-install the fixture distribution ``name`` into a folder of its own."""
    src = work / name
    # A copy: the build writes build/ and *.egg-info beside the sources.
    shutil.copytree(PLUGINS / name, src)
    target = work / f"{name}-site"
    proc = subprocess.run(
        [*PIP_INSTALL, "--target", str(target), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if proc.returncode != 0 and "No module named pip" in proc.stderr:
        pytest.skip("this venv has no pip to install the fixture distribution with")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return target


@pytest.fixture(scope="module")
def sites(tmp_path_factory):
    """The example plugin's and the broken plugin's install folders."""
    if find_spec("wheel") is None and find_spec("setuptools.command.bdist_wheel") is None:
        pytest.skip("setuptools here builds no wheel without the wheel package (setuptools<70.1)")
    work = tmp_path_factory.mktemp("plugins")
    return _install(work, "hil-example-plugin"), _install(work, "hil-broken-plugin")


def _env(*folders: Path) -> dict[str, str]:
    path = [str(f) for f in folders] + [p for p in [os.environ.get("PYTHONPATH")] if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(path)}


@pytest.fixture(scope="module")
def env(sites):
    """The environment of every process: the example plugin installed."""
    return _env(sites[0])


@pytest.fixture(scope="module")
def broken_env(sites):
    """Both plugins installed."""
    return _env(*sites)


def hil(env, cwd, *args):
    return subprocess.run(
        [sys.executable, "-m", "hil.cli", *map(str, args)],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


def hil_json(env, cwd, *args):
    proc = hil(env, cwd, *args, "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    check_documented(doc)
    return doc


@pytest.fixture(scope="module")
def builtin_digest():
    """The digest of the same scenario with the built-in hsv detector and baseline."""
    return run_landing(load_scenario(HOP), None, load_policy("baseline")).digest


@pytest.fixture(scope="module")
def plugin_digest(env, tmp_path_factory):
    """``hil land`` with both plugins, named by entry point."""
    detector, policy = SPECS["entry point"]
    land = hil_json(env, tmp_path_factory.mktemp("land"), "land", "--scenario", HOP,
                    "--detector", detector, "--policy", policy)  # fmt: skip
    assert land["inside_target"]  # the plugin's detector finds the red pad
    return land["digest"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(SPECS))
def test_the_plugins_fly_the_same_in_land_up_and_suite_workers_and_replay(
    env, tmp_path, kind, plugin_digest, builtin_digest
):
    detector, policy = SPECS[kind]
    land = hil_json(env, tmp_path, "land", "--scenario", HOP, "--detector", detector,
                    "--policy", policy, "--record", "land.mcap")  # fmt: skip
    assert (land["detector"], land["policy"]) == (detector, policy)  # reported by spec
    assert land["inside_target"]
    # hil up: the runner child gets --detector SPEC, and its policy from the launch file.
    launch = tmp_path / "launch.toml"
    launch.write_text(f'[nodes.jetson_runner]\npolicy = "{policy}"\n', encoding="utf-8")
    up = hil_json(env, tmp_path, "up", launch, "--lockstep", "--scenario", HOP,
                  "--detector", detector, "--record", "up.mcap", "--quiet")  # fmt: skip
    assert (up["mode"], up["detector"], up["policy"]) == ("lockstep", detector, policy)
    # hil suite: two jobs in two worker processes.
    suite = tmp_path / "s.toml"
    suite.write_text(
        f'scenarios = ["{HOP}"]\nseeds = [7, 8]\ndetector = "{detector}"\npolicy = "{policy}"\n',
        encoding="utf-8",
    )
    proc = hil(env, tmp_path, "suite", suite, "--jobs", "2", "--json", "suite.json", "--quiet")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    report = json.loads((tmp_path / "suite.json").read_text(encoding="utf-8"))
    check_documented(report)
    assert report["jobs"] == 2
    by_seed = {r["seed"]: r for r in report["results"]}
    assert by_seed[7]["detector"] == detector
    assert land["digest"] == up["digest"] == by_seed[7]["digest"] == plugin_digest
    assert plugin_digest != builtin_digest
    # hil replay loads the plugin the log names: in-process metadata, else the runner's.
    replayed = hil_json(env, tmp_path, "replay", "land.mcap", "--policy", policy)
    assert replayed["detector"] == detector
    assert (replayed["digest"], replayed["divergent_frames"]) == (land["digest"], 0)
    # (A hil up log records no camera profile or speed, so its replay diverges even
    # with the built-ins: only that it loads the runner's plugin is checked.)
    replayed = hil_json(env, tmp_path, "replay", "up.mcap", "--policy", policy)
    assert replayed["detector"] == detector


@pytest.mark.slow
def test_each_plugin_alone_changes_the_run(env, tmp_path, builtin_digest):
    digests = set()
    for detector, policy in ((DETECTOR_PATH, "baseline"), ("hsv", "example-gentle")):
        land = hil_json(env, tmp_path, "land", "--scenario", HOP, "--detector", detector,
                        "--policy", policy)  # fmt: skip
        assert land["inside_target"]
        digests.add(land["digest"])
    assert len(digests) == 2
    assert builtin_digest not in digests


def test_hil_plugins_lists_what_is_installed(env, tmp_path):
    doc = hil_json(env, tmp_path, "plugins")
    assert doc["groups"] == {"detectors": "hil.detectors", "policies": "hil.policies"}
    plugin = {"builtin": False, "default": False, "distribution": "hil-example-plugin",
              "version": "0.1.0", "note": ""}  # fmt: skip
    assert {**plugin, "name": "example-hsv", "value": DETECTOR_PATH} in doc["detectors"]
    assert {**plugin, "name": "example-gentle", "value": POLICY_PATH} in doc["policies"]
    builtin = {r["name"] for r in doc["detectors"] if r["builtin"]}
    assert builtin == {"hsv", "cnn", "fused"}
    assert [r["name"] for r in doc["policies"] if r["default"]] == ["baseline"]
    text = hil(env, tmp_path, "plugins").stdout
    assert f"example-hsv  {DETECTOR_PATH} (hil-example-plugin 0.1.0)" in text
    # Without the install nothing is listed: the entry points are the distribution's.
    bare = hil_json(_env(), tmp_path, "plugins")
    assert all(r["builtin"] for r in bare["detectors"] + bare["policies"])


def test_hil_plugins_says_which_entry_points_their_name_does_not_load(broken_env, tmp_path):
    doc = hil_json(broken_env, tmp_path, "plugins")
    notes = {(r["name"], r["distribution"]): r["note"] for r in doc["detectors"] + doc["policies"]}
    assert "built-in of that name wins" in notes[("hsv", "hil-broken-plugin")]
    assert "more than one distribution" in notes[("example-gentle", "hil-example-plugin")]
    assert "more than one distribution" in notes[("example-gentle", "hil-broken-plugin")]
    assert notes[("broken", "hil-broken-plugin")] == ""  # listed; it fails when loaded


def _one_error_line(proc) -> str:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["land", "--scenario", HOP, "--detector", "nope_mod:make"],
         "error: bad plugin 'nope_mod:make': no module named 'nope_mod' (install it, or put "
         "it on PYTHONPATH)"),
        (["land", "--scenario", HOP, "--detector", "broken"],
         "error: bad plugin 'broken': the entry point broken = 'hil_broken_plugin.missing:make'"
         " in hil.detectors of hil-broken-plugin 0.0.1 fails to load: no module named "
         "'hil_broken_plugin.missing'"),
        (["land", "--scenario", HOP, "--policy", "raises"],
         "error: bad plugin 'raises': the factory raised RuntimeError: the weights are "
         "missing: run the download first"),
        (["up", "--scenario", HOP, "--detector", "hil_example_plugin.detector:PARAMS"],
         "error: bad plugin 'hil_example_plugin.detector:PARAMS': "
         "hil_example_plugin.detector:PARAMS is a HsvParams, not a callable factory"),
    ],
    ids=["no-module", "entry-point-fails-to-import", "factory-raises", "up-not-callable"],
)  # fmt: skip
def test_a_bad_plugin_is_one_line_and_exit_2(broken_env, tmp_path, args, message):
    line = _one_error_line(hil(broken_env, tmp_path, *args))
    assert line.startswith(message), line


def test_a_suite_file_names_its_bad_plugin_key(broken_env, tmp_path):
    suite = tmp_path / "s.toml"
    suite.write_text(f'scenarios = ["{HOP}"]\npolicy = "example-gentle"\n', encoding="utf-8")
    line = _one_error_line(hil(broken_env, tmp_path, "suite", "s.toml"))
    assert line.startswith(
        "error: suite s.toml: policy: expected a policy that loads, found bad plugin "
        "'example-gentle': declared more than once (entry point example-gentle = "
    ), line
    assert line.endswith(": uninstall one"), line
    suite.write_text(f'scenarios = ["{HOP}"]\ndetector = "nope_mod:make"\n', encoding="utf-8")
    line = _one_error_line(hil(broken_env, tmp_path, "suite", "s.toml"))
    assert line.startswith(
        "error: suite s.toml: detector: expected a detector that loads, found bad plugin "
        "'nope_mod:make': no module named 'nope_mod'"
    ), line


@pytest.mark.parametrize("key", ["policy", "detector"])
def test_a_launch_files_bad_plugin_is_named_before_any_node_starts(broken_env, tmp_path, key):
    # Checked by the launcher itself: not a runner's early exit after the nodes started.
    launch = tmp_path / "l.toml"
    launch.write_text(f'[nodes.jetson_runner]\n{key} = "nope_mod:make"\n', encoding="utf-8")
    line = _one_error_line(hil(broken_env, tmp_path, "up", "--scenario", HOP, "l.toml"))
    assert line.startswith(
        f"error: launch file l.toml: [nodes.jetson_runner] {key}: expected a {key} that "
        "loads, found bad plugin 'nope_mod:make': no module named 'nope_mod'"
    ), line


# --- in this process: the resolution rules ------------------------------------------


@pytest.fixture
def on_path(sites, monkeypatch):
    """Both plugins importable here; their modules forgotten afterwards."""
    for site in sites:
        monkeypatch.syspath_prepend(str(site))
    yield
    for name in [m for m in sys.modules if m.startswith(("hil_example_plugin", "hil_broken"))]:
        del sys.modules[name]


def test_names_list_the_entry_points_and_loaded_plugins_report_their_spec(on_path):
    assert "example-hsv" in detector_names()
    assert "example-hsv" not in detector_names(installed=False)
    assert {"example-gentle", "raises", "nothing"} <= set(policy_names())
    for spec in ("example-hsv", DETECTOR_PATH):
        det = load_detector(spec, "cuda")  # the factory gets the device; HSV ignores it
        assert detector_name(det) == spec
        assert det.params.downscale == 1  # the plugin's own attributes show through
    assert detector_name(load_detector("hsv")) == "hsv"  # a built-in name beats an entry point
    policy = load_policy(f"{POLICY_PATH}:no-yaw")
    assert isinstance(policy, DisabledBranches)
    assert (policy.name, policy.branches) == (f"{POLICY_PATH}:no-yaw", ("yaw",))
    assert load_policy(POLICY_PATH).name == POLICY_PATH


@pytest.mark.parametrize(
    ("spec", "split"),
    [
        ("baseline", ("baseline", "")),
        ("baseline:no-side", ("baseline", "no-side")),
        ("baseline:make", ("baseline", "make")),  # a built-in name: a bad modifier
        ("pkg.mod:factory", ("pkg.mod:factory", "")),
        ("pkg.mod:factory:no-yaw,no-side", ("pkg.mod:factory", "no-yaw,no-side")),
        ("ppo.npz:no-yaw", ("ppo.npz", "no-yaw")),
        (":no-yaw", (":no-yaw", "")),
    ],
)
def test_where_a_policy_specs_modifiers_start(spec, split):
    assert split_spec(spec) == split


@pytest.mark.parametrize(
    ("load", "spec", "problem"),
    [
        (load_detector, "hil_example_plugin.detector:nope",
         "'hil_example_plugin.detector' has no attribute 'nope'"),
        (load_detector, "hil_example_plugin.policy:GentleBaseline.nope",
         "'hil_example_plugin.policy.GentleBaseline' has no attribute 'nope'"),
        (load_detector, "builtins:str", "the factory returned a str, not a detector"),
        (load_policy, "nothing", "the factory returned a NoneType, not a policy (no act())"),
        (load_policy, f"{DETECTOR_PATH}:no-yaw",
         "the factory raised TypeError: make_detector() missing 1 required positional"),
    ],
)  # fmt: skip
def test_each_way_a_plugin_fails_is_named(on_path, load, spec, problem):
    name = spec.removesuffix(":no-yaw")
    with pytest.raises(PluginError) as info:
        load(spec)
    assert info.value.spec == name
    assert str(info.value).startswith(f"bad plugin {name!r}: {problem}"), str(info.value)


# --- the loader alone: a module on PYTHONPATH, nothing installed ------------------------

#: A plugin module of one file: its factories wrap the built-ins unchanged.
MODULE = """
from hil.detect.hsv import HsvDetector
from hil.policy.baseline import BaselinePolicy

PARAMS = 3


def make_detector(device):
    return HsvDetector()


def make_policy():
    return BaselinePolicy()


def make_either(*args):
    return BaselinePolicy()


class Factories:
    @staticmethod
    def detector(device):
        return HsvDetector()


def make_raising():
    raise ValueError("no weights:\\nnone at all")
"""


@pytest.fixture
def module_dir(tmp_path, monkeypatch):
    """``myplug`` (the factories), ``needsdep`` (imports what is absent) and
    ``failing`` (raises on import) in a folder on ``sys.path``; forgotten afterwards."""
    folder = tmp_path / "src"
    folder.mkdir()
    (folder / "myplug.py").write_text(MODULE, encoding="utf-8")
    (folder / "needsdep.py").write_text("import hil_no_such_dependency\n", encoding="utf-8")
    (folder / "failing").mkdir()
    (folder / "failing" / "__init__.py").write_text(
        "raise RuntimeError('no config')\n", encoding="utf-8"
    )
    monkeypatch.syspath_prepend(str(folder))
    yield folder
    for name in ("myplug", "needsdep", "failing"):
        sys.modules.pop(name, None)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("pkg.mod:factory", True),
        ("mod:Class.create", True),
        ("hsv", False),
        ("baseline:no-yaw", False),
        ("pkg.mod:factory:no-yaw", False),
        ("./a:b.onnx", False),
        ("models/a:b.npz", False),
        (":factory", False),
        ("pkg.mod:", False),
        ("my-pkg:make", False),
    ],
)
def test_what_reads_as_an_import_path(text, expected):
    assert is_import_spec(text) is expected


def test_an_import_path_loads_from_pythonpath_and_flies_as_the_builtins(module_dir):
    assert load_import_spec("myplug:make_detector").__name__ == "make_detector"
    assert callable(load_import_spec("myplug:Factories.detector"))
    detector = load_detector("myplug:Factories.detector")
    assert detector_name(detector) == "myplug:Factories.detector"
    policy = load_policy("myplug:make_policy")
    assert policy.name == "myplug:make_policy"
    # The factories wrap the built-ins unchanged (hsv, not the default): the run is
    # the built-ins' run.
    scenario = load_scenario(HOP)
    builtin = run_landing(scenario, None, load_policy("baseline"), detector=load_detector("hsv"))
    plugin = run_landing(scenario, None, policy, detector=detector)
    assert plugin.landed
    assert plugin.digest == builtin.digest


@pytest.mark.parametrize(
    ("load", "spec", "problem"),
    [
        (load_detector, "hil_no_such_plugin.sub:make",
         "no module named 'hil_no_such_plugin' (install it, or put it on PYTHONPATH)"),
        (load_detector, "needsdep:make",
         "importing 'needsdep' failed: ModuleNotFoundError: No module named "
         "'hil_no_such_dependency'"),
        (load_policy, "failing:make", "importing 'failing' failed: RuntimeError: no config"),
        (load_detector, "myplug:nope", "'myplug' has no attribute 'nope'"),
        (load_detector, "myplug:Factories.nope", "'myplug.Factories' has no attribute 'nope'"),
        (load_detector, "myplug:PARAMS", "myplug:PARAMS is a int, not a callable factory"),
        (load_policy, "myplug:make_raising",
         "the factory raised ValueError: no weights: none at all"),
        (load_detector, "myplug:make_either",
         "the factory returned a BaselinePolicy, not a detector (no detect())"),
        (load_policy, "myplug:make_detector",
         "the factory raised TypeError: make_detector() missing 1 required positional"),
        (load_policy, "myplug:Factories",
         "the factory returned a Factories, not a policy (no act())"),
    ],
)  # fmt: skip
def test_each_way_an_import_path_fails_is_one_line(module_dir, load, spec, problem):
    with pytest.raises(PluginError) as info:
        load(spec)
    error = info.value
    assert (error.spec, "\n" in str(error)) == (spec, False)
    assert str(error).startswith(f"bad plugin {spec!r}: {problem}"), str(error)
    # It crosses a process boundary whole (a suite worker's failure comes back in it).
    assert str(pickle.loads(pickle.dumps(error))) == str(error)


def test_a_bad_import_path_stops_the_command_in_one_line(module_dir, tmp_path):
    env = _env(module_dir)
    line = _one_error_line(hil(env, tmp_path, "land", "--scenario", HOP,
                               "--detector", "myplug:make_either"))  # fmt: skip
    assert line == (
        "error: bad plugin 'myplug:make_either': the factory returned a BaselinePolicy, "
        "not a detector (no detect())"
    )
    suite = tmp_path / "s.toml"
    suite.write_text(f'scenarios = ["{HOP}"]\npolicy = "myplug:nope"\n', encoding="utf-8")
    line = _one_error_line(hil(env, tmp_path, "suite", suite, "--jobs", "2"))
    assert line.endswith("found bad plugin 'myplug:nope': 'myplug' has no attribute 'nope'")


@pytest.mark.slow
def test_an_import_path_crosses_into_suite_workers_without_installing(module_dir, tmp_path):
    suite = tmp_path / "s.toml"
    suite.write_text(
        f'scenarios = ["{HOP}"]\nseeds = [0, 1]\n'
        'detector = "myplug:make_detector"\npolicy = "myplug:make_policy"\n',
        encoding="utf-8",
    )
    proc = hil(_env(module_dir), tmp_path, "suite", suite, "--jobs", "2", "--json", "r.json",
               "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    results = json.loads((tmp_path / "r.json").read_text(encoding="utf-8"))["results"]
    scenario = load_scenario(HOP)
    for r in results:
        assert (r["detector"], r["policy"]) == ("myplug:make_detector", "myplug:make_policy")
        hsv = load_detector("hsv")  # what the plugin's detector wraps
        expected = run_landing(scenario, r["seed"], load_policy("baseline"), detector=hsv)
        assert r["digest"] == expected.digest
