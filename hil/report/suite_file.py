"""Suite files: the TOML file of a regression suite, parsed into a `Suite`.

A suite file (every key but ``scenarios`` is optional)::

    name = "release"                   # default: the file's stem
    description = "every built-in scenario, the release gate"
    scenarios = ["static", "linear", "my/custom.toml"]   # built-in names or paths
    seeds = 10                         # a count N (seeds 1..N) or a list [3, 7, 11]
    policy = "baseline"                # a `hil.policy.registry` spec
    disable_branches = []              # e.g. ["yaw"]: the degraded candidate
    detector = "hsv"                   # hsv or "my/det.onnx" (`hil.detect.registry`)
    geometry = "linear"                # linear | exact

    [tolerances]                       # the verdict (see `hil.results.Tolerances`)
    min_success_rate = 0.9
    max_success_drop = 0.05
    max_deviation_increase_m = 0.02
    max_time_increase_s = 2.0
    max_new_errors = 0
    alpha = 0.05

Paths in ``scenarios`` and an ONNX ``detector`` are relative to the suite file; a
plugin's ``detector`` or ``policy`` (``pkg.mod:factory`` or an entry-point name) is
loaded here once, then again by each job, in its worker. The counts have ranges
(`SUITE_BOUNDS`, the tolerances
`hil.results.tolerances.TOLERANCE_BOUNDS`; both tables are in docs/suites.md). Any
problem raises one `SuiteError` naming the file and the key, e.g. ``suite s.toml: scenarios[2]:
expected a built-in scenario (...) or the path of a .toml file, found 'nope' (no
such file)``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from hil.detect.errors import DetectError, DetectorSpecError
from hil.detect.registry import load_detector
from hil.plugins import PluginError
from hil.policy.registry import PolicySpecError, load_policy
from hil.policy.wrappers import BRANCHES
from hil.report.errors import EnvelopeError, SuiteError
from hil.report.suite import GEOMETRIES, Suite
from hil.results import Tolerances
from hil.results.tolerances import TOLERANCE_KEYS
from hil.sim.errors import ScenarioError
from hil.sim.scenario import Scenario, load_scenario
from hil.tomlfile import parse_toml, read_toml_bytes
from hil.tomltable import SEED, BadValueError, Bound, Checker, choice, read_table, sub_table, text

__all__ = [
    "SUITE_BOUNDS",
    "check_detector_key",
    "check_policy",
    "check_seeds",
    "is_bare_name",
    "load_suite",
    "parse_suite",
]

#: The range of each count of a suite file (docs/suites.md shows this table).
SUITE_BOUNDS: dict[str, Bound] = {
    "seeds (a count)": Bound(1, 10_000, "runs", "per scenario", integer=True),
    "seeds (a list): length": Bound(1, 10_000, "seeds", "per scenario", integer=True),
    "seeds (a list): each": SEED,
    "scenarios: length": Bound(1, 1000, "scenarios", "", integer=True),
}
_COUNT = SUITE_BOUNDS["seeds (a count)"]
_LENGTH = SUITE_BOUNDS["seeds (a list): length"]
_SEEDS_WORDS = (
    f"a count in {_COUNT.interval} or a list of at most {_LENGTH.hi} distinct "
    f"integers in {SEED.interval}"
)
_SCENARIOS = SUITE_BOUNDS["scenarios: length"]


def check_seeds(value: Any) -> tuple[int, ...]:
    """The ``seeds`` key's checker: a count N (seeds 1..N) or a list of distinct seeds.

    Args:
        value: The value found.

    Returns:
        The seeds, in order.

    Raises:
        BadValueError: Neither, or out of `SUITE_BOUNDS`.
    """
    if isinstance(value, int) and not isinstance(value, bool):
        if not _COUNT.contains(value):
            raise BadValueError(_SEEDS_WORDS)
        return tuple(range(1, value + 1))
    if not isinstance(value, list) or not _LENGTH.contains(len(value)):
        raise BadValueError(_SEEDS_WORDS)
    if not all(SEED.contains(s) for s in value):
        raise BadValueError(_SEEDS_WORDS)
    if len(set(value)) != len(value):
        raise BadValueError(_SEEDS_WORDS)
    return tuple(value)


def check_policy(value: Any) -> str:
    """The ``policy`` key's checker: a spec that `hil.policy.registry.load_policy` loads.

    Args:
        value: The value found.

    Returns:
        The spec.

    Raises:
        BadValueError: Not a string, or no policy of that spec.
    """
    if not isinstance(value, str):
        raise BadValueError("a policy spec such as 'baseline' or 'baseline:no-yaw'")
    try:
        load_policy(value)
    except PolicySpecError as exc:
        raise BadValueError(exc.expected) from None
    except PluginError as exc:  # a plugin that does not load: its own words
        raise BadValueError("a policy that loads", found_text=str(exc)) from None
    return value


def _branches(value: Any) -> tuple[str, ...]:
    expected = "a list of branches among " + ", ".join(repr(b) for b in BRANCHES)
    if not isinstance(value, list) or not all(isinstance(b, str) and b in BRANCHES for b in value):
        raise BadValueError(expected)
    return tuple(b for b in BRANCHES if b in value)


def check_detector_key(
    source: str, base: Path, spec: str, error: type[SuiteError | EnvelopeError] = SuiteError
) -> str:
    """A ``detector`` key's spec that loads; an ONNX path is taken relative to ``base``.

    Args:
        source: The file (for the message).
        base: The file's directory.
        spec: The value found.
        error: The error to raise (a suite's or an envelope's).

    Returns:
        The spec, an ONNX path made relative to where the command runs.

    Raises:
        SuiteError: ``error``: no detector of that spec, or one that does not load.
    """
    if spec.endswith(".onnx") and not Path(spec).is_absolute():
        spec = str(base / spec)
    try:
        load_detector(spec)
    except DetectorSpecError as exc:
        raise error(source, "detector", exc.expected, spec) from None
    except (DetectError, PluginError) as exc:  # a file or plugin that does not load
        raise error(
            source, "detector", "a detector that loads", spec, found_text=str(exc)
        ) from None
    return spec


def _scenario_list(value: Any) -> list[str]:
    if not isinstance(value, list) or not _SCENARIOS.contains(len(value)):
        raise BadValueError(
            f"a non-empty list of at most {_SCENARIOS.hi} built-in scenario names or .toml paths"
        )
    return list(value)


_TOP_KEYS: dict[str, Checker[Any]] = {
    "name": text(nonempty=True),
    "description": text(),
    "scenarios": _scenario_list,
    "seeds": check_seeds,
    "policy": check_policy,
    "disable_branches": _branches,
    "detector": text(nonempty=True, expected="a detector spec: hsv, a plugin or a PATH.onnx"),
    "geometry": choice(GEOMETRIES),
}


def is_bare_name(text: str) -> bool:
    """The rule of `hil.sim.scenario.load_scenario`: no directory, no ``.toml``."""
    return not text.endswith(".toml") and "/" not in text and os.sep not in text


def _load_scenarios(
    source: str, base: Path, specs: list[Any]
) -> tuple[tuple[Scenario, ...], tuple[str, ...]]:
    scenarios: list[Scenario] = []
    seen: dict[str, int] = {}
    for i, spec in enumerate(specs):
        key = f"scenarios[{i}]"
        if not isinstance(spec, str) or not spec:
            raise SuiteError(source, key, "a built-in scenario name or a .toml path", spec)
        where: str | Path = spec if is_bare_name(spec) else base / spec
        try:
            scenario = load_scenario(where)
        except ScenarioError as exc:
            if exc.key:  # a problem inside the scenario file: pass its words on
                text = f"{exc.source}: {exc.key}: expected {exc.expected}, found {exc.found_text}"
                raise SuiteError(source, key, "a valid scenario", spec, found_text=text) from None
            found = f"{spec!r} ({exc.found_text})" if exc.found_text != repr(spec) else None
            raise SuiteError(source, key, exc.expected, spec, found_text=found) from None
        if scenario.name in seen:
            raise SuiteError(
                source,
                key,
                f"a scenario whose name is not already used by scenarios[{seen[scenario.name]}]",
                spec,
                found_text=f"{spec!r} (named {scenario.name!r})",
            )
        seen[scenario.name] = i
        scenarios.append(scenario)
    return tuple(scenarios), tuple(specs)


def _toml(text: str, source: str) -> dict[str, Any]:
    return parse_toml(text, source, SuiteError)


def parse_suite(
    text: str, source: str = "<string>", base: Path | None = None, default_name: str = "suite"
) -> Suite:
    """Parse the TOML text of a suite and load its scenarios.

    Args:
        text: The file's contents.
        source: Where it came from, for error messages.
        base: Directory that relative scenario paths start from (default: cwd).
        default_name: The name when the text sets none.

    Returns:
        The suite.

    Raises:
        SuiteError: Bad TOML, unknown key, bad value, or a scenario that cannot be
            loaded.
    """
    doc = _toml(text, source)

    def read_tolerances(raw: Any) -> dict[str, Any]:
        # A field of the top level, so that [tolerances] is checked in its place.
        table = sub_table(source, doc, "tolerances", SuiteError)
        return read_table(source, "tolerances", table, TOLERANCE_KEYS, SuiteError)

    known = "one of the keys " + ", ".join(sorted(_TOP_KEYS)) + " or [tolerances]"
    fields = {**_TOP_KEYS, "tolerances": read_tolerances}
    values = read_table(source, None, doc, fields, SuiteError, known=known)
    tolerances = values.pop("tolerances", {})
    if "scenarios" not in values:
        raise SuiteError(
            source,
            "scenarios",
            "a non-empty list of built-in scenario names or .toml paths",
            None,
            found_text="no scenarios key",
        )
    scenarios, specs = _load_scenarios(source, base or Path.cwd(), values.pop("scenarios"))
    if "detector" in values:
        values["detector"] = check_detector_key(source, base or Path.cwd(), values["detector"])
    return Suite(
        name=values.pop("name", default_name),
        source=source,
        scenarios=scenarios,
        scenario_specs=specs,
        tolerances=Tolerances(**tolerances),
        **values,
    )


def load_suite(path: str | os.PathLike[str]) -> Suite:
    """Load a suite file.

    Args:
        path: The ``.toml`` file.

    Returns:
        The suite; relative scenario paths are resolved against its directory.

    Raises:
        SuiteError: Missing file or a bad suite (see `parse_suite`).
    """
    p = Path(path)
    source = str(p)
    if not p.is_file():
        what = "no such file" if not p.exists() else "not a file"
        raise SuiteError(source, "", "a suite .toml file", source, found_text=what)
    try:
        text = read_toml_bytes(p, SuiteError).decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SuiteError(
            source, "", "UTF-8 text", None, found_text=f"a byte that is not UTF-8 at {exc.start}"
        ) from None
    return parse_suite(text, source, p.resolve().parent, p.stem)
