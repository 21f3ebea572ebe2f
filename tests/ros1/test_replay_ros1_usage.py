"""``hil replay --ros1``'s bad input: one line, exit 2, before any ROS process starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from hil.cli import main

ROOT = Path(__file__).resolve().parents[2]
MCAP = ROOT / "fixtures" / "logs" / "landing.mcap"


@pytest.mark.parametrize(
    ("args", "says"),
    [
        ([str(MCAP), "--ros1", "--topic-map", "dji-osdk"], "--ros1 plays a ROS 1 bag"),
        (["run.bag", "--ros1"], "--ros1 needs --topic-map"),
        (["run.bag", "--ros1", "--topic-map", "dji-osdk", "--policy", "ppo"], "--policy is"),
        (["run.bag", "--ros1", "--topic-map", "dji-osdk", "--out", "x.mcap"], "--out is"),
        (["run.bag", "--ros1", "--topic-map", "dji-osdk", "--start", "2"], "--start is"),
        (["run.bag", "--ros1", "--join-timeout", "0"], "--join-timeout"),
        (["missing.bag", "--ros1", "--topic-map", "dji-osdk"], "missing.bag: no such file"),
    ],
)
def test_bad_ros1_replay_input_is_one_line_and_exit_2(
    args: list[str], says: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["replay", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert says in err
    assert len(err.splitlines()) == 1
    assert "Traceback" not in err
