"""The suite model: a `Suite` of scenarios x seeds, and the `Job` of each run.

A suite comes from a TOML file (`hil.report.suite_file`); `hil.report.runner` runs
its jobs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

from hil.defaults import DEFAULT_DETECTOR, DEFAULT_GEOMETRY, DEFAULT_POLICY
from hil.detect.registry import load_detector
from hil.policy.registry import load_policy
from hil.results import Tolerances, run_id
from hil.sim.pipeline_params import LatencyDist
from hil.sim.scenario import Scenario

__all__ = ["GEOMETRIES", "Job", "Suite"]

#: Geometry models of the controller.
GEOMETRIES: tuple[str, ...] = ("linear", "exact")


@dataclass(frozen=True, slots=True)
class Job:
    """One (scenario, seed) run of a suite; picklable, for a worker process.

    Attributes:
        index: Position in the suite's job order.
        scenario: The scenario.
        seed: The seed.
        policy: Policy spec (`hil.policy.registry.load_policy`).
        detector: A detector spec (`hil.detect.registry.load_detector`).
        geometry: One of `GEOMETRIES`.
        trace: Also record a `hil.report.trace.Trace` for the plots.
    """

    index: int
    scenario: Scenario
    seed: int
    policy: str
    detector: str = DEFAULT_DETECTOR
    geometry: str = DEFAULT_GEOMETRY
    trace: bool = False

    @property
    def id(self) -> str:
        """Readable id, e.g. ``linear-seed3``."""
        return run_id(self.scenario.name, self.seed)


def _combine_policy(policy: str, disabled: Sequence[str]) -> str:
    """Append ``no-<branch>`` modifiers to a policy spec."""
    if not disabled:
        return policy
    name, _, modifiers = policy.partition(":")
    mods = [m for m in modifiers.split(",") if m]
    mods += [f"no-{b}" for b in disabled if f"no-{b}" not in mods]
    return f"{name}:{','.join(mods)}"


@dataclass(frozen=True, slots=True)
class Suite:
    """A parsed suite file.

    Attributes:
        name: Suite name.
        source: The file it came from.
        description: Free text.
        scenarios: The scenarios, in file order.
        scenario_specs: How the file names each (built-in name or path as written).
        seeds: Seeds run for every scenario, in order.
        policy: Policy spec as written.
        disable_branches: Branches forced to 0 on top of ``policy``.
        detector: Detector spec (a name, or an ONNX path resolved against the file).
        geometry: Geometry model.
        tolerances: Verdict thresholds.
    """

    name: str
    source: str
    scenarios: tuple[Scenario, ...]
    scenario_specs: tuple[str, ...]
    seeds: tuple[int, ...] = tuple(range(1, 11))
    description: str = ""
    policy: str = DEFAULT_POLICY
    disable_branches: tuple[str, ...] = ()
    detector: str = DEFAULT_DETECTOR
    geometry: str = DEFAULT_GEOMETRY
    tolerances: Tolerances = field(default_factory=Tolerances)

    @property
    def policy_spec(self) -> str:
        """The policy under test: ``policy`` with the disabled branches appended."""
        return _combine_policy(self.policy, self.disable_branches)

    def with_seeds(self, count: int) -> Suite:
        """The same suite with seeds 1..count."""
        return dataclasses.replace(self, seeds=tuple(range(1, count + 1)))

    def with_policy(self, spec: str) -> Suite:
        """The same suite with another policy (and no disabled branches).

        Raises:
            PolicySpecError: The spec names no policy.
            PluginError: It names a plugin that does not load.
        """
        load_policy(spec)
        return dataclasses.replace(self, policy=spec, disable_branches=())

    def with_detector(self, spec: str) -> Suite:
        """The same suite with another detector.

        Raises:
            DetectorSpecError: The spec names no detector.
            PluginError: It names a plugin that does not load.
            DetectorFileError: It names an ONNX detector that does not load.
        """
        load_detector(spec)
        return dataclasses.replace(self, detector=spec)

    def with_process_latency(self, latency: LatencyDist) -> Suite:
        """The same suite, every scenario with this ``process_latency_ms`` (a profile)."""
        scenarios = tuple(s.with_process_latency(latency) for s in self.scenarios)
        return dataclasses.replace(self, scenarios=scenarios)

    def jobs(self, *, trace: bool = False) -> list[Job]:
        """Every (scenario, seed), in scenario order then seed order."""
        pairs = [(s, seed) for s in self.scenarios for seed in self.seeds]
        spec = self.policy_spec
        return [
            Job(i, s, seed, spec, self.detector, self.geometry, trace)
            for i, (s, seed) in enumerate(pairs)
        ]

    def to_json(self) -> dict[str, object]:
        """Return the suite's settings as recorded in the results file."""
        return {
            "name": self.name,
            "source": self.source,
            "description": self.description,
            "scenarios": [s.name for s in self.scenarios],
            "scenario_specs": list(self.scenario_specs),
            "seeds": list(self.seeds),
            "policy": self.policy_spec,
            "detector": self.detector,
            "geometry": self.geometry,
            "tolerances": self.tolerances.to_json(),
        }
