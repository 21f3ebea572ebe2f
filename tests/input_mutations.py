"""Mutated scenario files: the built-ins with extreme, wrong, missing, extra and deep values.

Shared by the property tests (tests/test_input_bounds_fuzz.py, where hypothesis makes
the choices and shrinks them) and tools/fuzz_inputs.py (a seeded `random.Random`).
`mutate` takes a *chooser*, ``choose(options) -> one of them``, so both drive the
same mutations. `CLI_CASES` are issue 34's bad command lines, for
tests/test_input_bounds_cli.py and the fuzz tool alike.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil.sim.scenario import SCENARIO_BOUNDS, Scenario, builtin_scenario_path
from hil.sim.scenario_file import SECTIONS
from hil.sim.scene_objects import Distractor, Shadow

__all__ = [
    "CLIP_TIMEOUT_S",
    "CLI_CASES",
    "EXTREMES",
    "ISSUE_CASES",
    "NINES",
    "Raw",
    "builtin_doc",
    "clip_timeout",
    "mutate",
    "out_of_bounds",
    "to_toml",
]

Choose = Callable[[Sequence[Any]], Any]

#: The timeout a mutated scenario is flown with, at most (a run stays short).
CLIP_TIMEOUT_S = 1.5


@dataclass(frozen=True)
class Raw:
    """TOML text put in a document as it is (what the serializer cannot write)."""

    text: str


NAN, INF = math.nan, math.inf
#: Values that a key may be set to: extreme numbers, near-bound numbers, wrong types.
EXTREMES: tuple[Any, ...] = (
    NAN,
    INF,
    -INF,
    0,
    -0.0,
    1e-300,
    -1e-300,
    1e300,
    -1e300,
    1e308,
    2**53 + 1,
    2**63,
    2**64,
    2**70,
    -(2**70),
    10**300,
    -1,
    0.5,
    501,
    3601,
    1e9,
    "x",
    "",
    True,
    [],
    [1.0, 2.0],
    [NAN, NAN, NAN],
    [1e300, 0.0, 6.0],
    {"k": 1},
    Raw("9" * 5000),
    Raw("0x" + "f" * 400),
)
#: How deep a replaced value nests: fine, at the limit, just past it, far past it.
DEPTHS = (2, 63, 64, 65, 500, 20000)

#: The issue's cases (issue 12, "Tracebacks instead of errors" and "Hangs"), as files.
ISSUE_CASES: dict[str, str] = {
    "timeout_s = 1e300": "[run]\ntimeout_s = 1e300\n",
    "UAV start x = 1e300": "[uav]\nstart_m = [1e300, 0.0, 6.0]\n[run]\ntimeout_s = 2\n",
    "UAV start x = 2**70": f"[uav]\nstart_m = [{2**70}, 0.0, 6.0]\n[run]\ntimeout_s = 2\n",
    "wind = 1e300": "[wind]\nmean_mps = [1e300, 0.0]\n[run]\ntimeout_s = 2\n",
    "wind = 2**70": f"[wind]\nmean_mps = [{2**70}, 0.0]\n[run]\ntimeout_s = 2\n",
    "a 5000-digit integer": "[run]\nseed = " + "9" * 5000 + "\n",
    "arrays nested 20000 deep": "x = " + "[" * 20000 + "]" * 20000 + "\n",
    "tables nested 20000 deep": "[" + ".".join(["a"] * 20000) + "]\n",
    "altitude 1e9, timeout_s 1e9": "[uav]\nstart_m = [-5.0, 0.0, 1e9]\n[run]\ntimeout_s = 1e9\n",
    "platform speed 1e6, timeout_s 1e9": (
        '[platform]\nmotion = "linear"\nspeed_mps = 1e6\n[run]\ntimeout_s = 1e9\n'
    ),
    "yaw 1e308": "[uav]\nyaw_deg = 1e308\n",
    "radius 1e-300": '[platform]\nmotion = "circle"\nradius_m = 1e-300\n',
    "timeout_s = 1e-300": "[run]\ntimeout_s = 1e-300\n",
    "a file over 1 MiB": "# " + "x" * (1 << 20) + "\n",
}


def builtin_doc(name: str) -> dict[str, Any]:
    """A built-in scenario, parsed."""
    return tomllib.loads(builtin_scenario_path(name).read_text(encoding="utf-8"))


# --- writing TOML --------------------------------------------------------------------


def _value(value: Any) -> str:
    if isinstance(value, Raw):
        return value.text
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string of printable text is a TOML string
    if isinstance(value, list):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def to_toml(doc: dict[str, Any]) -> str:
    """A document as TOML: its scalars first, then one ``[table]`` per table."""
    lines = [f"{json.dumps(k)} = {_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    for key, table in doc.items():
        if isinstance(table, dict):
            lines.append(f"[{json.dumps(key)}]")
            lines += [f"{json.dumps(k)} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


# --- mutations -----------------------------------------------------------------------

#: The keys of each section, as the loader knows them (and the top level's).
_SECTIONS: dict[str, tuple[str, ...]] = {name: tuple(keys) for name, keys in SECTIONS.items()}
_TOP = ("name", "description")


def _nested(depth: int, kind: str) -> Raw:
    if kind == "array":
        return Raw("[" * depth + "]" * depth)
    return Raw("{a = " * depth + "1" + "}" * depth)


def _set(doc: dict[str, Any], section: str, key: str, value: Any) -> None:
    table = doc.setdefault(section, {})
    if isinstance(table, dict):
        table[key] = value


def _edge(doc: dict[str, Any], choose: Choose) -> None:
    """Set a value to one end of its bound (just inside an open end): valid, extreme."""
    name = choose(tuple(SCENARIO_BOUNDS))
    bound = SCENARIO_BOUNDS[name]
    low = choose((True, False))
    value: Any = bound.lo if low else bound.hi
    if bound.lo_open if low else bound.hi_open:
        toward = bound.hi if low else bound.lo
        value = value + (1 if low else -1) if bound.integer else math.nextafter(value, toward)
    value = int(value) if bound.integer else float(value)
    section, key = name[1:].split("] ")
    uav = doc.get("uav") if isinstance(doc.get("uav"), dict) else {}
    start = uav.get("start_m", [-5.0, 0.0, 6.0])
    start = start if isinstance(start, list) and len(start) == 3 else [-5.0, 0.0, 6.0]
    if key == "start_m x, y":
        _set(doc, "uav", "start_m", [value, choose((value, 0.0)), start[2]])
    elif key == "start_m z":
        _set(doc, "uav", "start_m", [start[0], start[1], value])
    elif key == "start_velocity_mps east, north":
        _set(doc, "uav", "start_velocity_mps", [value, choose((value, 0.0)), 0.0])
    elif key == "start_velocity_mps up":
        _set(doc, "uav", "start_velocity_mps", [0.0, 0.0, value])
    elif key == "waypoints_m x, y":
        _set(doc, "platform", "waypoints_m", [[value, choose((value, 0.0))]])
        _set(doc, "platform", "motion", "waypoints")
    elif key == "waypoints_m count":
        _set(doc, "platform", "waypoints_m", [[1.0, 1.0]] * value)
        _set(doc, "platform", "motion", "waypoints")
    elif key == "path_m t":
        times = [value, value + 1.0] if low else [value - 1.0, value]
        _set(doc, "platform", "path_m", [[times[0], 0.0, 0.0], [times[1], 1.0, 1.0]])
        _set(doc, "platform", "motion", "path")
    elif key == "path_m x, y":
        _set(doc, "platform", "path_m", [[0.0, value, choose((value, 0.0))], [1.0, 0.0, 0.0]])
        _set(doc, "platform", "motion", "path")
    elif key == "path_m count":
        _set(doc, "platform", "path_m", [[float(i), 0.0, 0.0] for i in range(value)])
        _set(doc, "platform", "motion", "path")
    elif key == "mean_mps east, north":
        _set(doc, "wind", "mean_mps", [value, choose((value, 0.0))])
    elif key == "latency_ms mean, sd, samples":
        name = choose(("camera_latency_ms", "process_latency_ms", "command_latency_ms"))
        _set(doc, "pipeline", name, value)
    elif key == "latency_ms samples count":
        _set(doc, "pipeline", "process_latency_ms", {"dist": "empirical", "samples": [1.0] * value})
    elif section.startswith("render.") or key in ("distractor count", "shadow count"):
        _edge_object(doc, section, key, value, choose)
    else:
        _set(doc, section, key, value)


#: A valid shadow triangle, and a distractor.
_TRIANGLE = [[1.0, 1.0], [3.0, 1.0], [3.0, 4.0]]
_TARP = {"kind": "tarp", "at_m": [4.0, 2.0]}


def _edge_object(doc: dict[str, Any], section: str, key: str, value: Any, choose: Choose) -> None:
    """`_edge` of a scene object's bound: one ``[[render.*]]`` table at the edge."""
    if key == "distractor count":
        _set(doc, "render", "distractor", [dict(_TARP)] * value)
    elif key == "shadow count":
        _set(doc, "render", "shadow", [{"polygon_m": _TRIANGLE}] * value)
    elif section == "render.distractor":
        table: dict[str, Any] = dict(_TARP, kind=choose(("car", "tarp", "patch")))
        name = key.split()[0]
        table[name] = [value, choose((value, 1.0))] if " " in key else value  # a pair
        _set(doc, "render", "distractor", [table])
    elif key == "polygon_m east, north":
        other = choose((value, 0.0))
        _set(doc, "render", "shadow", [{"polygon_m": [[value, other], [1.0, 1.0], [1.0, -1.0]]}])
    elif key == "polygon_m count":
        ring = [
            [
                round(math.cos(2 * math.pi * k / value), 9),
                round(math.sin(2 * math.pi * k / value), 9),
            ]
            for k in range(value)
        ]
        _set(doc, "render", "shadow", [{"polygon_m": ring}])
    else:
        _set(doc, "render", "shadow", [{"polygon_m": _TRIANGLE, key: value}])


def _one(doc: dict[str, Any], choose: Choose) -> str | None:
    """Apply one mutation to ``doc`` in place; return raw text to append, if any."""
    op = choose(
        ("edge", "edge", "extreme", "component", "drop", "extra", "deep", "wrong_section", "raw")
    )
    section = choose(tuple(_SECTIONS))
    key = choose(_SECTIONS[section])
    if op == "edge":
        _edge(doc, choose)
    elif op == "extreme":
        _set(doc, section, key, copy.deepcopy(choose(EXTREMES)))
    elif op == "component":
        vector = choose(("start_m", "mean_mps", "waypoints_m"))
        where = "uav" if vector == "start_m" else "wind" if vector == "mean_mps" else "platform"
        size = {"start_m": 3, "mean_mps": 2, "waypoints_m": 2}[vector]
        base: list[Any] = [0.0] * size
        base[choose(range(size))] = copy.deepcopy(choose(EXTREMES))
        if choose((True, False)):
            base = base[: choose(range(size))] + base  # a wrong length too
        _set(doc, where, vector, [base] if vector == "waypoints_m" else base)
        if vector == "waypoints_m":
            _set(doc, "platform", "motion", "waypoints")
    elif op == "drop":
        if choose((True, False)):
            doc.pop(section, None)
        elif isinstance(doc.get(section), dict):
            doc[section].pop(key, None)
    elif op == "extra":
        where = choose(("key", "section", "top"))
        if where == "key":
            _set(doc, section, "extra_key", 1)
        elif where == "section":
            doc["extra"] = {"x": 1}
        else:
            doc["extra"] = 1
    elif op == "deep":
        _set(doc, section, key, _nested(choose(DEPTHS), choose(("array", "table"))))
    elif op == "wrong_section":
        doc[section] = copy.deepcopy(choose(EXTREMES))
    else:
        return choose(
            (
                "[" + ".".join(["a"] * choose(DEPTHS)) + "]",
                "[run]\nseed = 1",  # a table defined twice
                "key = ",  # a syntax error at the end
                "name = '\x01'",  # a control character
                "x = 1979-13-45",  # no such date
            )
        )
    return None


def mutate(doc: dict[str, Any], choose: Choose, *, clip: float | None = None) -> str:
    """One to three mutations of a parsed scenario, as TOML text.

    Args:
        doc: A parsed scenario (left unchanged).
        choose: Picks one of a sequence of options.
        clip: Make the result short to fly (`clip_timeout`), for a real run.

    Returns:
        The mutated file's text.
    """
    out = copy.deepcopy(doc)
    extra = [raw for _ in range(choose((1, 2, 3))) if (raw := _one(out, choose)) is not None]
    if clip is not None:
        clip_timeout(out, clip)
    return to_toml(out) + "".join(line + "\n" for line in extra)


def clip_timeout(doc: dict[str, Any], limit: float = CLIP_TIMEOUT_S) -> None:
    """Make a scenario short to fly: its timeout at most ``limit`` where it is valid.

    A timeout out of range stays (the loader refuses it); an absent one is set.
    """
    run = doc.setdefault("run", {})
    if not isinstance(run, dict):
        return
    if "timeout_s" not in run:
        run["timeout_s"] = limit
    elif SCENARIO_BOUNDS["[run] timeout_s"].contains(run["timeout_s"]):
        run["timeout_s"] = min(run["timeout_s"], limit)


def out_of_bounds(scenario: Scenario) -> list[str]:
    """The keys of a loaded scenario whose values are outside `SCENARIO_BOUNDS`."""
    objects = {
        "uav": scenario.uav,
        "platform": scenario.platform,
        "wind": scenario.wind,
        "render": scenario.render,
        "run": scenario,
    }
    values: dict[str, list[Any]] = {}
    distractors = [o for o in scenario.render.objects if isinstance(o, Distractor)]
    shadows = [o for o in scenario.render.objects if isinstance(o, Shadow)]
    values["[render] distractor count"] = [len(distractors)]
    values["[render.distractor] at_m east, north"] = [c for d in distractors for c in (d.x, d.y)]
    values["[render.distractor] heading_deg"] = [d.heading_deg for d in distractors]
    values["[render.distractor] size_m length, width"] = [c for d in distractors for c in d.size_m]
    values["[render] shadow count"] = [len(shadows)]
    values["[render.shadow] polygon_m east, north"] = [
        c for sh in shadows for point in sh.polygon for c in point
    ]
    values["[render.shadow] polygon_m count"] = [len(sh.polygon) for sh in shadows]
    values["[render.shadow] factor"] = [sh.factor for sh in shadows]
    pipe = scenario.pipeline
    values["[pipeline] latency_ms mean, sd, samples"] = [
        v for d in pipe.latencies for v in (d.mean_ms, d.sd_ms, *d.samples_ms)
    ]
    values["[pipeline] latency_ms samples count"] = [
        len(d.samples_ms) for d in pipe.latencies if d.kind == "empirical"
    ]
    values["[pipeline] processed_fps"] = [pipe.processed_fps]
    values["[pipeline] frame_drop_rate"] = [pipe.frame_drop_rate]
    for key in SCENARIO_BOUNDS:
        if key in values:
            continue
        section, name = key[1:].split("] ")
        obj = objects[section]
        if name == "start_m x, y":
            values[key] = list(scenario.uav.start_m[:2])
        elif name == "start_m z":
            values[key] = [scenario.uav.start_m[2]]
        elif name == "start_velocity_mps east, north":
            values[key] = list(scenario.uav.start_velocity_mps[:2])
        elif name == "start_velocity_mps up":
            values[key] = [scenario.uav.start_velocity_mps[2]]
        elif name == "waypoints_m x, y":
            values[key] = [c for point in scenario.platform.waypoints_m for c in point]
        elif name == "waypoints_m count":
            values[key] = [len(scenario.platform.waypoints_m)]
        elif name == "path_m t":
            values[key] = [p[0] for p in scenario.platform.path_m]
        elif name == "path_m x, y":
            values[key] = [c for p in scenario.platform.path_m for c in p[1:]]
        elif name == "path_m count":
            path = scenario.platform.path_m
            values[key] = [len(path)] if path else []
        elif name == "mean_mps east, north":
            values[key] = list(scenario.wind.mean_mps)
        else:
            values[key] = [getattr(obj, name)]
    return [k for k, vs in values.items() if not all(SCENARIO_BOUNDS[k].contains(v) for v in vs)]


#: 400 nines: a float past 1e308, infinity when read.
NINES = "9" * 400
_LANDING = str(Path(__file__).resolve().parent.parent / "fixtures" / "logs" / "landing.mcap")

#: Issue 34's command lines (and their neighbours): each a traceback, a hang or a value
#: accepted silently, now one ``error:`` line, exit 2, before any work. The argv of
#: ``hil`` (run in an empty folder), and what the line must say.
CLI_CASES: dict[str, tuple[list[str], tuple[str, ...]]] = {
    # OverflowError in datetime.timedelta.
    "certs --days 1000000000": (
        ["certs", "out", "--days", "1000000000"],
        ("--days", "[1, 36500] days", "'1000000000'"),
    ),
    "certs --days 0.2 (0 days once rounded)": (["certs", "out", "--days", "0.2"], ("--days",)),
    "certs --days nan": (["certs", "out", "--days", "nan"], ("--days",)),
    # Accepted: a certificate for the host name ''.
    "certs --host ''": (["certs", "out", "--host", ""], ("--host", "found ''")),
    "certs --host 'a b'": (["certs", "out", "--host", "a b"], ("--host",)),
    "certs --host a..b": (["certs", "out", "--host", "a..b"], ("--host",)),
    # OverflowError in threading's wait.
    "record --duration 1e300": (
        ["record", "-o", "r.mcap", "--duration", "1e300"],
        ("--duration", "(0, 2592000] s", "'1e300'"),
    ),
    "record --duration inf": (["record", "-o", "r.mcap", "--duration", "inf"], ("--duration",)),
    # Accepted: a domain no ROS 2 tool can join.
    "record --domain-id 1000000": (
        ["record", "-o", "r.mcap", "--domain-id", "1000000"],
        ("--domain-id", "[0, 232]", "'1000000'"),
    ),
    "record --domain-id -1": (["record", "-o", "r.mcap", "--domain-id", "-1"], ("--domain-id",)),
    # OverflowError: cannot convert float infinity to integer.
    "budget --stage-budget detect=<400 nines>s": (
        ["budget", "none.mcap", "--stage-budget", f"detect={NINES}s"],
        ("--stage-budget 'detect'", "at most 3600 s", "..."),
    ),
    # OverflowError (1e-300) and ZeroDivisionError (1e300) in the deadline.
    "budget --fps 1e-300": (
        ["budget", _LANDING, "--fps", "1e-300"],
        ("--fps", "[0.1, 1000000] Hz"),
    ),
    "budget --fps 1e300": (
        ["budget", _LANDING, "--fps", "1e300"],
        ("--fps",),
    ),
    "budget --stage-budget detect=3601s": (
        ["budget", "none.mcap", "--stage-budget", "detect=3601s"],
        ("at most 3600 s",),
    ),
    # OverflowError in time.sleep and in the window's nanoseconds; 1e300 m/s flown.
    **{
        f"replay {flag} {value}": (
            ["replay", _LANDING, flag, value],
            (flag, words),
        )
        for flag, value, words in (
            ("--rate", "1e-300", "0 or a number in [0.001, 1000]"),
            ("--start", "1e300", "[0, 1000000000] s"),
            ("--end", "1e300", "[0, 1000000000] s"),
            ("--speed", "1e300", "[0.05, 15] m/s"),
            ("--speed", "nan", "[0.05, 15] m/s"),
        )
    },
    # Accepted: tolerances a suite file's [tolerances] refuses.
    "regress --max-time-increase inf": (
        ["regress", "--baseline", "a.json", "b.json", "--max-time-increase", "inf"],
        ("--max-time-increase", "[0, 3600] s"),
    ),
    "regress --max-success-drop 1e300": (
        ["regress", "--baseline", "a.json", "b.json", "--max-success-drop", "1e300"],
        ("--max-success-drop", "[0, 1]"),
    ),
    # Accepted: a wait for a client of a server that is not started.
    "land --foxglove-wait without --foxglove": (
        ["land", "--scenario", "static", "--foxglove-wait", "3"],
        ("hil land: --foxglove-wait needs --foxglove",),
    ),
    "replay --foxglove-wait without --foxglove": (
        ["replay", "none.mcap", "--foxglove-wait", "3"],
        ("hil replay: --foxglove-wait needs --foxglove",),
    ),
    "up --foxglove-wait without --foxglove": (
        ["up", "--scenario", "static", "--foxglove-wait", "3"],
        ("hil up: --foxglove-wait needs --foxglove",),
    ),
}
