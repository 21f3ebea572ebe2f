"""``hil up --external``: the user's node joins the run, and only it may fly it.

The example runner (examples/external_runner.py: zenoh, OpenCV and numpy, no hil)
runs as a real process beside a real ``hil up``; a second runner started by hand
(``hil node jetson-runner``) commands too and fails the run, named.
"""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from hil.errors import UsageError
from hil.up.external import external_names
from hil.up.launch import parse_launch

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "external_runner.py"
#: fixture-hop (a 4.8 s live landing, as tests/adapters/test_nodes.py flies in hil up):
#: for the runs whose point is who joins and commands, not a 25 s linear flight in
#: real time.
HOP = Path(__file__).resolve().parents[2] / "fixtures" / "scenarios" / "fixture-hop.toml"


def _hil() -> str:
    found = shutil.which("hil", path=str(Path(sys.executable).parent))
    if found is None:
        pytest.skip("no hil script beside this Python")
    return found


def test_the_example_imports_only_zenoh_opencv_numpy_and_the_standard_library() -> None:
    tree = ast.parse(EXAMPLE.read_text(encoding="utf-8"))
    roots = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            roots.add((node.module or "").split(".")[0])
    third_party = roots - set(sys.stdlib_module_names)
    assert third_party == {"cv2", "numpy", "zenoh"}, third_party
    assert len(EXAMPLE.read_text(encoding="utf-8").splitlines()) <= 300


def test_external_names_take_either_name_a_comma_list_and_refuse_the_rest() -> None:
    assert external_names(["jetson-runner"]) == ("jetson_runner",)
    assert external_names(["jetson_runner,virtual-camera"]) == ("virtual_camera", "jetson_runner")
    with pytest.raises(UsageError, match=r"--external: expected one of .*found 'pilot'"):
        external_names(["pilot"])
    with pytest.raises(UsageError, match="every node is external"):
        external_names(["jetson-runner,virtual-camera,dji-bridge"])


def test_a_launch_file_marks_a_node_external_and_checks_the_value() -> None:
    launch = parse_launch("[run]\njoin_timeout_s = 12.0\n[nodes.jetson_runner]\nexternal = true\n")
    assert launch.externals == ("jetson_runner",)
    assert launch.join_timeout_s == 12.0
    from hil.up.errors import LaunchError

    with pytest.raises(LaunchError, match="external"):
        parse_launch("[nodes.jetson_runner]\nexternal = 1\n")
    with pytest.raises(LaunchError, match="join_timeout_s"):
        parse_launch("[run]\njoin_timeout_s = 0.0\n")


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--external", "jetson-runner", "--lockstep"], "cannot follow the lockstep clock"),
        (["--external", "pilot"], "--external: expected one of"),
        (["--external", "jetson-runner", "--join-timeout", "0"], "--join-timeout"),
    ],
)
def test_bad_external_options_are_one_line_and_exit_2(extra: list[str], says: str) -> None:
    proc = subprocess.run(
        [_hil(), "up", "--scenario", "linear", *extra], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert says in lines[0], lines


def test_an_external_node_that_never_joins_fails_within_the_join_timeout(tmp_path: Path) -> None:
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            *(_hil(), "up", "--scenario", "linear", "--external", "jetson-runner"),
            *("--join-timeout", "2", "--join-file", str(tmp_path / "join.json"), "--quiet"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    assert "external node jetson_runner did not join within 2 s" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert time.monotonic() - t0 < 60


def _run(tmp_path: Path, second_runner: bool) -> tuple[int, dict[str, Any], str]:
    """``hil up --external jetson-runner`` with the example (and maybe hil's runner) beside."""
    join = tmp_path / "join.json"
    # linear with a second runner: its 25 s leave that hand-started runner time to command.
    scenario = "linear" if second_runner else str(HOP)
    up = subprocess.Popen(
        [
            *(_hil(), "up", "--scenario", scenario, "--external", "jetson-runner", "--json"),
            *("--quiet", "--join-file", str(join)),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    started: list[subprocess.Popen[bytes]] = []
    try:
        example = subprocess.Popen(
            [sys.executable, str(EXAMPLE), str(join)], stderr=subprocess.PIPE
        )
        started.append(example)
        if second_runner:
            deadline = time.monotonic() + 60
            while not join.exists() and time.monotonic() < deadline:
                time.sleep(0.1)
            doc = json.loads(join.read_text(encoding="utf-8"))
            connect = [
                a for ep in doc["nodes"]["jetson_runner"]["connect"] for a in ("--connect", ep)
            ]
            started.append(
                subprocess.Popen(
                    [_hil(), "node", "jetson-runner", "--scenario", "linear", *connect],
                    stderr=subprocess.DEVNULL,
                )
            )
        out, err = up.communicate(timeout=240)
        example.wait(30)
    finally:
        for proc in [up, *started]:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(30)
    assert "Traceback" not in err, err
    return up.returncode, json.loads(out), err


def test_the_example_runner_lands_inside_through_hil_up_external(tmp_path: Path) -> None:
    code, result, err = _run(tmp_path, second_runner=False)
    assert code == 0, (result.get("reasons"), err)
    assert result["verdict"] == "PASS"
    assert result["inside_target"] is True
    assert result["commanded_by"] == "jetson_runner (external)"
    assert result["external"]["jetson_runner"]["commands_accepted"] > 0
    assert result["external"]["jetson_runner"]["sessions"]
    assert result["foreign_publishers"] == []


def test_a_second_runner_commanding_beside_the_external_one_fails_the_run_named(
    tmp_path: Path,
) -> None:
    code, result, err = _run(tmp_path, second_runner=True)
    assert code == 1, err
    assert result["verdict"] == "FAIL"
    foreign = result["foreign_publishers"]
    assert foreign
    assert all(entry["commands"] > 0 for entry in foreign)
    # hil's runner started by hand: random GIDs, a second session named jetson_runner.
    assert "sessions announcing jetson_runner" in foreign[0]["description"]
    assert any(r.startswith("another publisher commanded: ") for r in result["reasons"])
    assert result["commands_rejected"]["publisher"] == sum(e["commands"] for e in foreign)
