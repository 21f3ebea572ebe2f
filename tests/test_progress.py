"""Progress on stderr: drawn on a real terminal (a pseudo-terminal here), silent on a
pipe or with --quiet, and never on stdout or in the digest."""

import json
import os
import pty
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from hil.cli import main
from hil.learn.config import PpoConfig, TrainConfig
from hil.learn.train import trained_steps
from hil.progress import progress

SHORT = "[uav]\nstart_m = [-0.6, 0.3, 2.2]\ngimbal_pitch_deg = -80.0\n[run]\ntimeout_s = 0.5\n"


class Terminal:
    """A pseudo-terminal: ``file`` is its tty end, ``text()`` what was drawn on it."""

    def __init__(self):
        master, slave = pty.openpty()
        self._master = master
        self.file = os.fdopen(slave, "w", encoding="utf-8", buffering=1)
        self._chunks: list[bytes] = []
        # Drain as it is written, or a full pty buffer would block the writer.
        self._reader = threading.Thread(target=self._drain, daemon=True)
        self._reader.start()

    def _drain(self):
        while True:
            try:
                data = os.read(self._master, 65536)
            except OSError:  # the tty end closed
                return
            if not data:
                return
            self._chunks.append(data)

    def text(self) -> str:
        self.file.close()
        self._reader.join(timeout=5)
        os.close(self._master)
        return b"".join(self._chunks).decode("utf-8", "replace")


@pytest.fixture
def terminal():
    return Terminal()


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return str(path)


def test_a_bar_is_drawn_on_a_terminal_and_nothing_on_a_pipe(terminal, tmp_path):
    with progress("work", total=10, unit="steps", stream=terminal.file) as bar:
        assert bar.enabled
        bar.update(4)
    assert "work" in terminal.text()
    with (
        (tmp_path / "pipe.txt").open("w") as not_a_tty,
        progress("work", total=10, unit="steps", stream=not_a_tty) as bar,
    ):
        assert not bar.enabled
        bar.update(4)
    assert (tmp_path / "pipe.txt").read_text() == ""


def test_quiet_draws_nothing_even_on_a_terminal(terminal):
    with progress("work", total=10, unit="steps", quiet=True, stream=terminal.file) as bar:
        assert not bar.enabled
        bar.update(4)
    assert terminal.text() == ""


def test_hil_land_draws_simulated_time_and_phase_on_a_terminal_stderr_only(
    terminal, scenario, capsys, monkeypatch
):
    code = main(["land", "--scenario", scenario, "--json", "--quiet"])
    quiet = json.loads(capsys.readouterr().out)
    monkeypatch.setattr(sys, "stderr", terminal.file)
    assert main(["land", "--scenario", scenario, "--json"]) == code
    drawn = terminal.text()
    out, err = capsys.readouterr()
    doc = json.loads(out)  # stdout is the JSON object alone
    assert "landing" in drawn
    assert "0.5/0.5 s" in drawn  # simulated time against the 0.5 s timeout
    assert any(phase in drawn for phase in ("TRACKING", "SEARCH", "DESCENT", "APPROACH"))
    assert doc["digest"] == quiet["digest"]  # the bar reads the loop, never steers it
    assert err == ""


def test_hil_land_piped_prints_nothing_on_stderr(scenario):
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "land", "--scenario", scenario],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert proc.returncode == 1  # a 0.5 s timeout does not land
    assert proc.stderr == ""
    assert proc.stdout.startswith("hil land: ")


def test_hil_replay_counts_frames_on_a_terminal(terminal, capsys, monkeypatch):
    log = Path(__file__).resolve().parents[1] / "fixtures/logs/landing.mcap"
    monkeypatch.setattr(sys, "stderr", terminal.file)
    assert main(["replay", str(log), "--end", "0.5"]) == 0
    drawn = terminal.text()
    assert "replay" in drawn
    assert "frames" in drawn
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize(
    ("total", "n_steps", "n_envs", "expected"),
    [(2048, 256, 16, 4096), (4096, 256, 16, 4096), (6144, 128, 8, 6144), (1, 128, 8, 1024)],
)
def test_the_training_total_is_what_ppo_runs_whole_rollouts(total, n_steps, n_envs, expected):
    config = TrainConfig(total_steps=total, n_envs=n_envs, ppo=PpoConfig(n_steps=n_steps))
    assert trained_steps(config) == expected
