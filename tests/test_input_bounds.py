"""Bounds on every input (issue 12): the documented ranges, the TOML limits, the issue's cases.

Every case the issue found (a traceback or a hang) is here first as it was reported,
then as the one-line error it now is. The mutated files are in
tests/test_input_bounds_fuzz.py.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hil.cli import main as hil_main
from hil.core.camera import MAVIC_AIR_LIVE
from hil.errors import SourceError
from hil.learn.compress_config import (
    COMPRESS_BOUNDS,
    CompressConfigError,
    parse_compress_config,
)
from hil.learn.config import TRAIN_BOUNDS, TrainConfigError, parse_train_config
from hil.learn.detection_config import (
    DEFAULT_DETECTION_MODEL_PATH,
    DETECTION_TABLE_BOUNDS,
    DetectionConfigError,
    parse_detection_model,
)
from hil.learn.latency_random import LATENCY_RANDOM_BOUNDS
from hil.policy.errors import PolicyFileError
from hil.policy.onnx_sidecar import parse_sidecar
from hil.policy.policyfile import read_policy_file
from hil.report.errors import SuiteError
from hil.report.suite_file import SUITE_BOUNDS, parse_suite
from hil.results.tolerances import TOLERANCE_BOUNDS
from hil.sim.errors import RenderError, ScenarioError
from hil.sim.render import PlatformPose, Renderer
from hil.sim.render_options import RenderOptions
from hil.sim.scenario import SCENARIO_BOUNDS, builtin_scenarios, load_scenario, parse_scenario
from hil.tomlfile import MAX_TOML_BYTES, MAX_TOML_DEPTH, parse_toml
from hil.tomltable import SEED, Bound, bounds_table, shown
from hil.up.errors import LaunchError
from hil.up.launch import LAUNCH_BOUNDS, parse_launch

from .input_mutations import ISSUE_CASES, out_of_bounds

ROOT = Path(__file__).resolve().parent.parent
POLICY = ROOT / "fixtures" / "policy" / "ppo.npz"


class DemoError(SourceError):
    kind = "demo"


def one_line_error(code: int, err: str, *fragments: str) -> str:
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


# --- the issue's cases ---------------------------------------------------------------

#: What each case's message must say: the key (or the limit), the range and the value.
ISSUE_WORDS: dict[str, tuple[str, ...]] = {
    "timeout_s = 1e300": ("[run] timeout_s", "[0.1, 3600] s", "found 1e+300"),
    "UAV start x = 1e300": ("[uav] start_m", "x, y in [-2000, 2000] m", "found [1e+300, 0.0, 6.0]"),
    "UAV start x = 2**70": ("[uav] start_m", "[-2000, 2000] m", f"found [{2**70}, 0.0, 6.0]"),
    "wind = 1e300": ("[wind] mean_mps", "in [-20, 20] m/s", "found [1e+300, 0.0]"),
    "wind = 2**70": ("[wind] mean_mps", "in [-20, 20] m/s", f"found [{2**70}, 0.0]"),
    "a 5000-digit integer": ("line 2", "at most 308 digits", "an integer of 5000 digits"),
    "arrays nested 20000 deep": ("nested at most 64 deep", "deeper nesting"),
    "tables nested 20000 deep": ("nested at most 64 deep", "deeper nesting"),
    "altitude 1e9, timeout_s 1e9": ("[uav] start_m", "z in [0.1, 500] m", "1000000000.0]"),
    "platform speed 1e6, timeout_s 1e9": ("[platform] speed_mps", "[0, 15] m/s", "1000000.0"),
    "yaw 1e308": ("[uav] yaw_deg", "[-360, 360] deg", "found 1e+308"),
    "radius 1e-300": ("[platform] radius_m", "[0.5, 2000] m", "found 1e-300"),
    "timeout_s = 1e-300": ("[run] timeout_s", "[0.1, 3600] s", "found 1e-300"),
    "a file over 1 MiB": ("at most 1 MiB", f"found {len(ISSUE_CASES['a file over 1 MiB'])} bytes"),
}


def test_every_issue_case_has_its_words() -> None:
    assert set(ISSUE_WORDS) == set(ISSUE_CASES)


@pytest.mark.parametrize("case", sorted(ISSUE_CASES))
def test_each_issue_case_is_one_line_naming_file_key_range_and_value(case: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(ISSUE_CASES[case], "bad.toml")
    message = str(info.value)
    assert message.startswith("scenario bad.toml: ")
    assert "\n" not in message
    for words in ISSUE_WORDS[case]:
        assert words in message, message


@pytest.mark.parametrize(
    "case", ["timeout_s = 1e300", "a 5000-digit integer", "tables nested 20000 deep"]
)
def test_hil_land_says_one_line_and_exits_2(case: str, tmp_path: Path, capsys: Any) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(ISSUE_CASES[case])
    code = hil_main(["land", "--scenario", str(path), "--json"])
    out, err = capsys.readouterr()
    assert out == ""
    one_line_error(code, err, f"scenario {path}: ", *ISSUE_WORDS[case][:1])


def test_a_timeout_of_1e300_given_in_code_is_an_error_not_an_overflow() -> None:
    # The issue's traceback: round(1e300 * 1e9) in Scenario.timeout_ns.
    scenario = dataclasses.replace(load_scenario("static"), timeout_s=1e300)
    with pytest.raises(
        ScenarioError, match=r"\[run\] timeout_s: expected a number in \[0.1, 3600\]"
    ):
        _ = scenario.timeout_ns
    assert dataclasses.replace(scenario, timeout_s=3600.0).timeout_ns == 3600 * 10**9


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    return Renderer(MAVIC_AIR_LIVE, RenderOptions(), 0)


@pytest.mark.parametrize(
    ("position", "platform", "field"),
    [
        ((1e300, 0.0, 6.0), PlatformPose(0.0, 0.0, 0.0), "camera_position"),
        ((float(2**70), 0.0, 6.0), PlatformPose(0.0, 0.0, 0.0), "camera_position"),
        ((0.0, 0.0, math.nan), PlatformPose(0.0, 0.0, 0.0), "camera_position"),
        ((0.0, 0.0, 6.0), PlatformPose(1e300, 0.0, 0.0), "platform"),
        ((0.0, 0.0, 6.0), PlatformPose(0.0, 0.0, math.inf), "platform.heading_deg"),
    ],
)
def test_the_renderer_refuses_what_it_cannot_draw(
    renderer: Renderer, position: tuple[float, float, float], platform: PlatformPose, field: str
) -> None:
    # The issue's tracebacks: LinAlgError / OverflowError in hil/sim/render.py.
    with pytest.raises(RenderError) as info:
        renderer.render(position, 0.0, -60.0, platform, np.random.default_rng(0))
    assert info.value.field == field
    far = PlatformPose(1e6, 0.0, 0.0)
    frame = renderer.render((1e6, 0.0, 500.0), 1e308, -60.0, far, np.random.default_rng(0))
    assert frame.shape == (MAVIC_AIR_LIVE.height, MAVIC_AIR_LIVE.width, 3)


# --- the scenario bounds -------------------------------------------------------------


def test_every_builtin_is_within_the_bounds() -> None:
    for name in builtin_scenarios():
        assert out_of_bounds(load_scenario(name)) == [], name


#: One-word keys of a plain section (a ``[render.distractor]`` key is in a table of an
#: array: test_scene_object_bounds_name_the_table_key_range_and_value).
SCALARS = [
    k for k in SCENARIO_BOUNDS if len(k.split("] ")[1].split()) == 1 and "." not in k.split("]")[0]
]


def _scenario_with(key: str, value: object) -> str:
    section, name = key[1:].split("] ")
    shown_value = repr(value) if not isinstance(value, float) or math.isfinite(value) else "nan"
    return f"[{section}]\n{name} = {shown_value}\n"


def _inside(bound: Bound) -> list[float]:
    lo = bound.lo + 1 if bound.integer else math.nextafter(bound.lo, bound.hi)
    hi = bound.hi - 1 if bound.integer else math.nextafter(bound.hi, bound.lo)
    return [lo if bound.lo_open else bound.lo, hi if bound.hi_open else bound.hi]


def _outside(bound: Bound) -> list[float]:
    step = 1 if bound.integer else 1e-9 * max(1.0, abs(bound.hi - bound.lo))
    lo = bound.lo if bound.lo_open else bound.lo - step
    hi = bound.hi if bound.hi_open else bound.hi + step
    return [lo, hi]


@pytest.mark.parametrize("key", SCALARS)
def test_each_bound_takes_its_ends_and_refuses_past_them_naming_key_range_and_value(
    key: str,
) -> None:
    bound = SCENARIO_BOUNDS[key]
    section, name = key[1:].split("] ")
    for value in _inside(bound):
        scenario = parse_scenario(_scenario_with(key, value))
        where = scenario if section == "run" else getattr(scenario, section)
        assert getattr(where, name) == value
    for value in _outside(bound):
        with pytest.raises(ScenarioError) as info:
            parse_scenario(_scenario_with(key, value), "b.toml")
        assert str(info.value) == (
            f"scenario b.toml: {key}: expected {bound.expected}, found {shown(value)}"
        )
        assert bound.interval in str(info.value)
        assert not bound.unit or str(info.value).split(", found")[0].endswith(bound.unit)


#: A scene object table whose one key is set, for each bound of a ``[[render.*]]`` key.
_OBJECT_TABLES: dict[str, Callable[[Any], str]] = {
    "[render.distractor] at_m east, north": lambda v: f'kind = "tarp"\nat_m = [{v!r}, 0.0]',
    "[render.distractor] heading_deg": lambda v: (
        f'kind = "car"\nat_m = [1, 1]\nheading_deg = {v!r}'
    ),
    "[render.distractor] size_m length, width": (
        lambda v: f'kind = "patch"\nat_m = [1, 1]\nsize_m = [1.0, {v!r}]'
    ),
    "[render.shadow] polygon_m east, north": lambda v: f"polygon_m = [[{v!r}, 0], [1, 1], [1, -1]]",
    "[render.shadow] factor": lambda v: f"polygon_m = [[0, 0], [1, 0], [0, 1]]\nfactor = {v!r}",
}


@pytest.mark.parametrize("key", sorted(_OBJECT_TABLES))
def test_scene_object_bounds_name_the_table_key_range_and_value(key: str) -> None:
    bound = SCENARIO_BOUNDS[key]
    section, name = key[1:].split("] ")
    name = name.split()[0]
    header = f"[[{section}]]\n"
    for value in _inside(bound):
        parse_scenario(header + _OBJECT_TABLES[key](value))
    for value in _outside(bound):
        text = "[[render.shadow]]\npolygon_m = [[0, 0], [1, 0], [0, 1]]\n"  # one before it
        if section == "render.shadow":
            text += header + _OBJECT_TABLES[key](value)
            where = f"[{section}[1]] {name}"
        else:
            text = header + _OBJECT_TABLES[key](value)
            where = f"[{section}[0]] {name}"
        with pytest.raises(ScenarioError) as info:
            parse_scenario(text, "b.toml")
        message = str(info.value)
        assert message.startswith(f"scenario b.toml: {where}: expected "), message
        assert bound.interval in message
    for count_key, table in (
        ("[render] distractor count", '[[render.distractor]]\nkind = "car"\nat_m = [1, 1]\n'),
        ("[render] shadow count", "[[render.shadow]]\npolygon_m = [[0, 0], [1, 0], [0, 1]]\n"),
    ):
        most = int(SCENARIO_BOUNDS[count_key].hi)
        assert len(parse_scenario(table * most).render.objects) == most
        with pytest.raises(
            ScenarioError, match=rf"\[render\] \w+: expected an array of at most {most}"
        ):
            parse_scenario(table * (most + 1))
    corners = SCENARIO_BOUNDS["[render.shadow] polygon_m count"]
    ring = ", ".join(
        f"[{math.cos(k / 10):.6f}, {math.sin(k / 10):.6f}]" for k in range(int(corners.hi) + 1)
    )
    with pytest.raises(ScenarioError, match=r"polygon_m: expected a convex polygon of 3 to 64"):
        parse_scenario(f"[[render.shadow]]\npolygon_m = [{ring}]")


def test_the_vectors_check_each_component() -> None:
    assert parse_scenario("[uav]\nstart_m = [-2000, 2000, 500]").uav.start_m == (-2e3, 2e3, 500.0)
    for start in ("[2001, 0, 6]", "[0, 0, 501]", "[0, 0, 0.05]", "[0, 0, nan]", "[0, 0]"):
        with pytest.raises(ScenarioError, match=r"\[uav\] start_m: expected a list of 3"):
            parse_scenario(f"[uav]\nstart_m = {start}")
    with pytest.raises(ScenarioError, match=r"\[wind\] mean_mps: .*\[-20, 20\] m/s"):
        parse_scenario("[wind]\nmean_mps = [0, 20.5]")
    many = "[platform]\nmotion = 'waypoints'\nwaypoints_m = [" + "[1, 1], " * 1001 + "]"
    with pytest.raises(ScenarioError, match="at most 1000"):
        parse_scenario(many)
    with pytest.raises(ScenarioError, match=r"waypoints_m: .*\[-2000, 2000\] m"):
        parse_scenario("[platform]\nmotion = 'waypoints'\nwaypoints_m = [[1e4, 0]]")


def test_with_seed_takes_64_bits() -> None:
    scenario = load_scenario("static")
    assert scenario.with_seed(2**64 - 1).seed == 2**64 - 1
    for seed in (2**64, -1, 2**70):
        with pytest.raises(
            ScenarioError, match=r"\[run\] seed: expected an integer in \[0, 2\*\*64\)"
        ):
            scenario.with_seed(seed)


# --- the TOML limits, in every loader ------------------------------------------------

LIMITS: dict[str, tuple[str, str]] = {
    "5000 digits": ("x = " + "9" * 5000 + "\n", "an integer of 5000 digits"),
    "hex past 10**308": ("x = 0x" + "f" * 400 + "\n", "an integer of 1600 bits"),
    "arrays 20000 deep": ("x = " + "[" * 20000 + "]" * 20000 + "\n", "deeper nesting"),
    "inline tables 5000 deep": ("x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n", "deeper"),
    "tables 20000 deep": ("[" + ".".join(["a"] * 20000) + "]\n", "in the dotted key at line 1"),
    # tomllib takes quadratic time over a dotted key: this one would take minutes.
    "a dotted key of 1 MB": ("[" + ".".join(["a"] * 500_000) + "]\n", "in the dotted key"),
    "tables 65 deep": ("[" + ".".join(["a"] * 65) + "]\n", "deeper nesting at [a.a] a"),
    "over 1 MiB": ("# " + "x" * MAX_TOML_BYTES + "\n", f"found {MAX_TOML_BYTES + 3} bytes"),
}
LOADERS: dict[str, tuple[Callable[[str, str], object], type[SourceError]]] = {
    "scenario": (parse_scenario, ScenarioError),
    "suite": (parse_suite, SuiteError),
    "launch": (parse_launch, LaunchError),
    "training config": (parse_train_config, TrainConfigError),
    "compression config": (parse_compress_config, CompressConfigError),
    "detection model": (parse_detection_model, DetectionConfigError),
    "ONNX sidecar": (parse_sidecar, PolicyFileError),
}


@pytest.mark.parametrize("limit", sorted(LIMITS))
@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_every_loader_ends_a_toml_limit_in_its_one_line_error(loader: str, limit: str) -> None:
    parse, error = LOADERS[loader]
    text, found = LIMITS[limit]
    with pytest.raises(error) as info:
        parse(text, "f.toml")
    message = str(info.value)
    assert "\n" not in message
    assert " f.toml: " in message
    assert found in message, message


def test_the_depth_limit_is_64_and_nothing_escapes_past_it() -> None:
    def nested(depth: int) -> str:
        return "x = " + "[" * depth + "]" * depth  # depth tables and arrays below the root

    assert parse_toml(nested(MAX_TOML_DEPTH), "f", DemoError)
    with pytest.raises(DemoError, match="nested at most 64 deep"):
        parse_toml(nested(MAX_TOML_DEPTH + 1), "f", DemoError)
    table = "[" + ".".join(["a"] * MAX_TOML_DEPTH) + "]\n"
    assert parse_toml(table, "f", DemoError)
    with pytest.raises(DemoError, match="deeper nesting"):
        parse_toml("[" + ".".join(["a"] * (MAX_TOML_DEPTH + 1)) + "]\n", "f", DemoError)


def test_a_308_digit_integer_is_read_and_a_309_digit_one_refused() -> None:
    assert parse_toml("x = " + "9" * 308, "f", DemoError)["x"] == 10**308 - 1
    with pytest.raises(DemoError, match=r"f: x: expected integers of at most 308 digits"):
        parse_toml("x = " + "1" + "0" * 308, "f", DemoError)


def test_a_file_over_1_mib_is_refused_without_being_read_whole(tmp_path: Path) -> None:
    path = tmp_path / "big.toml"
    with path.open("wb") as fh:
        fh.truncate(64 * MAX_TOML_BYTES)  # sparse: 64 MiB of zeros
    with pytest.raises(ScenarioError, match="found more than 1048576 bytes"):
        load_scenario(str(path))


# --- the other files' bounds ---------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[run]\ntimeout_s = 1e300\n", "[run] timeout_s: expected a number in [1, 3600] s"),
        (
            "[run]\nready_timeout_s = 1e-300\n",
            "[run] ready_timeout_s: expected a number in [1, 600] s",
        ),
        ("[run]\ngrace_s = inf\n", "[run] grace_s: expected a number in [0.1, 60] s"),
        (f"[run]\nseed = {2**64}\n", "[run] seed: expected an integer in [0, 2**64)"),
        (
            f"[nodes.dji_bridge]\nstate_hz = {2**70}\n",
            "state_hz: expected an integer in [1, 1000] Hz",
        ),
        (
            "[nodes.dji_bridge]\nresend_hz = 3\n",
            "resend_hz: expected 0 (off) or a number in [5, 25]",
        ),
        (
            "[nodes.virtual_camera]\nrate = 0\n",
            "rate: expected a number in [0.001, 100] x real time",
        ),
        ("[nodes.jetson_runner]\nfps = 0\n", "fps: expected an integer in [1, 1000] Hz"),
    ],
)
def test_a_launch_value_out_of_range_is_one_line(text: str, words: str) -> None:
    with pytest.raises(LaunchError) as info:
        parse_launch(text, "l.toml")
    assert words in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["up", "--scenario", "static", "--timeout", "1e300"],
            "--timeout: expected a number in [1, 3600] s",
        ),
        (["up", "--scenario", "static", "--timeout", "nan"], "--timeout"),
        (
            ["up", "--scenario", "static", "--seed", str(2**64)],
            "--seed: expected an integer in [0, 2**64)",
        ),
        (
            ["land", "--scenario", "static", "--seed", str(2**64)],
            "--seed: expected an integer in [0, 2**64)",
        ),
        (["land", "--scenario", "static", "--seed", "9" * 5000], "--seed"),
        (
            ["train", "-o", "p.npz", "--seed", str(2**64)],
            "--seed: expected an integer in [0, 2**64)",
        ),
        (["train", "-o", "p.npz", "--steps", str(10**11)], "--steps: expected an integer in [1, "),
        (["compress", "p.npz", "-o", "q.npz", "--seed", str(2**70)], "--seed: expected an integer"),
    ],
)
def test_command_line_timeouts_and_seeds_are_bounded(
    capsys: Any, argv: list[str], words: str
) -> None:
    code = hil_main(argv)
    one_line_error(code, capsys.readouterr().err, words)


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('scenarios = ["static"]\nseeds = 10001\n', "seeds: expected a count in [1, 10000]"),
        (f'scenarios = ["static"]\nseeds = [{2**64}]\n', "integers in [0, 2**64)"),
        ('scenarios = ["static"]\n[tolerances]\nmax_time_increase_s = 1e300\n', "[0, 3600] s"),
        (
            'scenarios = ["static"]\n[tolerances]\nmax_new_errors = 1e300\n',
            "an integer in [0, 1000000]",
        ),
    ],
)
def test_a_suite_value_out_of_range_is_one_line(text: str, words: str) -> None:
    with pytest.raises(SuiteError) as info:
        parse_suite(text, "s.toml")
    assert words in str(info.value)


@pytest.mark.parametrize(
    ("parse", "error", "text", "words"),
    [
        (
            parse_train_config,
            TrainConfigError,
            f"[train]\nseed = {2**64}\n",
            "an integer in [0, 2**64)",
        ),
        (
            parse_train_config,
            TrainConfigError,
            "[train]\ntotal_steps = 1e300\n",
            "[1, 10000000000] steps",
        ),
        (parse_train_config, TrainConfigError, "[env]\nspeed_mps = 16\n", "(0, 15] m/s"),
        (
            parse_train_config,
            TrainConfigError,
            "[env.pipeline]\ncommand_latency_ms = 1e300\n",
            "[env.pipeline] command_latency_ms: expected a number in [0, 10000] ms",
        ),
        (parse_compress_config, CompressConfigError, f"[compress]\nseed = {2**64}\n", "[0, 2**64)"),
        (
            parse_compress_config,
            CompressConfigError,
            f"[compress]\nseeds = [{2**70}]\n",
            "[0, 2**64)",
        ),
        (parse_compress_config, CompressConfigError, "[compress]\ntarget_bytes = 1e300\n", "bytes"),
    ],
)
def test_a_training_or_compression_value_out_of_range_is_one_line(
    parse: Callable[[str, str], object], error: type[SourceError], text: str, words: str
) -> None:
    with pytest.raises(error) as info:
        parse(text, "c.toml")
    assert words in str(info.value)
    assert parse_train_config(f"[train]\nseed = {2**64 - 1}\n").seed == 2**64 - 1


def test_a_detection_table_out_of_range_is_one_line() -> None:
    good = DEFAULT_DETECTION_MODEL_PATH.read_text()
    assert parse_detection_model(good)
    heights = next(line for line in good.splitlines() if line.startswith("miss_heights_m"))
    bad = good.replace(heights, "miss_heights_m = [1.5, 1e9]")
    with pytest.raises(
        DetectionConfigError, match=r"miss_heights_m: expected a list of numbers in \[0, 500\] m"
    ):
        parse_detection_model(bad, "d.toml")


# --- policy files --------------------------------------------------------------------


def _policy(tmp_path: Path, **edit: Any) -> Path:
    with np.load(POLICY, allow_pickle=False) as npz:
        arrays = {name: npz[name] for name in npz.files}
    meta = json.loads(str(arrays["meta"]))
    if "meta" in edit:
        value = edit.pop("meta")
        arrays["meta"] = np.array(
            value if isinstance(value, str) else json.dumps({**meta, **value})
        )
    path = tmp_path / "p.npz"
    np.savez(path, **{**arrays, **edit})
    return path


@pytest.mark.parametrize(
    ("edit", "words"),
    [
        ({"version": np.array("x")}, "version: expected 1 or 2, found 'x'"),
        ({"version": np.array(math.nan)}, "version: expected 1 or 2, found nan"),
        (
            {"meta": {"observation": ["paper"]}},
            "meta.observation: expected paper or extended, found ['paper']",
        ),
        ({"meta": {"name": ["a"]}}, "meta.name: expected a string, found ['a']"),
        (
            {"meta": '{"observation": "paper", "x": ' + "[" * 100000 + "]" * 100000 + "}"},
            "meta: expected a JSON object",
        ),
    ],
)
def test_bad_policy_metadata_is_one_line_and_exit_2(
    tmp_path: Path, capsys: Any, edit: dict[str, Any], words: str
) -> None:
    path = _policy(tmp_path, **edit)
    with pytest.raises(PolicyFileError) as info:
        read_policy_file(path)
    assert words in str(info.value)
    code = hil_main(["land", "--scenario", "static", "--policy", str(path)])
    one_line_error(code, capsys.readouterr().err, f"policy file {path}: ", words)


# --- the docs ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("doc", "bounds"),
    [
        ("README.md", SCENARIO_BOUNDS),
        ("docs/suites.md", SUITE_BOUNDS),
        ("docs/suites.md", TOLERANCE_BOUNDS),
        ("docs/nodes.md", LAUNCH_BOUNDS),
        ("docs/learning.md", TRAIN_BOUNDS),
        ("docs/learning.md", COMPRESS_BOUNDS),
        ("docs/learning.md", DETECTION_TABLE_BOUNDS),
        ("docs/learning.md", LATENCY_RANDOM_BOUNDS),
    ],
)
def test_each_bounds_table_is_in_its_docs_page(doc: str, bounds: dict[str, Bound]) -> None:
    assert bounds_table(bounds) in (ROOT / doc).read_text(encoding="utf-8")


# --- the pieces ----------------------------------------------------------------------


def test_a_bound_says_its_interval_and_unit() -> None:
    assert Bound(0.1, 500.0, "m").expected == "a number in [0.1, 500] m"
    assert SEED.expected == "an integer in [0, 2**64)"
    assert Bound(0.0, 1.0, lo_open=True, hi_open=True).interval == "(0, 1)"
    assert not Bound(0, 10, integer=True).contains(1.0)
    assert not Bound(0.0, 10.0).contains(True)
    assert not Bound(-1e300, 1e300).contains(10**400)  # no overflow
    assert Bound(0.0, 10.0).check(3) == 3.0


def test_a_long_value_is_shown_cut() -> None:
    assert shown(1.5) == "1.5"
    assert len(shown(10**4000)) < 60
    assert shown(2**5000) == "an integer of 5001 bits"
    assert len(shown("x" * 10000)) < 100
    assert len(shown(list(range(10000)))) < 100
