"""Bounds on every input, issue 34: each case found, as ``hil ...`` in a real process.

Each case was a traceback, a hang or a value accepted silently; each is now one
``error:`` line on stderr, exit 2, within seconds, before any work (no file written,
no session opened). The cases run as subprocesses, as a user meets them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.argtypes import DOMAIN_ID
from hil.bus.config import MAX_DOMAIN_ID
from hil.detect.onnx_detector import MAX_INPUT_PIXELS, MAX_INPUT_SIDE

from .detect.onnx_helpers import constant_detector, write_sidecar
from .input_mutations import CLI_CASES, NINES

ROOT = Path(__file__).resolve().parent.parent


def hil_refuses(argv: list[str], cwd: Path, *fragments: str, timeout: float = 60.0) -> str:
    """Run ``hil argv``; assert exit 2 and one ``error:`` line holding ``fragments``."""
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", *argv],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1, proc.stderr[-2000:]
    assert lines[0].startswith("error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from hil.bus.certs import make_certs

    folder = tmp_path_factory.mktemp("certs")
    make_certs(folder)
    return folder


# --- numeric options: finite and within range ---------------------------------------


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_each_option_case_is_one_line_exit_2(case: str, tmp_path: Path) -> None:
    argv, fragments = CLI_CASES[case]
    hil_refuses(argv, tmp_path, *fragments)
    assert list(tmp_path.iterdir()) == []  # nothing written: refused before any work


def test_a_node_refuses_a_domain_id_past_232(tmp_path: Path) -> None:
    argv = ["node", "virtual-camera", "--domain-id", "233"]
    hil_refuses(argv, tmp_path, "--domain-id", "[0, 232]")


def test_the_domain_bound_is_the_bus_one_and_its_ends_are_taken() -> None:
    from hil.bus.config import ZenohConfig
    from hil.bus.errors import BusConfigError

    assert DOMAIN_ID.hi == MAX_DOMAIN_ID == 232
    assert ZenohConfig(domain_id=232).domain_id == 232
    with pytest.raises(BusConfigError, match=r"domain_id=233, expected an integer in \[0, 232\]"):
        ZenohConfig(domain_id=233)


def test_certs_take_the_ends_and_good_host_names(tmp_path: Path) -> None:
    from hil.cli import main

    folder = tmp_path / "c"
    argv = ["certs", str(folder), "--days", "36500", "--host", "::1", "--host", "pad-1.local."]
    assert main(argv) == 0
    assert (folder / "ca.pem").is_file()


# --- --secure with a tcp/ endpoint: refused, as docs/nodes.md says --------------------


def test_record_secure_with_a_tcp_endpoint_is_refused(certs: Path, tmp_path: Path) -> None:
    argv = ["record", "-o", "r.mcap", "--secure", str(certs), "--connect", "tcp/127.0.0.1:7447"]
    hil_refuses(argv, tmp_path, "--connect='tcp/127.0.0.1:7447'", "tls/ with --secure")
    argv[-2:] = ["--listen", "tcp/127.0.0.1:0"]
    hil_refuses(argv, tmp_path, "--listen='tcp/127.0.0.1:0'")


def test_up_secure_with_a_tcp_endpoint_is_refused_before_any_node(
    certs: Path, tmp_path: Path
) -> None:
    argv = ["up", "--scenario", "static", "--secure", str(certs)]
    tcp = "tcp/127.0.0.1:7447"
    hil_refuses([*argv, "--connect", tcp], tmp_path, f"connect='{tcp}'")
    launch = tmp_path / "l.toml"
    launch.write_text('[nodes.dji_bridge]\nlisten = ["tcp/127.0.0.1:7450"]\n')
    hil_refuses(["up", str(launch), *argv[1:]], tmp_path, "[nodes.dji_bridge] listen")


# --- ONNX detectors and policies: the graph's own input size -------------------------


def _detector(tmp_path: Path, name: str, shape: tuple[int | None, ...], sidecar: str = "") -> Path:
    path = constant_detector(
        tmp_path / f"{name}.onnx", np.zeros((1, 6, 1), np.float32), input_shape=shape
    )
    write_sidecar(path, f"[input]\n{sidecar}[output]\nlayout = 'yolov8'\n")
    return path


@pytest.mark.parametrize(
    ("shape", "sidecar", "found"),
    [
        # ArrayMemoryError: 27.9 GiB.
        ((1, 3, 100_000, 100_000), "", "100000 x 100000, 114441 MiB a frame"),
        # A hang: 4.2 GB RSS, no frame in 120 s.
        ((1, 3, 16384, 16384), "", "16384 x 16384, 3072 MiB a frame"),
        ((1, 3, None, None), "width = 16384\nheight = 16384\n", "16384 x 16384"),
        ((1, 3, 1, 100_000), "", "100000 x 1"),
    ],
)
def test_a_detector_input_past_the_caps_is_one_line_before_any_frame(
    tmp_path: Path, shape: tuple[int | None, ...], sidecar: str, found: str
) -> None:
    path = _detector(tmp_path, "big", shape, sidecar)
    expected = f"at most {MAX_INPUT_SIDE} pixels a side and {MAX_INPUT_PIXELS} pixels"
    for command in (["land", "--scenario", "static"], ["up", "--scenario", "static"]):
        hil_refuses(
            [*command, "--detector", str(path)], tmp_path, f"detector file {path}", expected, found
        )


def test_a_detector_input_at_the_caps_loads(tmp_path: Path) -> None:
    from hil.detect.onnx_detector import load_onnx_detector

    side = int(MAX_INPUT_PIXELS**0.5)
    detector = load_onnx_detector(str(_detector(tmp_path, "edge", (1, 3, side, side))))
    assert detector.input_size == (side, side)


def test_an_onnx_policy_with_a_huge_input_is_one_line(tmp_path: Path) -> None:
    from onnx import TensorProto, helper

    n = helper.make_node
    nodes = [
        n("ReduceSum", ["vector_observation"], ["s"], keepdims=1),
        n("Mul", ["s", "zero"], ["z"]),
        n("Add", ["action_masks", "z"], ["action"]),
    ]
    init = [helper.make_tensor("zero", TensorProto.FLOAT, [], [0.0])]
    graph = helper.make_graph(
        nodes,
        "huge",
        [
            helper.make_tensor_value_info("vector_observation", TensorProto.FLOAT, [1, 10**9]),
            helper.make_tensor_value_info("action_masks", TensorProto.FLOAT, [1, 12]),
        ],
        [helper.make_tensor_value_info("action", TensorProto.FLOAT, [1, 12])],
        init,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    path = tmp_path / "huge.onnx"
    path.write_bytes(model.SerializeToString())
    hil_refuses(
        ["land", "--scenario", "static", "--policy", str(path)],
        tmp_path,
        f"{path}",
        "input vector_observation",
        "k = 1000000000",
    )


# --- suites and envelopes: run counts capped, output paths checked before any run ----

#: 100 x 100 cells x 10 000 seeds: the issue's envelope of 10**8 runs (it started).
HUGE_ENVELOPE = """\
name = "huge"
scenario = "static"
seeds = 10000
[x]
key = "[uav] yaw_deg"
from = 0.0
to = 10.0
steps = 100
[y]
key = "[platform] speed_mps"
from = 0.0
to = 1.0
steps = 100
"""


def test_an_envelope_of_10_8_runs_is_refused_even_with_max_runs(tmp_path: Path) -> None:
    (tmp_path / "e.toml").write_text(HUGE_ENVELOPE)
    words = ("hil envelope: 100000000 runs (10000 cells x 10000 seeds)", "split the plan")
    hil_refuses(["envelope", "e.toml"], tmp_path, *words, "--max-runs 10000")
    hil_refuses(["envelope", "e.toml", "--max-runs", "1000000"], tmp_path, *words)
    hil_refuses(["envelope", "e.toml", "--max-runs", "1000001"], tmp_path, "--max-runs")
    hil_refuses(["envelope", "e.toml", "--seeds", "100000000"], tmp_path, "--seeds", "10000]")


def test_a_suite_over_max_runs_is_refused_naming_the_flag(tmp_path: Path) -> None:
    (tmp_path / "s.toml").write_text('scenarios = ["static", "linear"]\nseeds = 5001\n')
    hil_refuses(
        ["suite", "s.toml"],
        tmp_path,
        "hil suite: 10002 runs (2 scenarios x 5001 seeds)",
        "give --max-runs 10002 to run them",
    )
    (tmp_path / "s.toml").write_text('scenarios = ["static"]\nseeds = 3\n')
    hil_refuses(["suite", "s.toml", "--max-runs", "2"], tmp_path, "3 runs", "--max-runs 2")
    hil_refuses(["suite", "s.toml", "--seeds", "10001"], tmp_path, "--seeds")


def test_the_cli_seed_count_is_the_suite_files() -> None:
    from hil.commands.suite import DEFAULT_MAX_RUNS, MAX_RUNS, SEEDS, check_run_count
    from hil.errors import UsageError
    from hil.report.suite_file import SUITE_BOUNDS

    file_count = SUITE_BOUNDS["seeds (a count)"]
    assert (SEEDS.lo, SEEDS.hi, SEEDS.integer) == (file_count.lo, file_count.hi, True)
    check_run_count("hil suite", DEFAULT_MAX_RUNS, DEFAULT_MAX_RUNS, "at the cap")
    with pytest.raises(UsageError, match="give --max-runs 10001"):
        check_run_count("hil suite", DEFAULT_MAX_RUNS + 1, DEFAULT_MAX_RUNS, "one past")
    assert MAX_RUNS.hi == 1_000_000


@pytest.mark.parametrize(
    ("path", "found"),
    [
        ("nowhere/out.x", "'nowhere/out.x' is in nowhere, which does not exist"),
        (".", "'.' is a directory"),
        ("/sys/out.x", "in /sys, which cannot be written"),
        ("a_file/out.x", "in a_file, which is not a directory"),
    ],
)
@pytest.mark.parametrize(
    "option",
    ["suite --json", "suite --junit", "suite --report", "envelope --json", "envelope --png"],
)
def test_an_output_path_that_cannot_be_written_is_refused_before_the_first_run(
    tmp_path: Path, option: str, path: str, found: str
) -> None:
    # They were checked after every run had finished, with a raw errno message.
    (tmp_path / "a_file").write_text("")
    (tmp_path / "s.toml").write_text('scenarios = ["static"]\nseeds = 1\n')
    (tmp_path / "e.toml").write_text(HUGE_ENVELOPE.replace("10000", "1").replace("100", "2"))
    command, flag = option.split()
    argv = [command, "s.toml" if command == "suite" else "e.toml", flag, path]
    hil_refuses(argv, tmp_path, f"argument {flag}: expected a file that can be written", found)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "e.toml", "s.toml"]


# --- --ray HOST:PORT: a port that accepts and never answers --------------------------


def test_ray_at_a_port_that_accepts_and_never_answers_is_one_line_within_the_timeout(
    tmp_path: Path,
) -> None:
    # The hang: the 5 s reachability check passed, then Ray retried for ever.
    import socket
    import time

    from hil.report.ray_runner import CONNECT_TIMEOUT_S

    (tmp_path / "s.toml").write_text('scenarios = ["static"]\nseeds = 1\n')
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen(8)  # the kernel completes the handshake; nothing reads or writes
        address = f"127.0.0.1:{silent.getsockname()[1]}"
        start = time.monotonic()
        hil_refuses(
            ["suite", "s.toml", "--ray", address, "--quiet"],
            tmp_path,
            f"--ray {address}: something accepts connections there but did not answer",
            f"within {CONNECT_TIMEOUT_S:g} s",
            timeout=CONNECT_TIMEOUT_S + 30,
        )
        assert time.monotonic() - start < CONNECT_TIMEOUT_S + 15


def test_ray_at_a_port_that_answers_something_else_names_what_it_said(tmp_path: Path) -> None:
    import socket
    import threading

    (tmp_path / "s.toml").write_text('scenarios = ["static"]\nseeds = 1\n')
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(8)

        def answer() -> None:
            conn, _ = server.accept()
            with conn:
                conn.recv(64)
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")

        thread = threading.Thread(target=answer, daemon=True)
        thread.start()
        address = f"127.0.0.1:{server.getsockname()[1]}"
        hil_refuses(
            ["suite", "s.toml", "--ray", address, "--quiet"], tmp_path, "answered b'HTTP/1.1 '"
        )
        thread.join(10)


# --- NaN telemetry in a replayed log: noted, and its frames skipped ------------------

LANDING = ROOT / "fixtures" / "logs" / "landing.mcap"


def _with_nan_states(dst: Path, which: range) -> Path:
    """The landing log with the altitude of the ``which``-th UavState messages NaN."""
    from hil import topics
    from hil.log.reader import open_log
    from hil.log.writer import McapWriter
    from hil.msgs.cdr import encode

    index = 0
    with open_log(LANDING) as reader, McapWriter(dst, metadata=reader.metadata["hil"]) as out:
        for msg in reader.messages():
            data = msg.data
            if msg.topic == topics.UAV_STATE:
                if index in which:
                    state = msg.decode()
                    state.altitude_m = float("nan")
                    data = encode(state, msg.typename)
                index += 1
            out.write_message(msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns)
    return dst


@pytest.mark.parametrize(("which", "t"), [(range(56), "t=0.000 s"), (range(20, 30), "t=2.5")])
def test_nan_telemetry_in_a_replayed_log_is_noted_and_its_frames_skipped(
    tmp_path: Path, which: range, t: str
) -> None:
    # It was accepted silently: 56 frames replayed with NaN, no note.
    import json

    log = _with_nan_states(tmp_path / "nan.mcap", which)
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "replay", str(log), "--json"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["frames_with_nan_telemetry"] == len(which)
    assert doc["frames_processed"] == doc["frames"] - len(which)
    assert doc["not_replayed"]["nan_telemetry"] == len(which)
    note = f"{len(which)} frames skipped: NaN telemetry in /uav/state at {t}"
    assert next(n for n in doc["notes"] if "NaN" in n).startswith(note), doc["notes"]
    text = subprocess.run(
        [sys.executable, "-m", "hil.cli", "replay", str(log)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert note in text.stdout


# --- every typed option of every verb: a value, or argparse's one-line refusal --------

EXTREMES = ["nan", "inf", "-inf", "1e300", "-1e300", "1e-300", NINES, str(2**70), "", "-1", "0"]


def _typed_options() -> list[tuple[str, str, Any]]:
    import argparse

    from hil.cli import _build_parser

    found = []
    top = _build_parser()
    for action in top._actions:
        if not isinstance(action, argparse._SubParsersAction):
            continue
        for verb, sub in action.choices.items():
            for option in sub._actions:
                if callable(option.type) and option.option_strings:
                    found.append((verb, option.option_strings[-1], option.type))
    return found


def test_every_typed_option_ends_an_extreme_value_in_a_finite_value_or_its_refusal() -> None:
    import argparse
    import math

    typed = _typed_options()
    assert len(typed) > 30  # the walk finds the verbs' options
    for verb, option, parse in typed:
        if getattr(parse, "__name__", "") in {"Path", "str"}:
            continue
        for text in EXTREMES:
            try:
                value = parse(text)
            except (argparse.ArgumentTypeError, ValueError, TypeError):
                continue  # argparse's one line: "argument --x: ..."
            if isinstance(value, float):
                assert math.isfinite(value), (verb, option, text, value)


def test_nan_in_a_field_logs_telemetry_topic_is_noted_naming_that_topic(tmp_path: Path) -> None:
    # Through a [telemetry] map (the DJI preset): the NaN height is interpolated into
    # the frames beside it, which are skipped, and the note names the height's topic.
    from hil.log.reader import open_log
    from hil.log.writer import McapWriter
    from hil.msgs import decode
    from hil.msgs.cdr import encode
    from hil.replay import replay

    from .log.fieldlog import write_field_log

    field = tmp_path / "field.mcap"
    write_field_log(field)
    height = "/dji_sdk/height_above_takeoff"
    nan = tmp_path / "nan.mcap"
    with open_log(field) as reader, McapWriter(nan, metadata=None) as out:
        seen = 0
        for msg in reader.messages():
            data = msg.data
            if msg.topic == height:
                seen += 1
                if 40 <= seen < 60:
                    value = decode(msg.data, msg.typename)
                    value.data = float("nan")
                    data = encode(value, msg.typename)
            out.write_message(msg.topic, msg.typename, data, msg.log_time_ns, msg.publish_time_ns)
    clean = replay(field, topic_map="dji-osdk", speed_mps=1.0, detector="hsv")
    result = replay(nan, topic_map="dji-osdk", speed_mps=1.0, detector="hsv")
    skipped = result.frames_with_nan_telemetry
    assert clean.frames_with_nan_telemetry == 0
    assert 0 < skipped < result.frames
    assert result.frames_processed == clean.frames_processed - skipped
    (note,) = [n for n in result.notes if "NaN" in n]
    assert note.startswith(f"{skipped} frames skipped: NaN telemetry in {height} at t=")
