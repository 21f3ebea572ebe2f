"""``[platform] motion = "path"`` in scenario files, and `scenario_toml`'s round trip."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hil.sim.errors import ScenarioError
from hil.sim.platform import PlatformParams
from hil.sim.scenario import (
    Scenario,
    builtin_scenarios,
    load_scenario,
    parse_scenario,
    scenario_toml,
)
from hil.sim.wind import WindParams

PATH_FILE = """
[platform]
motion = "path"
path_m = [[0.0, 0.0, 0.0], [1.5, 0.4, 0.1], [3.0, 0.9, 0.5]]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(text)
    return path


def test_a_path_scenario_loads(tmp_path: Path) -> None:
    scenario = load_scenario(str(write(tmp_path, PATH_FILE)))
    assert scenario.platform.motion == "path"
    assert scenario.platform.path_m == ((0.0, 0.0, 0.0), (1.5, 0.4, 0.1), (3.0, 0.9, 0.5))


@pytest.mark.parametrize("name", builtin_scenarios())
def test_every_builtin_round_trips(name: str) -> None:
    scenario = load_scenario(name)
    assert parse_scenario(scenario_toml(scenario), scenario.source) == scenario


times = st.lists(st.floats(0.001, 100.0), min_size=2, max_size=20, unique=True).map(sorted)
xy = st.floats(-2000.0, 2000.0, allow_nan=False)


@given(times, st.data(), st.floats(-20, 20), st.floats(0, 20), st.integers(0, 2**64 - 1))
def test_a_path_scenario_round_trips_exactly(ts, data, wind, gust, seed) -> None:
    path = tuple((t, data.draw(xy), data.draw(xy)) for t in ts)
    scenario = Scenario(
        name='odd "name"\tand ünïcode',
        description="line one",
        platform=PlatformParams(motion="path", path_m=path, heading_deg=-33.25),
        wind=WindParams(mean_mps=(wind, -wind / 3), gust_mps=gust),
        seed=seed,
        timeout_s=61.5,
    )
    assert parse_scenario(scenario_toml(scenario)) == scenario


def test_the_written_file_keeps_one_point_a_line() -> None:
    path = ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    scenario = Scenario(name="p", platform=PlatformParams(motion="path", path_m=path))
    text = scenario_toml(scenario)
    assert "path_m = [\n  [0.0, 0.0, 0.0],\n  [1.0, 2.0, 3.0],\n]" in text
    assert dataclasses.replace(parse_scenario(text), source="<string>") == scenario


TOO_MANY = ", ".join(f"[{i}, 0, 0]" for i in range(10001))
BAD = [
    ('motion = "path"', "no path_m"),
    ('motion = "path"\npath_m = [[0, 0, 0]]', "found 1 points"),
    ("path_m = [[0, 0, 0], [0, 1, 1]]", "point 1 at t = 0.0 s, not after 0.0 s"),
    ("path_m = [[2, 0, 0], [1, 1, 1]]", "point 1 at t = 1.0 s, not after 2.0 s"),
    ("path_m = [[0, 0, 0], [1, 1]]", "point 1: [1, 1]"),
    ("path_m = [[-1, 0, 0], [1, 1, 1]]", "point 0: [-1, 0, 0]"),
    ("path_m = [[0, 0, 0], [1, 3000, 1]]", "point 1: [1, 3000, 1]"),
    ('path_m = [[0, 0, 0], [1, "a", 1]]', "point 1"),
    (f"path_m = [{TOO_MANY}]", "found 10001 points"),
    ("path_m = 3", "found 3"),
]


@pytest.mark.parametrize(("body", "found"), BAD)
def test_a_bad_path_is_one_line_naming_the_key(tmp_path: Path, body: str, found: str) -> None:
    path = write(tmp_path, "[platform]\n" + body + "\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    message = str(info.value)
    assert message.startswith(f"scenario {path}: [platform] path_m: expected ")
    assert "[t_s, x, y] points" in message
    assert message.endswith(found) or f"found {found}" in message, message
    assert "\n" not in message
