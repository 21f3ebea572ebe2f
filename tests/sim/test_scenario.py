from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from hil.core.camera import MAVIC_AIR_LIVE, PROFILES
from hil.errors import HilError
from hil.sim.errors import ScenarioError, SimError
from hil.sim.render import Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import (
    Scenario,
    UavStart,
    builtin_scenario_path,
    builtin_scenarios,
    load_scenario,
    parse_scenario,
)
from hil.sim.scene_objects import Distractor, Shadow
from hil.sim.target_box import PlatformPose, render_target_bbox

REQUIRED = {"static", "linear", "circle", "random-walk", "waypoints", "windy", "high-altitude"}

FULL = """
name = "full"
description = "every key"

[uav]
start_m = [-4, 1.5, 8]
yaw_deg = 10
speed_mps = 0.8
gimbal_pitch_deg = -70

[platform]
motion = "waypoints"
speed_mps = 0.25
heading_deg = 45
radius_m = 3
waypoints_m = [[1, 2], [3.5, -1]]
turn_rate_dps = 12

[wind]
mean_mps = [1, -2]
gust_mps = 0.5
gust_tau_s = 4

[camera]
profile = "mavic-air-4x3"

[render]
brightness = 0.7
noise_std = 4
blur_sigma = 1.5
jpeg_quality = 0
ground = "sand"

[run]
seed = 12
timeout_s = 45
"""


def write(tmp_path: Path, text: str | bytes, name: str = "x.toml") -> Path:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def test_every_builtin_scenario_loads() -> None:
    names = builtin_scenarios()
    assert names == sorted(names)
    assert set(names) >= REQUIRED
    for name in names:
        scenario = load_scenario(name)
        assert scenario.name == name
        assert scenario.description
        assert scenario.uav.start_m[2] > 0
        assert 0 < scenario.timeout_s <= 120
        assert scenario.source == str(builtin_scenario_path(name))


def test_the_builtins_have_the_promised_character() -> None:
    assert load_scenario("high-altitude").uav.start_m[2] == 20.0
    windy = load_scenario("windy")
    mean = (windy.wind.mean_mps[0] ** 2 + windy.wind.mean_mps[1] ** 2) ** 0.5
    assert mean == pytest.approx(3.0, abs=0.5)
    assert windy.wind.gust_mps == pytest.approx(1.0, abs=0.5)
    for name in ("static", "linear", "circle", "random-walk", "waypoints"):
        assert load_scenario(name).platform.motion == name.replace("-", "_")


#: The built-ins that combine the paper's non-ideal conditions (issue 28), and whether
#: the target is in view at the handover.
COMBINED = {
    "dusk-convoy": True,
    "glare-gusts-circle": True,
    "sunset-stops": True,
    "behind-high-fast": False,
    "red-clay-wind": True,
    "red-marking": True,
    "glare-beside-turns": False,
}


def conditions(scenario: Scenario) -> frozenset[str]:
    """The non-ideal conditions a scenario sets (the paper's list, as issue 28 names it)."""
    r, p, w, u = scenario.render, scenario.platform, scenario.wind, scenario.uav
    # Beside or on a path along y = 0 (the combined built-ins' straight paths run east).
    red = [o for o in r.objects if isinstance(o, Distractor)]
    on_path = any(abs(o.y) < 1.0 for o in red)
    beside = any(abs(o.y) >= 1.0 for o in red)
    found = {
        "dusk": r.brightness <= 0.7,
        "glare": r.brightness >= 1.3,
        "warm cast": r.warm_cast > 0.0,
        "noise": r.noise_std > 2.0,
        "blur": r.blur_sigma > 0.0,
        "jpeg": 0 < r.jpeg_quality <= 50,
        "red on the path": on_path,
        "red beside the path": beside,
        "red ground": r.ground == "red-clay",
        "wind": max(abs(w.mean_mps[0]), abs(w.mean_mps[1])) >= 1.0 or w.gust_mps > 0.0,
        "fast platform": 0.8 <= p.speed_mps <= 1.5,
        "stops and turns": p.motion == "waypoints" and p.dwell_s > 0.0,
        "high start": 10.0 <= u.start_m[2] <= 25.0,
    }
    return frozenset(k for k, v in found.items() if v)


def test_the_combined_builtins_each_combine_different_conditions() -> None:
    assert set(COMBINED) <= set(builtin_scenarios())
    seen = []
    for name in COMBINED:
        scenario = load_scenario(name)
        found = conditions(scenario)
        # At least three at once, and a platform the paper calls fast.
        assert len(found) >= 3, (name, sorted(found))
        assert "fast platform" in found, name
        # The aircraft can catch it: it flies faster than the platform drives.
        assert scenario.uav.speed_mps >= 1.5 * scenario.platform.speed_mps, name
        assert found not in seen, name
        seen.append(found)
    every = frozenset().union(*seen)
    assert every >= {
        "dusk", "glare", "warm cast", "noise", "blur", "jpeg", "red on the path",
        "red beside the path", "red ground", "wind", "fast platform", "stops and turns",
        "high start",
    }  # fmt: skip


@pytest.mark.parametrize("name", sorted(COMBINED))
def test_a_combined_builtin_has_the_target_in_view_at_the_start_as_it_says(name: str) -> None:
    s = load_scenario(name)
    x, y, z = s.uav.start_m
    for dx, dy, dyaw in [(0, 0, 0), (1, 0, 10), (-1, 0, -10), (0, 1, 10), (0, -1, -10)]:
        box = render_target_bbox(
            PROFILES[s.camera_profile],
            (x + dx, y + dy, z),
            s.uav.yaw_deg + dyaw,
            s.uav.gimbal_pitch_deg,
            PlatformPose(0.0, 0.0, s.platform.heading_deg),
        )
        assert (box is not None) == COMBINED[name], (name, dx, dy, dyaw)
    assert ("out of view" in s.description) == (not COMBINED[name])


def test_the_readme_table_lists_every_builtin_with_its_description() -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    rows = re.findall(r"^\| `([a-z0-9-]+)` \| (.+) \|$", readme, re.M)
    assert [name for name, _ in rows] == builtin_scenarios()
    for name, description in rows:
        assert description == load_scenario(name).description, name


def test_a_builtin_loads_the_same_by_path() -> None:
    by_path = load_scenario(str(builtin_scenario_path("circle")))
    assert by_path == load_scenario("circle")


def test_an_empty_file_gives_the_documented_defaults(tmp_path: Path) -> None:
    scenario = load_scenario(str(write(tmp_path, "", "plain.toml")))
    assert scenario == Scenario(name="plain", source=str(tmp_path / "plain.toml"))
    assert scenario.uav == UavStart(
        start_m=(-5.0, 0.0, 6.0), yaw_deg=0.0, speed_mps=1.0, gimbal_pitch_deg=-60.0
    )
    assert scenario.platform.motion == "static"
    assert scenario.camera_profile == "mavic-air-live"
    assert scenario.render == RenderOptions()
    assert (scenario.seed, scenario.timeout_s) == (0, 60.0)


def test_every_key_is_read(tmp_path: Path) -> None:
    s = load_scenario(str(write(tmp_path, FULL)))
    assert (s.name, s.description) == ("full", "every key")
    assert s.uav == UavStart((-4.0, 1.5, 8.0), 10.0, 0.8, -70.0)
    p = s.platform
    assert (p.motion, p.speed_mps, p.heading_deg, p.radius_m, p.turn_rate_dps) == (
        "waypoints",
        0.25,
        45.0,
        3.0,
        12.0,
    )
    assert p.waypoints_m == ((1.0, 2.0), (3.5, -1.0))
    assert (s.wind.mean_mps, s.wind.gust_mps, s.wind.gust_tau_s) == ((1.0, -2.0), 0.5, 4.0)
    assert s.camera_profile == "mavic-air-4x3"
    assert s.render == RenderOptions(0.7, 4.0, 1.5, 0, "sand")
    assert (s.seed, s.timeout_s, s.timeout_ns) == (12, 45.0, 45_000_000_000)
    assert isinstance(s.uav.start_m[0], float)


def test_every_render_option_is_a_scenario_key() -> None:
    lines = ["[render]"]
    for f in dataclasses.fields(RenderOptions):
        if f.name != "objects":  # the arrays of tables [[render.distractor]], [[render.shadow]]
            lines.append(f"{f.name} = {f.default!r}".replace("'", '"'))
    lines += ["distractor = []", "shadow = []"]
    assert parse_scenario("\n".join(lines)).render == RenderOptions()


def test_every_camera_profile_is_accepted() -> None:
    for name in PROFILES:
        assert parse_scenario(f'[camera]\nprofile = "{name}"').camera_profile == name


def test_with_seed_changes_only_the_seed() -> None:
    scenario = load_scenario("windy")
    assert scenario.with_seed(9) == dataclasses.replace(scenario, seed=9)
    with pytest.raises(
        ScenarioError, match=r"\[run\] seed: expected an integer in \[0, 2\*\*64\), found -1"
    ):
        scenario.with_seed(-1)
    with pytest.raises(ScenarioError, match=r"found 18446744073709551616"):
        scenario.with_seed(2**64)
    assert scenario.with_seed(2**64 - 1).seed == 2**64 - 1


BAD = [
    ("[foo]\nx = 1", "[foo]", "found unknown section [foo]"),
    ("[uav.extra]\nx = 1", "[uav] extra", "found unknown key 'extra'"),
    ("seed = 3", "seed", "expected one of the sections"),
    (
        "[platform]\nsped_mps = 1",
        "[platform] sped_mps",
        "expected one of the keys dwell_s, heading_deg",
    ),
    (
        '[platform]\nspeed_mps = "fast"',
        "[platform] speed_mps",
        "expected a number in [0, 15] m/s, found 'fast'",
    ),
    ("[platform]\nspeed_mps = -1", "[platform] speed_mps", "found -1"),
    ("[platform]\nspeed_mps = true", "[platform] speed_mps", "found True"),
    ("[platform]\nspeed_mps = nan", "[platform] speed_mps", "found nan"),
    ('[platform]\nmotion = "zigzag"', "[platform] motion", "'random_walk'"),
    ('[platform]\nmotion = "waypoints"', "[platform] waypoints_m", "at least one"),
    ("[platform]\nwaypoints_m = [[1, 2, 3]]", "[platform] waypoints_m", "[x, y] points"),
    ("[platform]\nradius_m = 0", "[platform] radius_m", "a number in [0.5, 2000] m"),
    ("[platform]\nturn_rate_dps = -3", "[platform] turn_rate_dps", "in [0, 360]"),
    ("[uav]\nstart_m = [1, 2, 0]", "[uav] start_m", "z in [0.1, 500] m"),
    ("[uav]\nstart_m = [1, 2]", "[uav] start_m", "3 numbers"),
    ("[uav]\ngimbal_pitch_deg = 10", "[uav] gimbal_pitch_deg", "in [-90, 0]"),
    ("[uav]\nspeed_mps = 0", "[uav] speed_mps", "in [0.05, 15] m/s"),
    ('[uav]\nyaw_deg = "north"', "[uav] yaw_deg", "a number"),
    ("uav = 3", "[uav]", "expected a table, found 3"),
    ("[wind]\nmean_mps = 3", "[wind] mean_mps", "2 numbers"),
    ("[wind]\ngust_mps = -1", "[wind] gust_mps", "found -1"),
    ('[camera]\nprofile = "gopro"', "[camera] profile", "'mavic-air-live'"),
    ("[render]\nbrightness = 5", "[render] brightness", "in [0.3, 2]"),
    ("[render]\nnoise_std = 51", "[render] noise_std", "in [0, 50]"),
    ("[render]\nblur_sigma = -1", "[render] blur_sigma", "in [0, 10]"),
    ("[render]\njpeg_quality = 85.5", "[render] jpeg_quality", "an integer in [0, 100]"),
    ("[render]\njpeg_quality = 101", "[render] jpeg_quality", "found 101"),
    ('[render]\nground = "snow"', "[render] ground", "'asphalt'"),
    ("[run]\nseed = -1", "[run] seed", "an integer in [0, 2**64)"),
    ("[run]\nseed = 1.5", "[run] seed", "found 1.5"),
    ("[run]\ntimeout_s = 0", "[run] timeout_s", "a number in [0.1, 3600] s"),
    ("name = 3", "name", "a non-empty string"),
    ("[run]\nseed = \ntimeout_s = 1", "line 2", "expected valid TOML"),
    ("[run]\nseed = ", "line 2, end of file", "expected valid TOML"),
    ("[uav]\n[uav]", "line 2", "expected valid TOML"),
]


@pytest.mark.parametrize(("text", "key", "detail"), BAD)
def test_a_bad_scenario_raises_one_line_naming_the_file_and_key(
    tmp_path: Path, text: str, key: str, detail: str
) -> None:
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    message = str(info.value)
    assert message.startswith(f"scenario {path}: {key}")
    assert detail in message
    assert "\n" not in message
    assert info.value.source == str(path)
    assert info.value.key.startswith(key)
    assert info.value.expected in message


def test_the_spec_example_message_is_exact(tmp_path: Path) -> None:
    path = write(tmp_path, '[platform]\nspeed_mps = "fast"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(str(path))
    assert (
        str(info.value)
        == f"scenario {path}: [platform] speed_mps: expected a number in [0, 15] m/s, found 'fast'"
    )
    assert (info.value.key, info.value.expected, info.value.found) == (
        "[platform] speed_mps",
        "a number in [0, 15] m/s",
        "fast",
    )


def test_a_missing_file_lists_the_builtins(tmp_path: Path) -> None:
    path = tmp_path / "nope.toml"
    with pytest.raises(ScenarioError, match="found no such file") as info:
        load_scenario(str(path))
    assert str(info.value).startswith(f"scenario {path}: expected a built-in scenario (")
    assert all(name in str(info.value) for name in REQUIRED)


def test_an_unknown_builtin_name_lists_the_builtins() -> None:
    with pytest.raises(ScenarioError) as info:
        load_scenario("nope")
    message = str(info.value)
    listed = ", ".join(builtin_scenarios())
    assert message.startswith(f"scenario nope: expected a built-in scenario ({listed})")
    assert "behind, behind-high-fast, beside, chase-circle" in listed
    assert message.endswith("found 'nope'")
    with pytest.raises(ScenarioError):
        builtin_scenario_path("nope")


def test_a_directory_or_non_utf8_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="not a file"):
        load_scenario(str(tmp_path) + "/")
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_scenario(str(write(tmp_path, b"name = '\xff'")))


def test_scenario_errors_are_sim_errors_and_hil_errors() -> None:
    assert issubclass(ScenarioError, SimError)
    assert issubclass(SimError, HilError)


# --- scene objects ([[render.distractor]], [[render.shadow]]) ------------------------

SCENE = """
[render]
ground = "red-clay"
warm_cast = 0.4

[[render.distractor]]
kind = "tarp"
at_m = [4.0, 2.5]
heading_deg = 30

[[render.distractor]]
kind = "car"
at_m = [-3, 1]
size_m = [4.2, 1.8]

[[render.shadow]]
polygon_m = [[1, -1], [3, -1], [3, 6], [1, 6]]
factor = 0.4

[[render.shadow]]
polygon_m = [[0, 0], [1, 0], [0, 1]]
"""


def test_scene_objects_are_read_in_world_coordinates_with_the_kinds_defaults() -> None:
    render = parse_scenario(SCENE).render
    assert (render.ground, render.warm_cast) == ("red-clay", 0.4)
    assert render.objects == (
        Distractor("tarp", 4.0, 2.5, 30.0, 3.0, 2.0),
        Distractor("car", -3.0, 1.0, 0.0, 4.2, 1.8),
        Shadow(((1.0, -1.0), (3.0, -1.0), (3.0, 6.0), (1.0, 6.0)), 0.4),
        Shadow(((0.0, 0.0), (1.0, 0.0), (0.0, 1.0)), 0.5),
    )
    # The renderer takes what the loader gives.
    Renderer(MAVIC_AIR_LIVE, render, seed=0)


@pytest.mark.parametrize(
    ("text", "key", "expected"),
    [
        ("[[render.distractor]]\nat_m = [1, 1]", "[render.distractor[0]] kind", "found no kind"),
        ('[[render.distractor]]\nkind = "car"', "[render.distractor[0]] at_m", "found no at_m"),
        (
            '[[render.distractor]]\nkind = "car"\nat_m = [0, 0]\n[[render.distractor]]\n'
            'kind = "boat"\nat_m = [0, 0]',
            "[render.distractor[1]] kind",
            "expected one of 'car', 'tarp', 'patch', found 'boat'",
        ),
        (
            '[[render.distractor]]\nkind = "car"\nat_m = [0, 0]\ncolour = "red"',
            "[render.distractor[0]] colour",
            "found unknown key 'colour'",
        ),
        ("[[render.shadow]]\nfactor = 0.5", "[render.shadow[0]] polygon_m", "found no polygon_m"),
        (
            "[[render.shadow]]\npolygon_m = [[0, 0], [1, 1], [1, 0], [0, 1]]",
            "[render.shadow[0]] polygon_m",
            "expected a convex polygon of 3 to 64 [east, north] points",
        ),
        ("[render]\ndistractor = 3", "[render] distractor", "an array of at most 64 tables"),
        ("[render]\nshadow = [1]", "[render] shadow", "[[render.shadow]]"),
        ('[render.distractor]\nkind = "car"', "[render] distractor", "an array of at most 64"),
        ('[render]\nground = "snow"', "[render] ground", "'red-clay'"),
    ],
)
def test_a_bad_scene_object_is_one_line_naming_its_table_and_key(text, key, expected) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text, "o.toml")
    message = str(info.value)
    assert message.startswith(f"scenario o.toml: {key}: "), message
    assert expected in message
    assert "\n" not in message


def test_the_colour_fooling_builtins_have_their_promised_character() -> None:
    distractor = load_scenario("distractor")
    kinds = sorted(o.kind for o in distractor.render.objects if isinstance(o, Distractor))
    assert kinds == ["car", "tarp"]
    # Beside the platform's path (y = 0), not under it: the platform never covers them.
    for o in distractor.render.objects:
        assert isinstance(o, Distractor)
        assert abs(o.y) > 1.0
    assert load_scenario("red-ground").render.ground == "red-clay"
    low_sun = load_scenario("low-sun").render
    assert low_sun.brightness == pytest.approx(0.55)
    assert low_sun.warm_cast > 0
    assert any(isinstance(o, Shadow) for o in low_sun.objects)
    assert load_scenario("jpeg-strong").render.jpeg_quality == 15
