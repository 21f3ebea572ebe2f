"""A DJI field log as the real ``rosbag record`` writes it: replayed and re-flown by hil.

The landing is hil's own simulation (the truth known), published by rospy nodes in
the DJI Onboard SDK ROS wrapper's names, types and rates (tests/ros1/dji_landing.py,
dji_wrapper_node.py) and recorded by Debian's ``rosbag record``: ``--lz4`` with the
raw camera, ``--bz2`` with image_transport's compressed camera. The flight's
commands are the controller's Joy setpoints on the wrapper's generic-setpoint topic.
"""

from __future__ import annotations

import json
import math
import subprocess

import pytest

from hil.cli import main as hil
from hil.log import open_log
from hil.replay import replay
from hil.resim.run import resim

from .dji_landing import CAMERA, COMPRESSED, JOY, TELEMETRY, record_landing, simulate
from .support import require_ros1, ros_env

SPEED = 1.0  # the scenario's commanded speed, as the crew set it on the aircraft
#: The acceptance bound of the reconstruction against the truth (issue 29).
TRACK_BOUND_M = 0.02
#: docs/field-logs.md's promise: still air gives no gusts over this.
STILL_AIR_GUST_MPS = 0.1
FINAL = {"FINAL_PAUSE", "FINAL_DESCENT", "LANDING", "LANDED"}


@pytest.fixture(scope="module")
def dji(tmp_path_factory):
    require_ros1()
    root = tmp_path_factory.mktemp("dji-rosbag-record")
    raw = root / "frames.raw"
    timeline = simulate(raw)
    bags = record_landing(root, timeline, raw)
    raw.unlink()
    return root, timeline, bags


def _rosbag_info(path):
    out = subprocess.run(
        ["rosbag", "info", "--yaml", str(path)],
        env=ros_env(),
        capture_output=True,
        text=True,
        check=True,
    )
    return out.stdout


def _replay_json(capsys, bag, preset="dji-osdk"):
    capsys.readouterr()
    code = hil(["replay", str(bag), "--topic-map", preset, "--speed", str(SPEED), "--json"])
    doc = json.loads(capsys.readouterr().out)
    return code, doc


def test_the_recorder_wrote_the_wrappers_topics_at_their_rates(dji):
    _, timeline, bags = dji
    for kind, bag in bags.items():
        info = _rosbag_info(bag)
        assert f"compression: {kind}" in info
        with open_log(bag) as log:
            counts = {t: 0 for t in log.topics}
            for msg in log.messages():
                counts[msg.topic] += 1
            camera = CAMERA if kind == "lz4" else COMPRESSED
            assert set(TELEMETRY) | {JOY, camera} <= set(log.topics)
            assert counts[camera] == len(timeline.frames)  # 30 Hz, none lost
            assert counts["/dji_sdk/attitude"] == len(timeline.samples)  # 100 Hz
            assert counts["/dji_sdk/velocity"] == (len(timeline.samples) + 1) // 2  # 50 Hz
            assert counts[JOY] == len(timeline.joys)  # 8 Hz
    assert timeline.landed


def test_the_subscription_preset_replays_the_log_with_its_own_commands(dji, capsys):
    _, timeline, bags = dji
    code, doc = _replay_json(capsys, bags["lz4"])
    assert code in (0, 1)
    assert doc["frames"] == len(timeline.frames)
    assert doc["frames_without_telemetry"] == doc["frames_in_telemetry_gap"] == 0
    assert doc["compared_frames"] >= len(timeline.joys) - 1
    final = min(n for _, n, phase in timeline.phases if phase in FINAL)
    divergent = sorted({d["frame_seq"] for d in doc["divergences"]})
    share = doc["divergent_frames"] / doc["compared_frames"]
    print(f"divergent {doc['divergent_frames']}/{doc['compared_frames']} ({share:.0%})")
    # Up to the final stage every command is the aircraft's, to the float32; there the
    # outputs are continuous in the interpolated state and move with it.
    assert all(n >= final for n in divergent)
    before = [n for _, n, _ in timeline.phases if n < final]
    assert len(before) >= 20
    # Within the preset's tolerance (0.05 per axis) the log's own commands are the
    # replay's: issue 29's bound is 15 % of the frames compared.
    assert share <= 0.15, doc["divergences"][:3]
    assert any("telemetry.commands.tolerance" in note for note in doc["notes"])


def test_the_broadcast_preset_reads_the_gimbal_pitch_from_y_and_the_log_diverges(dji, capsys):
    _, _, bags = dji
    _, doc = _replay_json(capsys, bags["lz4"], "dji-osdk-broadcast")
    # y is the roll on the subscription path (0 here): the camera looks level.
    print(f"broadcast preset: divergent {doc['divergent_frames']}/{doc['compared_frames']}")
    assert doc["divergent_frames"] >= 0.9 * doc["compared_frames"]


def test_a_compressed_camera_log_replays_with_the_same_preset(dji, capsys):
    _, timeline, bags = dji
    boxes = {}
    for kind in ("lz4", "bz2"):
        seen = boxes.setdefault(kind, {})

        def keep(step, encoded, msg, seen=seen):
            seen[step.frame_seq] = step.detection

        result = replay(bags[kind], topic_map="dji-osdk", speed_mps=SPEED, on_step=keep)
        assert result.frames == len(timeline.frames)
    # The JPEG frames decode to the raw log's pixels: the same detections.
    assert boxes["lz4"] == boxes["bz2"]
    code, doc = _replay_json(capsys, bags["bz2"])
    assert code in (0, 1)
    assert doc["compared_frames"] >= len(timeline.joys) - 1


@pytest.mark.parametrize("kind", ["lz4", "bz2"])
def test_resim_reconstructs_the_platform_within_2_cm_and_finds_still_air(dji, kind):
    _, _, bags = dji
    result = resim(bags[kind], topic_map="dji-osdk")
    assert result.sources.aircraft == "position"
    assert result.rms_m is not None  # the truth was recorded beside the wrapper
    print(f"{kind}: track {result.rms_m * 100:.2f} cm RMS, {result.max_m * 100:.2f} cm max")
    assert result.rms_m < TRACK_BOUND_M
    assert result.max_m < 2 * TRACK_BOUND_M
    wind = result.wind
    assert wind is not None
    print(f"{kind}: scatter {wind.scatter_mps:.3f} m/s, noise floor {wind.noise_mps:.3f} m/s")
    assert wind.noise_mps > 0.0  # the log's stamps jitter
    assert wind.gust_mps <= STILL_AIR_GUST_MPS
    assert math.hypot(*wind.mean_mps) < 0.1
    assert any("stamp jitter" in n for n in result.notes)
    assert result.logged.landed
    assert result.logged.inside_target
    assert result.reflown.landed
    assert result.reflown.inside_target


def test_without_commands_resim_writes_still_air_and_says_so(dji, tmp_path):
    _, _, bags = dji
    bag = tmp_path / "no_commands.bag"
    subprocess.run(
        ["rosbag", "filter", str(bags["bz2"]), str(bag), f"topic != '{JOY}'"],
        env=ros_env(),
        capture_output=True,
        check=True,
    )
    with open_log(bag) as log:
        assert JOY not in log.topics
    result = resim(bag, topic_map="dji-osdk", detector_spec="hsv")
    assert result.wind is None
    assert any("no commands in the log, still air written" in n for n in result.notes)
    assert result.scenario.wind.mean_mps == (0.0, 0.0)
    assert result.scenario.wind.gust_mps == 0.0
