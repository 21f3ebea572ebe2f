"""A windowed replay: warmed up on the frames before it, stamped from the log start,
and a summary that names what the replay assumed (issue 33)."""

import contextlib
import hashlib
import io
import json
import textwrap

import pytest

from hil import topics
from hil.cli import main
from hil.log.conversion import convert
from hil.log.reader import open_log
from hil.msgs.cdr import stamp_ns
from hil.replay import replay

pytestmark = pytest.mark.slow

SCENARIO = """
name = "short"
[platform]
motion = "linear"
speed_mps = 0.3
[render]
jpeg_quality = 60
[run]
timeout_s = 3.0
"""


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A 3 s landing recorded by `hil land --record` (this release's outputs in it)."""
    root = tmp_path_factory.mktemp("window")
    scenario = root / "short.toml"
    scenario.write_text(textwrap.dedent(SCENARIO))
    path = root / "run.mcap"
    with contextlib.redirect_stdout(io.StringIO()):
        main(["land", "--scenario", str(scenario), "--seed", "3", "--record", str(path)])
    return path


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_divergence_stamps_are_seconds_from_the_log_start_inside_the_window(log, capsys):
    code, out, _ = run_cli(capsys, "replay", log, "--start", 1, "--end", 2, "--speed", 0.5,
                           "--json")  # fmt: skip
    assert code == 0
    entries = json.loads(out)["divergences"]
    assert {e["topic"] for e in entries} >= {"/dji/flight_control"}
    assert all(1.0 <= e["stamp_s"] < 2.0 for e in entries), [e["stamp_s"] for e in entries]
    # Each is its camera frame's log time from the log's start (the outputs name it).
    with open_log(log) as reader:
        start = reader.start_ns
        logged = {
            stamp_ns(m.decode().header): (m.log_time_ns - start) / 1e9
            for m in reader.messages(topics=[topics.CAMERA_IMAGE])
        }
        seq_at = {
            int(d.frame_seq): logged[stamp_ns(d.header)]
            for d in (m.decode() for m in reader.messages(topics=[topics.FLIGHT_CONTROL]))
        }
    for e in entries:
        assert e["stamp_s"] == pytest.approx(seq_at[e["frame_seq"]], abs=1e-6)


def test_a_windowed_replay_of_its_own_release_does_not_diverge(log, capsys):
    code, out, err = run_cli(capsys, "replay", log, "--start", 1, "--end", 2,
                             "--fail-on-divergence", "--json")  # fmt: skip
    assert code == 0, err
    body = json.loads(out)
    assert body["divergent_frames"] == 0
    assert body["compared_frames"] == body["frames_processed"] == 8
    assert body["frames_warm_up"] == 8  # the ticks 0 .. 0.875 s
    # The window's outputs are the full replay's over the same frames, byte for byte.
    window = hashlib.sha256()

    def keep(result, encoded, frame):
        if 1.0 <= (frame.log_time_ns - start) / 1e9 < 2.0:
            for _, _, data in encoded:
                window.update(data)

    with open_log(log) as reader:
        start = reader.start_ns
    replay(log, on_step=keep)
    assert body["digest"] == window.hexdigest()


def test_cold_starts_the_window_from_a_fresh_controller_and_says_it_differs(log, capsys):
    code, out, _ = run_cli(capsys, "replay", log, "--start", 1, "--end", 2, "--cold",
                           "--fail-on-divergence")  # fmt: skip
    assert code == 1  # the tracker starts cold: the window's first frame differs
    assert "warm-up" not in out


def test_a_log_without_a_recorded_speed_says_so_in_the_summary(log, tmp_path, capsys):
    bag = tmp_path / "run.bag"
    convert(log, bag)  # a ROS 1 bag carries no metadata: no speed recorded
    code, out, _ = run_cli(capsys, "replay", bag)
    assert code == 0
    lines = out.splitlines()
    assumed = [i for i, line in enumerate(lines) if "speed: none recorded" in line]
    assert assumed, out
    assert assumed[0] < 3, out  # before the figures, not only in --json
    assert "0.4 m/s" in lines[assumed[0]]
    assert any(line.strip().startswith("cause") and "--speed" in line for line in lines), out
    code, out, _ = run_cli(capsys, "replay", bag, "--speed", 1.0)
    assert "speed: none recorded" not in out
    assert "--speed M/S" not in out
