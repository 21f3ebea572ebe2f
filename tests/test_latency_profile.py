"""``--latency-profile LOG``: a recording's stage timings flown as the process latency.

The profile is the log's per-frame end to end (the sum of its StageTiming stages, as
`hil budget` reads it), drawn per camera frame from the run's seed
(docs/budget.md, "A measured profile in the loop").
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hil import topics
from hil.budget import latency_profile
from hil.cli import main
from hil.log.writer import McapWriter
from hil.msgs import encode, header, new

from .test_land_latency import LINEAR, _commands

MS = 1_000_000
TIMING = topics.TOPIC_TYPES[topics.STAGE_TIMING]


def write_profile(path: Path, frames_ms: list[tuple[int, int]]) -> Path:
    """A log of StageTiming messages, frame k timed ``(detect, control)`` ms."""
    with McapWriter(path) as w:
        for k, (detect, control) in enumerate(frames_ms):
            t = (k + 1) * 125 * MS
            msg = new(
                TIMING,
                header=header(t, "camera"),
                frame_seq=k,
                capture_ns=t,
                stage=["detect", "control"],
                start_ns=[t, t + detect * MS],
                duration_ns=[detect * MS, control * MS],
            )
            w.write_message(topics.STAGE_TIMING, TIMING, encode(msg, TIMING), t, t)
    return path


def test_the_profile_is_each_frames_sum_of_stages_in_ms(tmp_path: Path) -> None:
    log = write_profile(tmp_path / "p.mcap", [(40, 2), (250, 50), (90, 10)])
    dist = latency_profile(log)
    assert dist.kind == "empirical"
    assert dist.samples_ms == (42.0, 300.0, 100.0)


def test_hil_land_flies_the_profile_every_command_late_by_one_of_its_samples(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = write_profile(tmp_path / "p.mcap", [(250, 50), (380, 20)] * 4)  # 300 or 400 ms
    scenario = tmp_path / "linear.toml"
    scenario.write_text(LINEAR)
    digests = []
    for seed in (1, 1, 2):
        log = tmp_path / f"run{len(digests)}.mcap"
        argv = ["land", "--scenario", str(scenario), "--seed", str(seed), "--json"]
        code = main([*argv, "--latency-profile", str(profile), "--record", str(log)])
        assert code in (0, 1)
        digests.append(json.loads(capsys.readouterr().out)["digest"])
        delays = {act - capture for capture, act in _commands(log)}
        assert min(delays) >= 300 * MS
        # Both samples are drawn (a command overtaken in the queue may act later).
        assert any(d < 400 * MS for d in delays)
        assert any(d >= 400 * MS for d in delays)
    assert digests[0] == digests[1]  # the run's seed draws the same samples
    assert digests[0] != digests[2]


def test_hil_suite_flies_the_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    profile = write_profile(tmp_path / "p.mcap", [(300, 0)])
    (tmp_path / "linear.toml").write_text(LINEAR)
    suite = tmp_path / "s.toml"
    suite.write_text('scenarios = ["linear.toml"]\nseeds = [1]\n')
    out = tmp_path / "r.json"
    assert main(["suite", str(suite), "--quiet", "--json", str(out)]) in (0, 1)
    plain = json.loads(out.read_text())["results"][0]["digest"]
    argv = ["suite", str(suite), "--quiet", "--json", str(out), "--latency-profile", str(profile)]
    assert main(argv) in (0, 1)
    assert json.loads(out.read_text())["results"][0]["digest"] != plain
    capsys.readouterr()


@pytest.mark.parametrize("verb", ["land", "suite", "envelope"])
def test_a_log_without_timings_or_not_a_log_is_one_line_exit_2_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], verb: str
) -> None:
    empty = tmp_path / "empty.mcap"
    with McapWriter(empty):
        pass
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    target = {
        "land": ["--scenario", "linear"],
        "suite": ["fixtures/suites/smoke.toml"],
        "envelope": ["fixtures/envelopes/speed-gust.toml"],
    }[verb]
    root = Path(__file__).resolve().parents[1]
    if verb != "land":
        target = [str(root / target[0])]
    for bad, words in ((empty, "no usable"), (text, "not a log"), (tmp_path / "nope", "not a log")):
        capsys.readouterr()
        code = main([verb, *target, "--latency-profile", str(bad)])
        out, err = capsys.readouterr()
        assert code == 2
        assert out == ""
        assert err.count("\n") == 1
        assert "--latency-profile" in err
        assert words in err


def test_an_envelope_that_sweeps_the_process_latency_refuses_a_profile(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    profile = write_profile(tmp_path / "p.mcap", [(50, 1)])
    root = Path(__file__).resolve().parents[1]
    envelope = root / "fixtures" / "envelopes" / "latency-fps.toml"
    assert main(["envelope", str(envelope), "--latency-profile", str(profile)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "sweeps" in err
