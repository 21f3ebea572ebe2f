"""``hil up --external virtual-camera`` and ``--external dji-bridge``: the user's camera or bridge.

The external node is a real OS process started by the test from the join file alone
(``hil node NAME`` with the join file's GID key and endpoints), as a user's camera
driver or DJI bridge would be: the run lands and names it; a camera that never joins
fails at the join timeout (exit 2); one that publishes under other GIDs than the join
file's is ignored by hil's runner, and the run fails saying so (exit 1). With the
bridge external its touchdown report is the run's account: the gate's counts come
with it, and the bridge's own ``--report`` is a valid ``hil-bridge-report``.
"""

from __future__ import annotations

import json
import secrets
import subprocess
import time
from pathlib import Path
from typing import Any

from hil.results.bridge_report import read_bridge_report

# fixture-hop: the external node's part is the join and what it publishes or receives.
from .test_external import HOP, _hil


def _wait_for(path: Path, up: subprocess.Popen[str]) -> dict[str, Any]:
    deadline = time.monotonic() + 60
    while not path.exists():
        assert up.poll() is None, up.communicate()[1]
        assert time.monotonic() < deadline, "no join file"
        time.sleep(0.1)
    return dict(json.loads(path.read_text(encoding="utf-8")))


def _node_command(doc: dict[str, Any], name: str, gid_key: str | None) -> list[str]:
    """``hil node`` for ``name`` with the settings of the join file ``doc`` (what a user reads)."""
    node = doc["nodes"][name]
    cmd = [_hil(), "node", name.replace("_", "-"), "--scenario", doc["scenario"]]
    cmd += ["--seed", str(doc["seed"]), "--gid-key", gid_key or node["gid_key"]]
    cmd += [a for ep in node["listen"] for a in ("--listen", ep)]
    cmd += [a for ep in node["connect"] for a in ("--connect", ep)]
    return cmd


def _run(
    tmp_path: Path, name: str, *extra: str, gid_key: str | None = None, start: bool = True
) -> tuple[int, dict[str, Any], str]:
    """``hil up --external NAME --json``, and the node started by hand from the join file."""
    join = tmp_path / "join.json"
    up = subprocess.Popen(
        [
            *(_hil(), "up", "--scenario", str(HOP), "--external", name.replace("_", "-")),
            *("--json", "--quiet", "--join-file", str(join), *extra),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    node = None
    try:
        if start:
            cmd = _node_command(_wait_for(join, up), name, gid_key)
            report = ["--report", str(tmp_path / f"{name}.json")]
            with (tmp_path / f"{name}.stderr").open("wb") as log:
                node = subprocess.Popen([*cmd, *report], stderr=log)
        out, err = up.communicate(timeout=240)
    finally:  # the hand-started node outlives hil up (as a user's would): stopped here
        for proc in (up, node):
            if proc is not None and proc.poll() is None:
                proc.terminate()  # SIGTERM: a clean stop, which writes its report
                proc.wait(30)
    assert "Traceback" not in err, err
    return up.returncode, json.loads(out) if out.strip() else {}, err


def test_an_external_camera_started_from_the_join_file_lands_and_is_named(tmp_path: Path) -> None:
    code, result, err = _run(tmp_path, "virtual_camera")
    assert code == 0, (result.get("reasons"), err)
    assert result["verdict"] == "PASS"
    assert result["inside_target"] is True
    camera = result["external"]["virtual_camera"]
    assert camera["sessions"]
    # hil's runner took the frames it flew on from the external camera's GIDs only.
    assert camera["frames_taken"] > 0
    assert camera["frames_ignored"] == 0
    assert result["frames_processed"] > 0
    assert result["commanded_by"] == "jetson_runner"
    # The camera's own account: it published under the join file's GIDs.
    doc = json.loads((tmp_path / "join.json").read_text(encoding="utf-8"))
    gids = doc["nodes"]["virtual_camera"]["publisher_gids"]
    published = json.loads((tmp_path / "virtual_camera.json").read_text(encoding="utf-8"))
    assert {p["gid"] for p in published["published"]} <= set(gids.values())


def test_an_external_camera_that_never_joins_fails_at_the_join_timeout_exit_2(
    tmp_path: Path,
) -> None:
    t0 = time.monotonic()
    code, result, err = _run(tmp_path, "virtual_camera", "--join-timeout", "2", start=False)
    assert code == 2, err
    assert result == {}
    lines = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1, err
    assert "external node virtual_camera did not join within 2 s" in lines[0]
    assert str(tmp_path / "join.json") in lines[0]
    assert time.monotonic() - t0 < 60


def test_an_external_camera_under_other_gids_is_ignored_and_the_run_fails_saying_so(
    tmp_path: Path,
) -> None:
    # It joins (its liveliness token) but publishes under a key of its own: hil's runner
    # takes none of its frames, the aircraft never descends, the wall-clock limit ends it.
    other = secrets.token_bytes(16).hex()
    code, result, err = _run(tmp_path, "virtual_camera", "--timeout", "20", gid_key=other)
    assert code == 1, err
    assert result["verdict"] == "FAIL"
    camera = result["external"]["virtual_camera"]
    assert camera["frames_taken"] == 0
    assert camera["frames_ignored"] > 0
    assert result["frames_ignored"] == camera["frames_ignored"]
    (reason,) = [r for r in result["reasons"] if "virtual_camera (external)" in r]
    ignored = camera["frames_ignored"]
    assert reason.startswith(f"no frame taken from virtual_camera (external): {ignored} ")


def test_an_external_bridge_lands_and_its_touchdown_report_is_the_runs_account(
    tmp_path: Path,
) -> None:
    code, result, err = _run(tmp_path, "dji_bridge")
    assert code == 0, (result.get("reasons"), err)
    assert result["verdict"] == "PASS"
    assert result["inside_target"] is True
    assert result["external"]["dji_bridge"]["sessions"]
    # The touchdown report carries the gate's counts: who flew it, and nobody else.
    assert result["commanded_by"] == "jetson_runner"
    assert result["commands_accepted"] > 0
    assert result["foreign_publishers"] == []
    # The hand-started bridge's own report: a valid hil-bridge-report that agrees.
    report = read_bridge_report(tmp_path / "dji_bridge.json")
    assert report["landed"] is True
    assert report["deviation_m"] == result["deviation_m"]
    assert report["commands_accepted"] >= result["commands_accepted"]
    verdict = subprocess.run(
        [_hil(), "verdict", str(tmp_path / "dji_bridge.json")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert verdict.returncode == 0, verdict.stdout + verdict.stderr
    assert "PASS" in verdict.stdout
