"""``hil resim``: the reconstruction, the wind estimate, the re-flight and the CLI.

On the committed fixture log (fixtures/logs/landing.mcap: a 6.9 s landing on a
platform driving at 0.2 m/s) and on copies of it that the tests write themselves.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from hil.cli import main as hil
from hil.commands.resim import summary as _summary
from hil.land import run_landing
from hil.log.reader import LogMessage, open_log
from hil.log.writer import McapWriter
from hil.msgs.cdr import encode, new
from hil.record import PLATFORM_TRUTH
from hil.resim.logdata import read_log
from hil.resim.run import resim
from hil.resim.track import TrackParams, reconstruct, sightings_to_points
from hil.resim.wind import estimate_wind
from hil.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
LOG = ROOT / "fixtures" / "logs" / "landing.mcap"
SCENARIO = ROOT / "fixtures" / "scenarios" / "fixture-landing.toml"
sys.path.insert(0, str(ROOT / "tests"))
from json_contract import check_documented  # noqa: E402

#: The goal of issue 15 for the reconstruction: 10 cm RMS. Measured on the fixture:
#: 0.45 cm RMS, 1.3 cm at worst; the bound leaves room for renderer changes only.
RMS_BOUND_M = 0.02


def copy_log(
    dst: Path,
    keep: Callable[[LogMessage], bool] = lambda _m: True,
    extra: Callable[[LogMessage], list[tuple[str, str, bytes]]] = lambda _m: [],
    clock: Callable[[int], int] = lambda t: t,
) -> Path:
    """Copy the fixture log, keeping some messages, adding others, moving log times."""
    with open_log(LOG) as reader, McapWriter(dst, fsync=False) as writer:
        for name, record in reader.metadata.items():
            writer.write_metadata(name, record)
        for msg in reader.messages():
            at = clock(msg.log_time_ns)
            if keep(msg):
                writer.write_message(msg.topic, msg.typename, msg.data, at, at)
            for topic, typename, data in extra(msg):
                writer.write_message(topic, typename, data, at, at)
    return dst


@pytest.fixture(scope="module")
def windy_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fixture landing in a steady 1 m/s wind (0.8 east, -0.6 north), recorded."""
    folder = tmp_path_factory.mktemp("windy")
    text = SCENARIO.read_text().replace("[run]", "[wind]\nmean_mps = [0.8, -0.6]\n\n[run]")
    scenario = folder / "windy.toml"
    scenario.write_text(text)
    log = folder / "windy.mcap"
    assert hil(["land", "--scenario", str(scenario), "--record", str(log), "--quiet"]) == 0
    return log


def test_the_reconstruction_meets_the_goal_on_a_simulated_log() -> None:
    data = read_log(LOG)
    params = TrackParams()
    points, stds, _, _ = sightings_to_points(data.sightings, data.profile, params)
    track = reconstruct([s.stamp_ns for s in data.sightings], points, stds, params)
    truth = {t: (x, y) for t, x, y in data.truth}
    along = zip(track.t_ns, track.x, track.y, strict=True)
    errors = [math.dist((x, y), truth[t]) for t, x, y in along]
    rms = math.sqrt(sum(e * e for e in errors) / len(errors))
    assert data.profile_source == "camera_info"
    assert len(errors) == len(track.t_ns) >= 40
    assert track.outliers == 0
    assert rms < RMS_BOUND_M
    # The smoother does better than the raw ground points it is made from.
    raw = [math.dist(p, truth[t]) for t, p in points.items()]
    assert rms < math.sqrt(sum(e * e for e in raw) / len(raw))
    # The track's velocity is the platform's: 0.2 m/s east.
    mid = len(track.t_ns) // 2
    assert track.vx[mid] == pytest.approx(0.2, abs=0.03)
    assert track.vy[mid] == pytest.approx(0.0, abs=0.03)


def test_false_detections_are_dropped_as_outliers() -> None:
    data = read_log(LOG)
    params = TrackParams()
    points, stds, _, _ = sightings_to_points(data.sightings, data.profile, params)
    stamps = sorted(points)
    bad = {stamps[5], stamps[17], stamps[30]}
    fooled = {t: ((x + 3.0, y - 2.0) if t in bad else (x, y)) for t, (x, y) in points.items()}
    track = reconstruct(stamps, fooled, stds, params)
    assert track.outliers == 3
    truth = {t: (x, y) for t, x, y in data.truth}
    along = zip(track.t_ns, track.x, track.y, strict=True)
    worst = max(math.dist((x, y), truth[t]) for t, x, y in along)
    assert worst < 0.05


def test_the_wind_estimate_recovers_a_known_mean_wind(windy_log: Path) -> None:
    data = read_log(windy_log)
    wind = estimate_wind(data.state_samples(), data.commands)
    assert wind is not None
    # Measured: (0.7988, -0.5991) m/s from 42 intervals; a steady wind has no gusts.
    assert wind.mean_mps == pytest.approx((0.8, -0.6), abs=0.01)
    assert wind.gust_mps == 0.0
    assert wind.scatter_mps < 0.01
    assert wind.intervals >= 30
    still = estimate_wind(read_log(LOG).state_samples(), read_log(LOG).commands)
    assert still is not None
    assert still.mean_mps == pytest.approx((0.0, 0.0), abs=1e-6)


def test_commands_take_effect_on_the_tick_grid_whatever_the_log_times(tmp_path: Path) -> None:
    # hil up --lockstep logs wall-clock log times: a 6.9 s flight in 2.4 s. Squeezed
    # so, the commands must still be placed on the decision ticks of stream time.
    with open_log(LOG) as reader:
        t0 = reader.start_ns
    log = copy_log(tmp_path / "wall.mcap", clock=lambda t: t0 + (t - t0) // 3)
    data = read_log(log)
    assert [c.t_ns for c in data.commands] == [c.t_ns for c in read_log(LOG).commands]
    assert all(c.t_ns % 125_000_000 == 0 for c in data.commands)
    wind = estimate_wind(data.state_samples(), data.commands)
    assert wind is not None
    assert wind.scatter_mps < 1e-9


def test_resim_end_to_end_json_and_the_scenario_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "day.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "hil.cli", "resim", str(LOG), "--json", "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    check_documented(doc)
    assert doc["format"] == "hil-resim"
    rec = doc["reconstruction"]
    assert rec["source"] == "detections"
    assert rec["truth"] is True
    assert rec["rms_m"] < RMS_BOUND_M
    assert doc["logged"]["platform_from"] == "truth"
    # The log's own verdict (hil.result metadata): inside, 1.4 cm off.
    with open_log(LOG) as reader:
        recorded = float(reader.metadata["hil.result"]["deviation_m"])
    assert doc["logged"]["deviation_m"] == pytest.approx(recorded, abs=0.005)
    assert doc["reflown"]["inside_target"] is True
    assert doc["verdict"].startswith("yes: inside the target")
    assert doc["scenario"] == str(out)
    # The written scenario flies again, by hil land's loader, to the same digest.
    scenario = load_scenario(str(out))
    assert scenario.platform.motion == "path"
    assert scenario.uav.start_jitter_m == 0.0
    assert run_landing(scenario).digest == doc["reflown"]["digest"]


def _pose(msg: LogMessage) -> list[tuple[str, str, bytes]]:
    if msg.topic != PLATFORM_TRUTH:
        return []
    d = msg.decode()
    pose = new(
        "geometry_msgs/msg/PoseStamped",
        header=d.header,
        pose={"position": {"x": d.point.x, "y": d.point.y, "z": 0.0}, "orientation": {"w": 1.0}},
    )
    typename = "geometry_msgs/msg/PoseStamped"
    return [("/platform/pose", typename, encode(pose, typename))]


def test_a_platform_pose_topic_is_used_instead_of_the_detections(tmp_path: Path) -> None:
    log = copy_log(tmp_path / "pose.mcap", extra=_pose)
    result = resim(log, platform_topic="/platform/pose")
    assert result.source == "platform_topic"
    assert result.rms_m is not None
    assert result.rms_m < 0.005
    assert result.reflown.inside_target


def test_a_log_without_truth_says_so(tmp_path: Path) -> None:
    log = copy_log(tmp_path / "field.mcap", keep=lambda m: m.topic != PLATFORM_TRUTH)
    result = resim(log)
    assert result.rms_m is None
    assert any(n.startswith("no truth in this log") for n in result.notes)
    assert result.logged.platform_from == "track"
    assert result.logged.inside_target
    assert result.to_json()["reconstruction"]["truth"] is False
    text = _summary(result.to_json())
    assert "no truth in this log" in text
    assert "(platform from the track)" in text
    assert text.splitlines()[-1].startswith("  verdict         PASS: yes: inside the target")


def _few(msg: LogMessage) -> bool:
    return msg.topic != "/hil/detection" or header_seconds(msg) < 0.6


def header_seconds(msg: LogMessage) -> float:
    return int(msg.decode().header.stamp.sec) + int(msg.decode().header.stamp.nanosec) / 1e9


BAD = [
    ("missing", [], "no such log"),
    ("no-detections", [], "nothing to reconstruct the platform from"),
    ("few", [], "too few tracked points"),
    ("fixture", ["--platform-topic", "/platform/nowhere"], "'/platform/nowhere' is not in the log"),
    (
        "fixture",
        ["--platform-topic", "/uav/state"],
        "expected one of geometry_msgs/msg/PoseStamped",
    ),
]


@pytest.mark.parametrize(("which", "options", "words"), BAD)
def test_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], which: str, options: list[str], words: str
) -> None:
    log = {
        "missing": lambda: tmp_path / "nowhere.mcap",
        "no-detections": lambda: copy_log(
            tmp_path / "blind.mcap", keep=lambda m: m.topic != "/hil/detection"
        ),
        "few": lambda: copy_log(tmp_path / "few.mcap", keep=_few),
        "fixture": lambda: LOG,
    }[which]()
    assert hil(["resim", str(log), *options]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {log}: ")
    assert words in err
    assert err.count("\n") == 1
    assert "Traceback" not in err


def test_an_existing_output_needs_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "day.toml"
    out.write_text("keep me")
    assert hil(["resim", str(LOG), "-o", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_text() == "keep me"
