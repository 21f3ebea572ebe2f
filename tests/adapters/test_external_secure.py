"""``hil up --secure --external``: a third party's certificate from ``hil certs --issue``.

Real mutual-TLS Zenoh sessions on loopback: the example runner
(examples/external_runner.py) joins with a runner certificate issued by the run's CA
and lands; with a camera certificate from the same CA it joins but access control
drops its commands, and the run fails at once naming the denied peer (exit 1); the same,
measured, with a bridge's and a recorder's certificate posing as the runner.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from .test_external import EXAMPLE, HOP, _hil


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("secure") / "certs"
    for argv in (
        [],
        ["--issue", "team-a", "--role", "runner"],
        ["--issue", "cam", "--role", "camera"],
        ["--issue", "brg", "--role", "bridge"],
        ["--issue", "rec", "--role", "recorder"],
    ):
        proc = subprocess.run([_hil(), "certs", str(folder), *argv], capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
    return folder


def _run(
    tmp_path: Path, certs: Path, name: str, record: Path | None = None, launch: str = ""
) -> tuple[int, Any, str]:
    join = tmp_path / "join.json"
    (tmp_path / "launch.toml").write_text(launch, encoding="utf-8")
    # fixture-hop: a 4.8 s live landing; what is tested is the TLS links and the roles.
    up = subprocess.Popen(
        [
            *(_hil(), "up", "--secure", str(certs), "--scenario", str(HOP)),
            *("--external", "jetson-runner", "--json", "--quiet", "--join-file", str(join)),
            *(("--record", str(record)) if record else ()),
            str(tmp_path / "launch.toml"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    example = subprocess.Popen(
        [
            *(sys.executable, str(EXAMPLE), str(join)),
            *("--cert", str(certs / f"{name}.pem"), "--key", str(certs / f"{name}.key")),
        ],
        stderr=subprocess.PIPE,
    )
    try:
        out, err = up.communicate(timeout=240)
    finally:
        for proc in (up, example):  # a denied runner hears no end of the run: stopped here
            if proc.poll() is None:
                proc.terminate()
                proc.wait(30)
    assert "Traceback" not in err, err
    return up.returncode, json.loads(out), err


def test_the_example_with_an_issued_runner_certificate_lands(tmp_path: Path, certs: Path) -> None:
    code, result, err = _run(tmp_path, certs, "team-a")
    assert code == 0, (result.get("reasons"), err)
    assert result["verdict"] == "PASS"
    assert result["links"]["tls"] is True
    assert result["commanded_by"] == "jetson_runner (external)"
    runner = result["external"]["jetson_runner"]
    assert runner["commands_accepted"] > 0
    assert list(runner["certificates"].values()) == ["runner"]
    assert result["denied_peers"] == []


@pytest.mark.parametrize(
    ("name", "role"), [("cam", "camera"), ("brg", "bridge"), ("rec", "recorder")]
)
def test_the_example_with_another_roles_certificate_fails_naming_the_denied_peer(
    tmp_path: Path, certs: Path, name: str, role: str
) -> None:
    code, result, err = _run(tmp_path, certs, name)
    assert code == 1, err
    assert result["verdict"] == "FAIL"
    (denied,) = result["denied_peers"]
    session = result["external"]["jetson_runner"]["sessions"][0]
    assert denied | {"description": ""} == {
        "node": "jetson_runner",
        "session": session,
        "role": role,
        "expected_role": "runner",
        "description": "",
    }
    assert f"session {session} joined as jetson_runner with a {role} certificate" in err
    assert any(r.startswith("denied peer ") and session in r for r in result["reasons"])
    assert result["commands_accepted"] == 0
    assert [f["kind"] for f in result["faults"]] == ["denied_peer"]


def test_a_certificate_from_another_ca_never_joins_and_the_timeout_says_why(
    tmp_path: Path, certs: Path
) -> None:
    other = tmp_path / "other"
    made = subprocess.run([_hil(), "certs", str(other)], capture_output=True, text=True)
    assert made.returncode == 0, made.stderr
    join = tmp_path / "join.json"
    up = subprocess.Popen(
        [
            *(_hil(), "up", "--secure", str(certs), "--scenario", "linear", "--quiet"),
            *("--external", "jetson-runner", "--join-timeout", "5", "--join-file", str(join)),
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    example = subprocess.Popen(
        [
            *(sys.executable, str(EXAMPLE), str(join), "--ca", str(certs / "ca.pem")),
            *("--cert", str(other / "runner.pem"), "--key", str(other / "runner.key")),
        ],
        stderr=subprocess.DEVNULL,
    )
    try:
        _, err = up.communicate(timeout=120)
    finally:
        for proc in (up, example):
            if proc.poll() is None:
                proc.terminate()
                proc.wait(30)
    assert up.returncode != 0
    assert "external node jetson_runner did not join within 5 s" in err
    assert "its certificate must be from the run's CA and valid now" in err


def test_hil_budget_on_a_recording_of_the_examples_run_gives_end_to_end_and_a_verdict(
    tmp_path: Path, certs: Path
) -> None:
    # JPEG frames: `linear`'s raw ones (2.7 MB, 30 a second) outrun the launcher's
    # recorder over TLS on a loaded machine. They once stalled the camera through its
    # back-pressure (RELIABLE, BLOCK); the live camera now drops what the recorder's link
    # cannot take (docs/wire.md §6), but a recording that keeps its frames is this test's.
    jpeg = "[nodes.virtual_camera]\njpeg_quality = 80\n"
    code, result, err = _run(tmp_path, certs, "team-a", tmp_path / "run.mcap", jpeg)
    assert code == 0, (result.get("reasons"), err)
    assert result["commands_accepted"] > 0
    budget = subprocess.run(
        [_hil(), "budget", str(tmp_path / "run.mcap")], capture_output=True, text=True, timeout=120
    )
    assert budget.returncode in (0, 1), budget.stderr
    assert "p50" in budget.stdout, budget.stdout
    assert "p99" in budget.stdout, budget.stdout
    # The example stamps each command as its frame (docs/wire.md §2): every one matched.
    assert "; 0 commands without their frame" in budget.stdout, budget.stdout
    assert ("PASS" in budget.stdout) != ("FAIL" in budget.stdout), budget.stdout
