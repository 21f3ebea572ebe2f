"""Each node's option checks: bad options are one ``error:`` line and exit 2, before the
node joins Zenoh (so these run in process, through ``hil node NAME``, and cost nothing).

The real process path, exit status included, is checked once per node elsewhere
(``test_bridge_resend``'s bad rates, ``test_camera_sources``' unreadable sources).
"""

from __future__ import annotations

import pickle

import cv2
import numpy as np
import pytest

from hil.cli import main
from hil.nodes import load_adapter

camera = load_adapter("virtual_camera")


def node_error(capsys, name: str, *options: str) -> str:
    """Run ``hil node NAME OPTIONS`` in process; return its one error line."""
    code = main(["node", name, *options])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    assert err.count("\n") == 1, err
    assert err.startswith("error: ")
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize(
    ("name", "options", "fragment"),
    [
        ("jetson-runner", ["--fps", "0"], "--fps: expected 1-1000, found 0"),
        ("jetson-runner", ["--fps", "1001"], "--fps: expected 1-1000"),
        ("jetson-runner", ["--fps", "ten"], "--fps"),
        ("jetson-runner", ["--lockstep", "--fps", "10"], "the clock ticks at 8 FPS"),
        ("jetson-runner", ["--geometry", "curved"], "--geometry"),
        ("jetson-runner", ["--bridge-key", "zz"], "expected hex digits"),
        ("jetson-runner", ["--bridge-key", "abcd"], "expected 16-64 bytes"),
        ("jetson-runner", ["--seed", "-1"], "--seed: expected a non-negative integer"),
        ("dji-bridge", ["--state-hz", "0"], "--state-hz: expected 1-1000, found 0"),
        ("dji-bridge", ["--lockstep", "--state-hz", "20"], "30 FPS frames, found --state-hz 20"),
        ("dji-bridge", ["--command-timeout", "-0.1"], "--command-timeout: expected a number in"),
        ("dji-bridge", ["--command-timeout", "nan"], "--command-timeout: expected a number in"),
        # An OverflowError (issue 34): the launch file's bound, [0, 60] s, holds here too.
        ("dji-bridge", ["--command-timeout", "1e300"], "in [0, 60] s, found 1e+300"),
        ("dji-bridge", ["--ready-timeout", "1e300"], "--ready-timeout: expected a number in"),
        ("dji-bridge", ["--runner-key", "0" * 8], "expected 16-64 bytes"),
        ("dji-bridge", ["--connect", "tcp/nohost"], "tcp/nohost"),
        ("virtual-camera", ["--jpeg-quality", "101"], "--jpeg-quality: expected 0-100"),
        ("virtual-camera", ["--source", "render:x"], "expected render, log:PATH or video:PATH"),
        ("virtual-camera", ["--source", "log:"], "expected a path after 'log:'"),
        ("virtual-camera", ["--rate", "2"], "--rate: only with --source log:PATH or video:PATH"),
        ("virtual-camera", ["--loop"], "--loop: only with --source"),
        ("virtual-camera", ["--topic-map", "m.toml"], "--topic-map: only with --source"),
        ("virtual-camera", ["--source", "video:v.avi", "--lockstep"], "found --source video"),
        ("virtual-camera", ["--source", "log:a.mcap", "--jpeg-quality", "50"], "as recorded"),
        ("virtual-camera", ["--source", "video:v.avi", "--topic-map", "m.toml"], "only with"),
        ("virtual-camera", ["--source", "video:v.avi", "--rate", "0"], "--rate: expected"),
        ("virtual-camera", ["--source", "video:v.avi", "--rate", "inf"], "--rate: expected"),
        ("virtual-camera", ["--source", "video:v.avi", "--ready-timeout", "-1"], "[0, 600] s"),
        ("virtual-camera", ["--source", "video:v.avi", "--rate", "1e-300"], "[0.001, 100]"),
    ],
)
def test_a_bad_node_option_is_one_error_line_and_exit_2(capsys, name, options, fragment):
    assert fragment in node_error(capsys, name, *options)


def write_video(path, frames: int, size: tuple[int, int]) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, size)
    assert writer.isOpened(), "OpenCV cannot write MJPG here"
    for _ in range(frames):
        writer.write(np.zeros((size[1], size[0], 3), dtype=np.uint8))
    writer.release()


@pytest.mark.parametrize(
    ("frames", "size", "reason"),
    [
        (0, (32, 32), "OpenCV reads no frame from it"),
        (3, (8, 8), "8x8 frames, expected at least 16x16"),
    ],
)
def test_a_video_the_camera_cannot_play_is_a_camera_source_error(
    tmp_path, capsys, frames, size, reason
):
    video = tmp_path / "clip.avi"
    write_video(video, frames, size)
    err = node_error(capsys, "virtual-camera", "--source", f"video:{video}")
    assert err == f"error: --source video:{video}: {reason}\n"


def test_a_camera_source_error_keeps_its_fields_across_a_pickle():
    error = camera.CameraSourceError("log:/x.mcap", "not a log:\n  a text file")
    assert (error.source, error.reason) == ("log:/x.mcap", "not a log: a text file")
    assert str(error) == "--source log:/x.mcap: not a log: a text file"
    again = pickle.loads(pickle.dumps(error))
    assert (type(again), str(again), again.source) == (type(error), str(error), error.source)
