"""Bad inputs, tried for real: every one must be a clean error, never a traceback or a hang.

Usage: python tools/fuzz_inputs.py [--mutations 120] [--seed 0] [--jobs 2]
       [--wall-timeout 60] [--verbose]

Tries, each both through its loader in process and as a real ``hil land --json``
process with a wall-clock limit (a run past it is a hang):

- the cases of issue 12 (tests/input_mutations.py ``ISSUE_CASES``: huge, tiny and
  non-finite numbers, a 5000-digit integer, TOML nested 20000 deep, a file over
  1 MiB), flown as written (an accepted absurd timeout would hang here);
- policy files whose metadata is wrong (``version`` "x" or NaN, ``meta.observation``
  a list, ``meta`` nested 100000 deep, ``meta.name`` a list), with ``--policy``;
- the TOML limits in every loader (scenario, suite, launch, training, compression,
  detection model, ONNX sidecar), in process;
- issue 34's command lines (tests/input_mutations.py ``CLI_CASES``: ``hil certs
  --days 1e9``, ``hil record --duration 1e300``, ``--stage-budget`` of 400 nines,
  ``--domain-id 1000000``, ``--secure``-less options, replay windows...), as real
  ``hil`` processes in an empty folder;
- ``--mutations`` scenario files mutated from the built-ins (extreme numbers, wrong
  types, missing and extra keys, deep nesting; seeded), their timeouts clipped to
  1.5 s so that an accepted one is a short flight.

Prints one table: inputs tried, clean errors (exit 2 and one ``error:`` line; in
process: the loader's one-line `HilError`), accepted (flown: exit 0 or 1, JSON without
NaN or Infinity), tracebacks (goal 0), hangs (goal 0) and other outcomes. Not run in
CI: it takes minutes.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import random
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from input_mutations import CLI_CASES, ISSUE_CASES, builtin_doc, mutate

from hil.errors import HilError
from hil.learn.compress_config import parse_compress_config
from hil.learn.config import parse_train_config
from hil.learn.detection_config import parse_detection_model
from hil.policy.onnx_sidecar import parse_sidecar
from hil.policy.policyfile import read_policy_file
from hil.report.suite_file import parse_suite
from hil.sim.scenario import builtin_scenarios, parse_scenario
from hil.up.launch import parse_launch

_ROOT = Path(__file__).resolve().parent.parent
OUTCOMES = ("clean error", "accepted", "traceback", "hang", "other")


@dataclass(frozen=True)
class Case:
    """One bad input: a group, a name, and how to try it."""

    group: str
    name: str
    scenario: str | None = None  # scenario text, for hil land and parse_scenario
    policy: Path | None = None  # a policy file, for hil land --policy
    loader: Callable[[], object] | None = None  # an in-process loader call
    argv: tuple[str, ...] | None = None  # a whole hil command line, run as it is


class _HangError(Exception):
    pass


@contextlib.contextmanager
def _alarm(seconds: float) -> Iterator[None]:
    def ring(signum: int, frame: FrameType | None) -> None:
        raise _HangError

    old = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def in_process(call: Callable[[], object], limit_s: float) -> tuple[str, str]:
    """Run a loader; its outcome and a one-line detail."""
    try:
        with _alarm(limit_s):
            call()
    except _HangError:
        return "hang", f"still running after {limit_s:g} s"
    except HilError as exc:
        text = str(exc)
        return ("clean error" if "\n" not in text else "other"), text[:160]
    except BaseException as exc:  # the point: anything else is a traceback
        last = traceback.format_exception_only(exc)[-1].strip()
        return "traceback", last[:160]
    return "accepted", "loaded"


def _no_constant(name: str) -> Any:
    raise ValueError(f"JSON holds {name}")


def as_process(
    args: list[str], limit_s: float, *, json_out: bool = True, cwd: Path | None = None
) -> tuple[str, str]:
    """Run ``hil ARGS --json`` (or ARGS alone); its outcome and a one-line detail."""
    cmd = [sys.executable, "-m", "hil.cli", *args, *(["--json"] if json_out else [])]
    start = time.monotonic()
    try:
        proc = subprocess.run(
            cmd, capture_output=True, text=True, timeout=limit_s, check=False, cwd=cwd
        )
    except subprocess.TimeoutExpired:
        return "hang", f"killed after {limit_s:g} s"
    wall = time.monotonic() - start
    err = proc.stderr
    if "Traceback" in err:
        return "traceback", err.strip().splitlines()[-1][:160]
    lines = err.strip().splitlines()
    if proc.returncode == 2:
        if len(lines) == 1 and lines[0].startswith("error: ") and not proc.stdout:
            return "clean error", lines[0][:160]
        return "other", f"exit 2 with {len(lines)} stderr lines"
    if proc.returncode in (0, 1) and not json_out:
        return "accepted", f"exit {proc.returncode} in {wall:.1f} s"
    if proc.returncode in (0, 1):
        try:
            json.loads(proc.stdout, parse_constant=_no_constant)
        except ValueError as exc:
            return "other", f"exit {proc.returncode}, bad JSON: {exc}"
        return "accepted", f"exit {proc.returncode} in {wall:.1f} s"
    return "other", f"exit {proc.returncode}"


# --- the cases -----------------------------------------------------------------------


def _policy_cases(folder: Path) -> list[Case]:
    source = _ROOT / "fixtures" / "policy" / "ppo.npz"
    with np.load(source, allow_pickle=False) as npz:
        arrays = {name: npz[name] for name in npz.files}
    meta = json.loads(str(arrays["meta"]))
    edits: dict[str, dict[str, Any]] = {
        'version "x"': {"version": np.array("x")},
        "version NaN": {"version": np.array(math.nan)},
        "version [2, 2]": {"version": np.array([2, 2])},
        "meta.observation a list": {
            "meta": np.array(json.dumps({**meta, "observation": ["paper"]}))
        },
        "meta.observation NaN": {"meta": np.array(json.dumps({**meta, "observation": math.nan}))},
        "meta.name a list": {"meta": np.array(json.dumps({**meta, "name": ["a"]}))},
        "meta a list": {"meta": np.array("[1, 2]")},
        "meta nested 100000 deep": {
            "meta": np.array('{"observation": "paper", "x": ' + "[" * 100000 + "]" * 100000 + "}")
        },
        "kind an array": {"kind": np.array(["float", "int8"])},
        "weights NaN": {"w0": np.full_like(arrays["w0"], np.nan)},
    }
    cases = []
    for i, (name, edit) in enumerate(edits.items()):
        path = folder / f"policy-{i}.npz"
        np.savez(path, **{**arrays, **edit})
        cases.append(Case("policy metadata", name, policy=path))
    return cases


def _limit_texts() -> dict[str, str]:
    """The TOML limits, as documents any loader must refuse at the document level."""
    return {
        "a 5000-digit integer": "x = " + "9" * 5000 + "\n",
        "arrays nested 20000 deep": "x = " + "[" * 20000 + "]" * 20000 + "\n",
        "inline tables nested 5000 deep": "x = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n",
        "tables nested 20000 deep": "[" + ".".join(["a"] * 20000) + "]\n",
        "a file over 1 MiB": "# " + "x" * (1 << 20) + "\n",
        "a hex integer past 10**308": "x = 0x" + "f" * 400 + "\n",
        # tomllib is quadratic over a dotted key: minutes, were it not refused first.
        "a dotted key of 1 MB": "[" + ".".join(["a"] * 500_000) + "]\n",
    }


def _loader_cases() -> list[Case]:
    loaders: dict[str, Callable[[str], object]] = {
        "scenario": lambda t: parse_scenario(t, "m.toml"),
        "suite": lambda t: parse_suite(t, "s.toml"),
        "launch": lambda t: parse_launch(t, "l.toml"),
        "training config": lambda t: parse_train_config(t, "t.toml"),
        "compression config": lambda t: parse_compress_config(t, "c.toml"),
        "detection model": lambda t: parse_detection_model(t, "d.toml"),
        "ONNX sidecar": lambda t: parse_sidecar(t, "p.onnx.toml"),
    }
    values = {
        "suite": ('scenarios = ["static"]\nseeds = [', "]\n"),
        "launch": ("[run]\nseed = ", "\n"),
        "training config": ("[train]\nseed = ", "\n"),
        "compression config": ("[compress]\nseed = ", "\n"),
    }
    cases = []
    for what, load in loaders.items():
        for name, text in _limit_texts().items():
            cases.append(Case(f"TOML limits: {what}", name, loader=lambda f=load, t=text: f(t)))
        if what in values:
            head, tail = values[what]
            for bad in ("18446744073709551616", "-1", "nan", "1e300"):
                text = head + bad + tail
                cases.append(
                    Case(f"seeds: {what}", f"seed {bad}", loader=lambda f=load, t=text: f(t))
                )
    launch_bad = {
        "[run] timeout_s = 1e300": "[run]\ntimeout_s = 1e300\n",
        "[run] timeout_s = 1e-300": "[run]\ntimeout_s = 1e-300\n",
        "[run] grace_s = inf": "[run]\ngrace_s = inf\n",
        "state_hz = 2**70": f"[nodes.dji_bridge]\nstate_hz = {2**70}\n",
        "resend_hz = 3": "[nodes.dji_bridge]\nresend_hz = 3\n",
    }
    for name, text in launch_bad.items():
        cases.append(Case("launch values", name, loader=lambda t=text: parse_launch(t, "l.toml")))
    return cases


def _mutation_cases(count: int, seed: int) -> list[Case]:
    rng = random.Random(seed)
    names = builtin_scenarios()
    cases = []
    for i in range(count):
        name = rng.choice(names)
        text = mutate(builtin_doc(name), rng.choice, clip=1.5)
        cases.append(Case("generated mutations", f"{i}: from {name}", scenario=text))
    return cases


def all_cases(folder: Path, mutations: int, seed: int) -> list[Case]:
    """Every case, in the table's order."""
    issue = [Case("issue 12 cases", name, scenario=text) for name, text in ISSUE_CASES.items()]
    cli = [
        Case("issue 34 command lines", name, argv=tuple(a)) for name, (a, _) in CLI_CASES.items()
    ]
    cases = [*issue, *_policy_cases(folder), *_loader_cases(), *cli]
    return [*cases, *_mutation_cases(mutations, seed)]


# --- trying them ---------------------------------------------------------------------


def _load(case: Case) -> Callable[[], object]:
    """The case's in-process call: its loader, or the scenario or policy reader."""
    if case.loader is not None:
        return case.loader
    if case.scenario is not None:
        text = case.scenario
        return lambda: parse_scenario(text, "m.toml")
    policy = case.policy
    assert policy is not None
    return lambda: read_policy_file(policy)


def _fly(case: Case, folder: Path, wall_s: float) -> tuple[str, str]:
    """``hil land`` on the case's scenario file, or with its policy; or its command line."""
    if case.argv is not None:
        empty = Path(tempfile.mkdtemp(dir=folder))
        return as_process(list(case.argv), wall_s, json_out=False, cwd=empty)
    if case.scenario is not None:
        path = folder / f"case-{id(case)}.toml"
        path.write_text(case.scenario, encoding="utf-8")
        return as_process(["land", "--scenario", str(path)], wall_s)
    return as_process(["land", "--scenario", "static", "--policy", str(case.policy)], wall_s)


def _table(rows: list[tuple[Case, str, str, str]]) -> tuple[list[str], Counter[str]]:
    groups: dict[tuple[str, str], Counter[str]] = {}
    for case, how, outcome, _ in rows:
        groups.setdefault((case.group, how), Counter())[outcome] += 1
    lines = [
        "| inputs | tried by | tried | " + " | ".join(OUTCOMES) + " |",
        "|" + " --- |" * (3 + len(OUTCOMES)),
    ]
    total: Counter[str] = Counter()
    for (group, how), counts in groups.items():
        total.update(counts)
        cells = " | ".join(str(counts[o]) for o in OUTCOMES)
        lines.append(f"| {group} | {how} | {counts.total()} | {cells} |")
    cells = " | ".join(str(total[o]) for o in OUTCOMES)
    lines.append(f"| **all** | | {total.total()} | {cells} |")
    return lines, total


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mutations", type=int, default=120)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=2, help="hil land processes at a time")
    parser.add_argument("--wall-timeout", type=float, default=60.0, help="a hang, s")
    parser.add_argument("--verbose", action="store_true", help="one line per try")
    args = parser.parse_args()
    start = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        cases = all_cases(folder, args.mutations, args.seed)
        # In process first, in this thread (the alarm), then the processes side by side.
        rows = [
            (case, "loader", *in_process(_load(case), args.wall_timeout))
            for case in cases
            if case.argv is None
        ]
        flown = [case for case in cases if case.loader is None]
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            landed = list(pool.map(lambda c: _fly(c, folder, args.wall_timeout), flown))
        rows += [
            (case, "hil" if case.argv else "hil land", *got)
            for case, got in zip(flown, landed, strict=True)
        ]
    wall = time.monotonic() - start
    if args.verbose:
        for case, how, outcome, detail in rows:
            print(f"{case.group} | {case.name} | {how} | {outcome} | {detail}")
        print()
    lines, total = _table(rows)
    print("\n".join(lines))
    print(f"\n{len(cases)} inputs, {len(rows)} tries, {wall:.0f} s wall")
    for case, how, outcome, detail in rows:
        if outcome in ("traceback", "hang", "other"):
            print(f"  {outcome}: {case.group} / {case.name} ({how}): {detail}")
    return 1 if total["traceback"] or total["hang"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
