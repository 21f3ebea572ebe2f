"""Mutated scenario files (issue 12): the loader, and ``hil land`` as a real process.

The built-in scenarios with extreme numbers (NaN, inf, huge ints), wrong types,
missing and extra keys and deep nesting (tests/input_mutations.py): the loader ends
each in a scenario or in its one-line `ScenarioError`, and a loaded scenario is inside
every bound. ``hil land`` on a small sample, each flight clipped to a short timeout,
exits 0, 1 or 2, never with a traceback, and its ``--json`` holds no NaN or Infinity.
tools/fuzz_inputs.py runs the same over more inputs, with a hang detector.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hil.sim.errors import ScenarioError
from hil.sim.scenario import SCENARIO_BOUNDS, builtin_scenarios, parse_scenario

from .input_mutations import builtin_doc, mutate, out_of_bounds, to_toml

ROOT = Path(__file__).resolve().parent.parent
#: A flight in this test: short, so that each run is a few seconds of wall time.
FLIGHT_S = 1.0


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_a_mutated_scenario_loads_within_its_bounds_or_is_one_line(data: st.DataObject) -> None:
    name = data.draw(st.sampled_from(builtin_scenarios()))
    text = mutate(builtin_doc(name), lambda options: data.draw(st.sampled_from(options)))
    try:
        scenario = parse_scenario(text, "m.toml")
    except ScenarioError as exc:
        message = str(exc)
        assert message.startswith("scenario m.toml")
        assert "\n" not in message
        return
    assert out_of_bounds(scenario) == []


def _no_constant(name: str) -> Any:
    raise AssertionError(f"JSON holds {name}")


def _edges(high: bool) -> dict[str, Any]:
    """A scenario at every upper (or lower) end of the bounds it can fly with."""

    def end(key: str) -> Any:
        bound = SCENARIO_BOUNDS[key]
        value = bound.hi if high else bound.lo
        return int(value) if bound.integer else float(value)

    xy, z = end("[uav] start_m x, y"), end("[uav] start_m z")
    wind = end("[wind] mean_mps east, north")
    return {
        "uav": {
            "start_m": [xy, -xy, z],
            **{k: end(f"[uav] {k}") for k in ("yaw_deg", "speed_mps", "gimbal_pitch_deg")},
            **{k: end(f"[uav] {k}") for k in ("start_jitter_m", "yaw_jitter_deg")},
        },
        "platform": {
            "motion": "circle",
            **{k: end(f"[platform] {k}") for k in ("speed_mps", "heading_deg", "radius_m")},
        },
        "wind": {"mean_mps": [wind, wind], "gust_mps": end("[wind] gust_mps"), "gust_tau_s": 1.0},
        "render": {k: end(f"[render] {k}") for k in ("brightness", "noise_std", "blur_sigma")},
        "run": {"seed": 2**64 - 1 if high else 0, "timeout_s": FLIGHT_S},
    }


def test_hil_land_on_a_sample_exits_0_1_or_2_without_traceback_or_nan(tmp_path: Path) -> None:
    rng = random.Random(12)
    texts = {
        "every upper end": to_toml(_edges(high=True)),
        "every lower end": to_toml(_edges(high=False)),
    }
    for i in range(3):
        name = rng.choice(builtin_scenarios())
        texts[f"mutation {i} of {name}"] = mutate(builtin_doc(name), rng.choice, clip=FLIGHT_S)
    procs = {}
    for label, text in texts.items():  # side by side: the sample costs one run's wall time
        path = tmp_path / f"{len(procs)}.toml"
        path.write_text(text, encoding="utf-8")
        cmd = [sys.executable, "-m", "hil.cli", "land", "--scenario", str(path), "--json"]
        procs[label] = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT
        )
    codes = {}
    for label, proc in procs.items():
        out, err = proc.communicate(timeout=120)
        codes[label] = proc.returncode
        assert proc.returncode in (0, 1, 2), (label, err)
        assert "Traceback" not in err, (label, err)
        if proc.returncode == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1, (label, err)
            assert lines[0].startswith("error: "), (label, err)
            assert out == ""
        else:
            result = json.loads(out, parse_constant=_no_constant)
            assert result["time_s"] <= FLIGHT_S + 0.2, label
    # The ends of the ranges fly (the sample is not all refusals).
    assert codes["every upper end"] in (0, 1), codes
    assert codes["every lower end"] in (0, 1), codes
