"""The ``[pipeline]`` knobs in the closed loop: a recording shows each command acting
at least its latency after its frame's capture; a run is one digest; the knobs'
draws come from their own stream; where they are not modelled they are refused."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader

from hil import topics
from hil.bus.clock import is_decision_frame
from hil.cli import main
from hil.core.latency import FrameTiming, next_decision
from hil.core.schedule import decision_period_ns
from hil.land import run_landing
from hil.msgs.cdr import decode, stamp_ns
from hil.sim.pipeline_params import LatencyDist, PipelineParams
from hil.sim.pipeline_timing import STREAM_PIPELINE, LoopSchedule, PipelineTimings
from hil.sim.scenario import load_scenario, parse_scenario, scenario_toml

LINEAR = """
[platform]
motion = "linear"
speed_mps = 0.3
[run]
seed = 1
timeout_s = 12.0
"""
PROCESS_300 = LINEAR + "[pipeline]\nprocess_latency_ms = 300\n"


def _commands(path: Path) -> list[tuple[int, int]]:
    """(header stamp, log time) of every recorded flight command, in stream time."""
    with path.open("rb") as f:
        reader = make_reader(f)
        start = int(dict(next(iter(reader.iter_metadata())).metadata)["start_time_ns"])
        return [
            (stamp_ns(decode(bytes(m.data), s.name).header), m.log_time - start)
            for s, c, m in reader.iter_messages(topics=[topics.FLIGHT_CONTROL])
        ]


def test_every_command_acts_300_ms_after_its_capture_and_two_runs_are_one_digest(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "lat.toml"
    scenario.write_text(PROCESS_300)
    digests = []
    for i in range(2):
        log = tmp_path / f"run{i}.mcap"
        code = main(["land", "--scenario", str(scenario), "--record", str(log), "--json"])
        assert code in (0, 1)
        digests.append(json.loads(capsys.readouterr().out)["digest"])
        commands = _commands(log)
        assert len(commands) > 10
        assert all(act - capture >= 300_000_000 for capture, act in commands)
        assert [act for _, act in commands] == sorted(act for _, act in commands)
    assert digests[0] == digests[1]
    plain = run_landing(parse_scenario(LINEAR))
    assert plain.digest != digests[0]  # the latency is felt


def test_the_knobs_at_their_defaults_change_no_digest() -> None:
    explicit = LINEAR + "[pipeline]\nprocess_latency_ms = 0\nprocessed_fps = 8\n"
    plain = run_landing(parse_scenario(LINEAR)).digest
    assert run_landing(parse_scenario(explicit)).digest == plain


def test_random_knobs_draw_from_their_own_stream_per_frame() -> None:
    params = PipelineParams(
        camera_latency_ms=LatencyDist("normal", 80.0, 30.0),
        process_latency_ms=LatencyDist("lognormal", 50.0, 20.0),
        command_latency_ms=LatencyDist("empirical", samples_ms=(10.0, 20.0, 30.0)),
        frame_drop_rate=0.2,
    )
    a, b = PipelineTimings(params, 7), PipelineTimings(params, 7)
    # Frame n's draws depend on (seed, n) alone, not on the order they are asked.
    assert [a(n) for n in range(50)] == [b(n) for n in reversed(range(50))][::-1]
    assert [a(n) for n in range(50)] != [PipelineTimings(params, 8)(n) for n in range(50)]
    drawn = [a(n) for n in range(2000)]
    assert 0.15 < sum(t.dropped for t in drawn) / len(drawn) < 0.25
    assert all(t.camera_ns >= 0 for t in drawn)  # clamped
    assert {t.command_ns for t in drawn} == {10_000_000, 20_000_000, 30_000_000}
    process = sorted(t.process_ns for t in drawn)
    assert 45e6 < sum(process) / len(process) < 55e6


def test_a_distribution_scenario_flies_and_round_trips() -> None:
    text = LINEAR + (
        "[pipeline]\n"
        'camera_latency_ms = {dist = "normal", mean = 120, sd = 20}\n'
        'process_latency_ms = {dist = "lognormal", mean = 50, sd = 10}\n'
        "command_latency_ms = 40\nprocessed_fps = 6\nframe_drop_rate = 0.1\n"
    )
    scenario = parse_scenario(text)
    assert parse_scenario(scenario_toml(scenario)) == scenario
    one, two = run_landing(scenario), run_landing(scenario)
    assert one.digest == two.digest
    # Other streams are untouched: the start jitter (stream 3) puts both at one place.
    plain = parse_scenario(LINEAR)
    assert run_landing(plain, on_step=None).frames_processed > one.frames_processed  # 8 > 6 FPS


@pytest.mark.parametrize(
    ("table", "words"),
    [
        ("process_latency_ms = -1", "process_latency_ms: expected a number in [0, 10000] ms"),
        ('camera_latency_ms = {dist = "gamma", mean = 1, sd = 1}', "[pipeline] camera_latency_ms"),
        ('command_latency_ms = {dist = "empirical", samples = []}', "[1, 10000] samples"),
        ("processed_fps = 31", "[pipeline] processed_fps: expected an integer in [1, 30] FPS"),
        ("frame_drop_rate = 1.0", "[pipeline] frame_drop_rate: expected a number in [0, 1)"),
        ("jitter = 3", "[pipeline] jitter"),
    ],
)
def test_a_bad_knob_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], table: str, words: str
) -> None:
    scenario = tmp_path / "bad.toml"
    scenario.write_text(LINEAR + "[pipeline]\n" + table + "\n")
    assert main(["land", "--scenario", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert words in err
    assert len(err.strip().splitlines()) == 1, err


def test_live_hil_up_refuses_the_knobs_in_one_line_and_training_flies_them(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = tmp_path / "lat.toml"
    scenario.write_text(PROCESS_300)
    assert main(["up", "--scenario", str(scenario), "--quiet"]) == 2  # live: real latencies
    err = capsys.readouterr().err
    assert "[pipeline]: expected no [pipeline] knobs in live hil up" in err
    assert "found process_latency_ms" in err
    assert len(err.strip().splitlines()) == 1
    from hil.learn.env import EnvConfig, LandingEnv, episode_pipeline

    config = EnvConfig(scenarios=(str(scenario),))
    LandingEnv(config).reset(seed=0)  # the env flies them (tests/learn/test_env.py)
    assert not episode_pipeline(config, load_scenario(str(scenario)), seed=0).is_default
    assert load_scenario("linear").pipeline.is_default


def _numpy_timing(params: PipelineParams, seed: int, n: int) -> FrameTiming:
    """Frame ``n``'s draws as the docs state them: numpy's generator of stream (4, n)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAM_PIPELINE, n)))
    rate = params.frame_drop_rate
    dropped = rate > 0.0 and float(rng.random()) < rate
    values = []
    for d in params.latencies:
        if d.kind == "normal":
            v = float(rng.normal(d.mean_ms, d.sd_ms))
        elif d.kind == "lognormal":
            s2 = math.log1p((d.sd_ms / d.mean_ms) ** 2)
            v = float(rng.lognormal(math.log(d.mean_ms) - s2 / 2, math.sqrt(s2)))
        elif d.kind == "empirical":
            v = d.samples_ms[int(rng.integers(len(d.samples_ms)))]
        else:
            v = d.mean_ms
        values.append(round(max(v, 0.0) * 1e6))
    return FrameTiming(dropped, *values)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.one_of(st.integers(0, 2**32 - 1), st.integers(0, 2**130)),
    frames=st.lists(st.integers(0, 20_000), min_size=1, max_size=6),
    rate=st.sampled_from([0.0, 0.05, 0.5]),
)
def test_the_block_draws_are_numpys_own_generator_per_frame(
    seed: int, frames: list[int], rate: float
) -> None:
    # PipelineTimings seeds a block of frames at once (hil/sim/pipeline_timing.py):
    # the draws must be those of numpy's SeedSequence(seed, spawn_key=(4, n)).
    params = PipelineParams(
        camera_latency_ms=LatencyDist("normal", 120.0, 60.0),
        process_latency_ms=LatencyDist("lognormal", 50.0, 10.0),
        command_latency_ms=LatencyDist("empirical", samples_ms=(0.0, 12.5, 40.0)),
        frame_drop_rate=rate,
    )
    timings = PipelineTimings(params, seed)
    for n in frames:
        assert timings(n) == _numpy_timing(params, seed, n), n


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    process_ms=st.sampled_from([0.0, 50.0, 300.0]),
    camera_sd=st.sampled_from([0.0, 40.0]),
    rate=st.sampled_from([0.0, 0.2]),
    fps=st.sampled_from([4, 8, 15]),
)
def test_the_loop_schedule_is_the_timing_rule_in_order(
    seed: int, process_ms: float, camera_sd: float, rate: float, fps: int
) -> None:
    # The schedule every loop shares: next_decision from the previous decision; the
    # frames it renders are exactly the decisions' frames; without knobs the 8 FPS ticks.
    camera = LatencyDist("normal", 80.0, camera_sd) if camera_sd else LatencyDist()
    params = PipelineParams(
        camera_latency_ms=camera,
        process_latency_ms=LatencyDist(mean_ms=process_ms),
        processed_fps=fps,
        frame_drop_rate=rate,
    )
    horizon = 4_000_000_000
    schedule = LoopSchedule(params, seed, horizon)
    decisions = []
    while (d := schedule.decision(len(decisions))) is not None:
        decisions.append(d)
    timings = PipelineTimings(params, seed)
    prev = None
    for d in decisions:
        assert d == next_decision(prev, timings, 30, decision_period_ns(fps), horizon)
        assert d.act_ns >= d.capture_ns + round(process_ms * 1e6)
        prev = d
    assert next_decision(prev, timings, 30, decision_period_ns(fps), horizon) is None
    seqs = {d.seq for d in decisions}
    assert {n for n in range(125) if schedule.is_decision_frame(n)} == {s for s in seqs if s < 125}
    plain = LoopSchedule(PipelineParams(), seed, horizon)
    assert all(plain.is_decision_frame(n) == is_decision_frame(n) for n in range(110))
