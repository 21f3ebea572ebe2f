"""``hil resim`` on garbage: one line, exit 2; and the written path's time 0.

Logs are copies of the fixture with one topic broken, written by the tests; the
scenario test builds its track by hand (no rendering, no flight).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil import topics
from hil.cli import main as hil
from hil.log.reader import LogMessage
from hil.msgs.cdr import encode, new
from hil.record import PLATFORM_TRUTH
from hil.resim.errors import ResimError
from hil.resim.logdata import LogData, UavSample, profile_of_info
from hil.resim.run import build_scenario
from hil.resim.track import Track
from hil.sim.platform import initial_platform_state
from hil.sim.scenario import parse_scenario, scenario_toml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_resim import copy_log

SECOND = 1_000_000_000


def _rewrite(topic: str, change: Callable[[Any], None]) -> dict[str, Any]:
    """copy_log's arguments that replace each message of ``topic`` by a changed one."""

    def extra(msg: LogMessage) -> list[tuple[str, str, bytes]]:
        if msg.topic != topic:
            return []
        d = msg.decode()
        change(d)
        return [(msg.topic, msg.typename, encode(d, msg.typename))]

    return {"keep": lambda m: m.topic != topic, "extra": extra}


def _nan_position(d: Any) -> None:
    d.position.x = math.nan


def _zero_focal(d: Any) -> None:
    k = np.array(d.k, dtype=np.float64)
    k[0] = 0.0
    d.k = k


BROKEN = [
    ("nan-state", topics.UAV_STATE, _nan_position, "0 aircraft states (aircraft: "),
    ("zero-focal", topics.CAMERA_INFO, _zero_focal, "CameraInfo makes no camera"),
]


@pytest.mark.parametrize(("name", "topic", "change", "words"), BROKEN)
def test_a_broken_topic_is_one_line_and_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    topic: str,
    change: Callable[[Any], None],
    words: str,
) -> None:
    log = copy_log(tmp_path / f"{name}.mcap", **_rewrite(topic, change))
    assert hil(["resim", str(log)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {log}: ")
    assert words in err
    assert err.count("\n") == 1


def test_a_camera_info_without_a_size_or_focal_length_makes_no_camera() -> None:
    with pytest.raises(ResimError, match=r"found 0x0, fx 0\.0"):
        profile_of_info(new("sensor_msgs/msg/CameraInfo"), "log: /camera/camera_info")
    info = new("sensor_msgs/msg/CameraInfo", width=640, height=480)
    info.k = np.array([500.0, 0, 320, 0, math.nan, 240, 0, 0, 1])
    with pytest.raises(ResimError, match="fy nan"):
        profile_of_info(info, "log: /camera/camera_info")


def test_truth_samples_sharing_a_stamp_are_one_sample(tmp_path: Path) -> None:
    # Every truth sample at stamp 0: the logged landing's platform used to divide
    # by the zero gap between two of them.
    def at_zero(d: Any) -> None:
        d.header.stamp.sec = 0
        d.header.stamp.nanosec = 0

    log = copy_log(tmp_path / "stuck.mcap", **_rewrite(PLATFORM_TRUTH, at_zero))
    assert hil(["resim", str(log), "--json"]) == 0


@pytest.mark.parametrize(
    ("where", "words"),
    [("missing/day.toml", "no folder"), (".", "is a folder")],
)
def test_a_bad_output_path_fails_before_the_log_is_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str, words: str
) -> None:
    out = tmp_path / where
    # The log does not exist either: -o is checked first, so the error names it.
    assert hil(["resim", str(tmp_path / "nowhere.mcap"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: -o {out}: {words}")
    assert err.count("\n") == 1


def test_a_track_that_starts_late_puts_the_platform_at_the_origin_at_time_0() -> None:
    # The target is first seen 2 s after the first state. The track's end velocity
    # (1 m/s east) differs from its first chord (0.5 m/s): the path must not reach
    # time 0 along the chord, or the aircraft starts 1 m off where it was.
    state = UavSample(0, (-4.0, 1.0, 8.0), (0.5, 0.0, 0.0), 0.0, -60.0, False, False)
    later = UavSample(5 * SECOND, (0.0, 1.0, 3.0), (0.0, 0.0, 0.0), 0.0, -60.0, False, False)
    data = LogData(path="day.mcap", states=[state, later])
    track = Track(
        t_ns=(2 * SECOND, 3 * SECOND, 4 * SECOND),
        x=(1.0, 1.5, 3.0),
        y=(0.0, 0.0, 0.0),
        vx=(1.0, 1.0, 1.5),
        vy=(0.0, 0.0, 0.0),
        points=3,
        outliers=0,
    )
    scenario = build_scenario(data, track, None, "late", 0, [])
    platform = initial_platform_state(scenario.platform)
    assert (platform.x, platform.y) == (0.0, 0.0)
    # The aircraft starts where it was relative to the track at time 0, which is
    # 1 - 1 m/s * 2 s = -1 m east: -4 - (-1) = -3 m east of the platform, 1 m north.
    assert scenario.uav.start_m[:2] == (-3.0, 1.0)
    # The track's own points are kept, shifted by the same origin.
    assert scenario.platform.path_m[1:] == ((2.0, 2.0, 0.0), (3.0, 2.5, 0.0), (4.0, 4.0, 0.0))
    assert parse_scenario(scenario_toml(scenario)) == scenario


def test_stamps_closer_than_the_written_microsecond_make_one_path_point() -> None:
    # A frame logged twice, 1 ns apart: both round to the same microsecond, and a
    # path refuses two points at one time.
    state = UavSample(0, (-4.0, 0.0, 8.0), (0.0, 0.0, 0.0), 0.0, -60.0, False, False)
    data = LogData(path="twice.mcap", states=[state, dataclasses.replace(state, t_ns=SECOND)])
    stamps = (0, SECOND // 2, SECOND // 2 + 1, SECOND)
    track = Track(stamps, (0.0, 0.1, 0.1, 0.2), (0.0,) * 4, (0.2,) * 4, (0.0,) * 4, 4, 0)
    scenario = build_scenario(data, track, None, "twice", 0, [])
    assert [p[0] for p in scenario.platform.path_m] == [0.0, 0.5, 1.0]
    assert parse_scenario(scenario_toml(scenario)) == scenario
