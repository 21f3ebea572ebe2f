"""Suites on a real two-node Ray cluster on this machine: the same records as ``--jobs 1``.

``ray start --head`` on free ports, a second ``ray start --address`` with its own
temp dir; both are stopped at the end by their process groups (never ``ray stop``,
which stops every Ray on the machine). Skipped without Ray (``pip install -c
constraints.txt -e '.[dev,ray]'``); slow: starting the nodes and their workers takes
most of the time.
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import REPO, SMOKE, call_cli

ray = pytest.importorskip("ray")

pytestmark = pytest.mark.slow

RAY = Path(sys.executable).with_name("ray")
#: The example plugin's sources: on every node's PYTHONPATH, so its import path loads
#: in the Ray workers as it does in the driver (nothing is registered in a worker).
PLUGIN_SRC = REPO / "fixtures" / "plugins" / "hil-example-plugin"
PLUGIN_SPECS = {
    "detector": "hil_example_plugin.detector:make_detector",
    "policy": "hil_example_plugin.policy:make_policy",
}


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """The nodes this test started, each a process group of its own."""

    def __init__(self, tmp):
        self.tmp = tmp
        self.port = free_port()
        self.groups = []

    @property
    def address(self):
        return f"127.0.0.1:{self.port}"

    def start(self, name, *args, env=None):
        command = [
            str(RAY),
            "start",
            *args,
            "--node-ip-address=127.0.0.1",
            "--num-cpus=1",
            "--object-store-memory=80000000",
            f"--dashboard-agent-listen-port={free_port()}",
            f"--temp-dir={self.tmp / name}",
            "--disable-usage-stats",
        ]
        full_env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", **(env or {})}
        proc = subprocess.Popen(
            command,
            env=full_env,
            start_new_session=True,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.groups.append(proc.pid)  # its daemons stay in its process group
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode == 0, out
        return proc.pid

    def stop(self, group):
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(group, sig)
            except ProcessLookupError:
                return
            time.sleep(2)

    def stop_all(self):
        for group in reversed(self.groups):
            self.stop(group)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    # A short temp dir: Ray's socket paths must fit in 107 bytes.
    tmp = Path("/tmp") / f"hil-ray-{os.getpid()}"
    tmp.mkdir(exist_ok=True)
    nodes = Cluster(tmp)
    try:
        env = {"PYTHONPATH": os.pathsep.join([str(PLUGIN_SRC), os.environ.get("PYTHONPATH", "")])}
        nodes.start(
            "head",
            "--head",
            f"--port={nodes.port}",
            "--include-dashboard=false",
            env=env,
        )
        nodes.start("worker", f"--address={nodes.address}", env=env)
        yield nodes
    finally:
        nodes.stop_all()
        shutil.rmtree(tmp, ignore_errors=True)


def records(path):
    doc = json.loads(Path(path).read_text())
    return {
        (r["scenario"], r["seed"]): {k: v for k, v in r.items() if k != "wall_s"}
        for r in doc["results"]
    }


def test_a_suite_on_two_ray_nodes_gives_the_records_and_digests_of_jobs_1(
    cluster, tmp_path, smoke_one_job_json
):
    ray.init(address=cluster.address, logging_level="ERROR", log_to_driver=False)
    try:
        assert sum(n["Alive"] for n in ray.nodes()) == 2
    finally:
        ray.shutdown()
    code, out, err = call_cli(
        "suite", SMOKE, "--ray", cluster.address, "--quiet", "--json", tmp_path / "b.json"
    )
    assert code == 0, out + err
    one, two = records(smoke_one_job_json), records(tmp_path / "b.json")
    assert list(one) == list(two)  # the suite's order
    assert one == two
    assert json.loads((tmp_path / "b.json").read_text())["jobs"] == 2  # the cluster's CPUs


def test_a_plugin_named_by_import_path_flies_on_ray_as_in_worker_processes(
    cluster, tmp_path, monkeypatch
):
    # The spec string crosses to each Ray task and the task imports the plugin itself.
    monkeypatch.syspath_prepend(str(PLUGIN_SRC))
    suite = tmp_path / "plugin.toml"
    suite.write_text(
        'name = "plugin"\nscenarios = ["static", "linear"]\nseeds = [1]\n'
        + "".join(f'{key} = "{spec}"\n' for key, spec in PLUGIN_SPECS.items()),
        encoding="utf-8",
    )
    runs = {}
    for how in (("--jobs", "2"), ("--ray", cluster.address)):
        out_json = tmp_path / f"{how[0][2:]}.json"
        code, out, err = call_cli("suite", suite, *how, "--quiet", "--json", out_json)
        assert code in (0, 1), out + err
        runs[how[0]] = records(out_json)
    assert runs["--jobs"] == runs["--ray"]
    assert {r["policy"] for r in runs["--ray"].values()} == {PLUGIN_SPECS["policy"]}
    assert {r["detector"] for r in runs["--ray"].values()} == {PLUGIN_SPECS["detector"]}


def test_a_node_with_another_hil_is_refused_in_one_line(cluster, tmp_path, monkeypatch):
    # Ray puts the driver's working directory first on its workers' sys.path: run
    # from elsewhere than the checkout, so that the third node imports its own hil.
    monkeypatch.chdir(tmp_path)
    other = tmp_path / "other"
    shutil.copytree(REPO / "hil", other / "hil", ignore=shutil.ignore_patterns("__pycache__"))
    init = other / "hil" / "__init__.py"
    init.write_text(init.read_text().replace('__version__ = "', '__version__ = "0.0.0+other-'))
    group = cluster.start("other", f"--address={cluster.address}", env={"PYTHONPATH": str(other)})
    try:
        code, out, err = call_cli("suite", SMOKE, "--ray", cluster.address, "--quiet")
    finally:
        cluster.stop(group)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "runs hil 0.0.0+other-" in err
    assert "install the same commit on every node" in err


def test_an_unreachable_cluster_is_one_line_exit_2(cli):
    code, out, err = cli("suite", SMOKE, "--ray", f"127.0.0.1:{free_port()}", "--quiet")
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "no Ray cluster can be reached there" in err
