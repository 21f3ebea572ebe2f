"""The training config: ``hil train --config FILE`` (TOML), with one-line errors.

```toml
[train]
seed = 0              # everything random derives from it
total_steps = 1500000 # environment steps (agent decisions)
n_envs = 16           # environments stepped side by side
threads = 1           # torch CPU threads (determinism holds per thread count)

[env]
scenarios = ["static", "linear", "circle", "waypoints", "random-walk", "windy", "high-altitude"]
observation = "paper" # or "extended"
latency_s = 0.0
reward = "paper"      # "steady", or "module:function"

[ppo]                 # stable-baselines3 PPO hyper-parameters
learning_rate = 3e-4
learning_rate_final = 3e-5   # optional: linear decay over the run
n_steps = 256
batch_size = 1024
n_epochs = 8
gamma = 0.99
gae_lambda = 0.95
clip_range = 0.2
ent_coef = 0.005
vf_coef = 0.5
max_grad_norm = 0.5
normalize_observations = true  # folded into the first layer at the end
normalize_rewards = true

[network]
hidden = [128, 128]   # the paper's

[env.pipeline]               # optional: fixed [pipeline] knobs for every episode
process_latency_ms = 50      # (docs/budget.md's keys; not with [latency_randomization])

[latency_randomization]      # optional, off without it (hil/learn/latency_random.py)
total_ms = [0, 400]          # each episode draws its own [pipeline] knobs
```

Every table and key is optional; every number has a range (`TRAIN_BOUNDS`, shown in
docs/learning.md); an unknown key, a wrong type or a value out of its range is an
error naming the file, the key, the range and the value.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, replace
from typing import Any

from hil.core.command import HORIZONTAL_LIMIT_MPS
from hil.errors import SourceError
from hil.learn.env import EnvConfig
from hil.learn.latency_random import (
    LATENCY_RANDOM_KEYS,
    LatencyRandomization,
    latency_randomization,
)
from hil.sim.pipeline_params import PIPELINE_KEYS, PipelineParams, pipeline_table
from hil.tomlfile import parse_toml, read_toml_text
from hil.tomltable import (
    SEED,
    Bound,
    Checker,
    as_given,
    boolean,
    choice,
    list_of,
    read_table,
    sub_table,
    text,
)

__all__ = [
    "TRAIN_BOUNDS",
    "NetworkConfig",
    "PpoConfig",
    "TrainConfig",
    "TrainConfigError",
    "load_train_config",
]


class TrainConfigError(SourceError):
    """A training config with an unknown key or an impossible value."""

    kind = "training config"


@dataclass(frozen=True, slots=True)
class PpoConfig:
    """stable-baselines3 PPO hyper-parameters (its names).

    ``learning_rate_final``, when set, makes the learning rate fall linearly from
    ``learning_rate`` to it over the run. ``normalize_observations`` /
    ``normalize_rewards`` wrap the environments in
    SB3's ``VecNormalize`` (running mean and variance). The observation scaling is
    folded into the first layer when the weights are extracted, so the policy file
    still reads the paper's raw observation.
    """

    learning_rate: float = 3e-4
    learning_rate_final: float | None = None
    n_steps: int = 256
    batch_size: int = 1024
    n_epochs: int = 8
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.005
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    normalize_observations: bool = True
    normalize_rewards: bool = True


@dataclass(frozen=True, slots=True)
class NetworkConfig:
    """The policy network's hidden layers (Swish between them)."""

    hidden: tuple[int, ...] = (128, 128)


@dataclass(frozen=True, slots=True)
class TrainConfig:
    """Everything `hil.learn.train.train` needs.

    Attributes:
        seed: Seed of every random draw of the run.
        total_steps: Agent decisions to train for.
        n_envs: Environments stepped side by side.
        threads: torch CPU threads.
        env: The environment.
        ppo: PPO hyper-parameters.
        network: The network's shape.

    The ``[latency_randomization]`` and ``[env.pipeline]`` tables live in ``env``
    (`EnvConfig.latency_randomization`, `EnvConfig.pipeline`): the environment flies them.
    """

    seed: int = 0
    total_steps: int = 1_500_000
    n_envs: int = 16
    threads: int = 1
    env: EnvConfig = field(default_factory=EnvConfig)
    ppo: PpoConfig = field(default_factory=PpoConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    @property
    def latency_randomization(self) -> LatencyRandomization | None:
        """What each episode's ``[pipeline]`` is drawn from (None: off), the env's."""
        return self.env.latency_randomization


#: The range of every number of a training config, by the key its messages name
#: (docs/learning.md shows this table).
TRAIN_BOUNDS: dict[str, Bound] = {
    "[train] seed": SEED,
    "[train] total_steps": Bound(1, 10**10, "steps", "", integer=True),
    "[train] n_envs": Bound(1, 256, "", "", integer=True),
    "[train] threads": Bound(1, 64, "", "", integer=True),
    "[env] latency_s": Bound(0.0, 1.0, "s", ""),
    "[env] speed_mps": Bound(
        0.0, HORIZONTAL_LIMIT_MPS, "m/s", "DJI horizontal limit", lo_open=True
    ),
    "[ppo] learning_rate": Bound(0.0, 1.0, "", "", lo_open=True),
    "[ppo] learning_rate_final": Bound(0.0, 1.0, "", ""),
    "[ppo] n_steps": Bound(2, 1_000_000, "steps", "per environment and update", integer=True),
    "[ppo] batch_size": Bound(2, 10_000_000, "", "at most n_steps x n_envs", integer=True),
    "[ppo] n_epochs": Bound(1, 100, "", "", integer=True),
    "[ppo] gamma": Bound(0.0, 1.0, "", "", lo_open=True),
    "[ppo] gae_lambda": Bound(0.0, 1.0, "", ""),
    "[ppo] clip_range": Bound(0.0, 1.0, "", "", lo_open=True),
    "[ppo] ent_coef": Bound(0.0, 1.0, "", ""),
    "[ppo] vf_coef": Bound(0.0, 10.0, "", ""),
    "[ppo] max_grad_norm": Bound(0.0, 100.0, "", "", lo_open=True),
    "[network] hidden: each": Bound(1, 1024, "units", "", integer=True),
    "[network] hidden: length": Bound(1, 4, "layers", "", integer=True),
    "[env] scenarios: length": Bound(1, 1000, "scenarios", "", integer=True),
}


def _bounded(key: str) -> Checker[Any]:
    # The values pass on as written (they are recorded in the policy file's metadata).
    return as_given(TRAIN_BOUNDS[key].check)


def _choice(*names: str) -> Checker[str]:
    return choice(names, expected=" or ".join(repr(n) for n in names))


def _length(key: str) -> tuple[int, int]:
    bound = TRAIN_BOUNDS[key]
    return int(bound.lo), int(bound.hi)


_STR = text(nonempty=True, strip=False)
_N_SCENARIOS = _length("[env] scenarios: length")
_STRINGS = list_of(
    _STR,
    min_len=_N_SCENARIOS[0],
    max_len=_N_SCENARIOS[1],
    expected=f"a non-empty list of at most {_N_SCENARIOS[1]} scenario names or paths",
)
_WIDTH = TRAIN_BOUNDS["[network] hidden: each"]
_N_LAYERS = _length("[network] hidden: length")
_WIDTHS = list_of(
    _WIDTH.check,
    min_len=_N_LAYERS[0],
    max_len=_N_LAYERS[1],
    expected=f"a list of 1-{_N_LAYERS[1]} layer widths, integers in {_WIDTH.interval}",
)

_FIELDS: dict[str, dict[str, Checker[Any]]] = {
    "train": {
        "seed": _bounded("[train] seed"),
        "total_steps": _bounded("[train] total_steps"),
        "n_envs": _bounded("[train] n_envs"),
        "threads": _bounded("[train] threads"),
    },
    "env": {
        "scenarios": _STRINGS,
        "observation": _choice("paper", "extended"),
        "latency_s": _bounded("[env] latency_s"),
        "reward": _STR,
        "geometry": _choice("linear", "exact"),
        "speed_mps": _bounded("[env] speed_mps"),
        "episode_end": _choice("handover", "touchdown"),
    },
    "ppo": {
        **{
            key: _bounded(f"[ppo] {key}")
            for key in (
                "learning_rate",
                "learning_rate_final",
                "n_steps",
                "batch_size",
                "n_epochs",
                "gamma",
                "gae_lambda",
                "clip_range",
                "ent_coef",
                "vf_coef",
                "max_grad_norm",
            )
        },
        "normalize_observations": boolean,
        "normalize_rewards": boolean,
    },
    "network": {"hidden": _WIDTHS},
    "latency_randomization": LATENCY_RANDOM_KEYS,
}

#: The sub-tables of a table, with their keys' checkers: ``[env.pipeline]`` holds
#: the scenario's ``[pipeline]`` keys (docs/budget.md), fixed for every episode.
_NESTED: dict[str, dict[str, dict[str, Checker[Any]]]] = {"env": {"pipeline": PIPELINE_KEYS}}


def _checked(doc: dict[str, Any], source: str) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for name in doc:  # in the document's order: its first problem is reported
        fields = _FIELDS.get(name)
        if fields is None:
            raise TrainConfigError(
                source,
                name,
                "one of [" + "], [".join(_FIELDS) + "]",
                None,
                found_text=f"unknown table [{name}]",
            )
        table = sub_table(source, doc, name, TrainConfigError)
        nested = _NESTED.get(name, {})
        known = "one of " + ", ".join([*fields, *nested])
        out[name] = read_table(
            source, name, table, fields, TrainConfigError, known=known, skip=nested
        )
        for key, keys in nested.items():
            if key in table:  # a sub-table: [env.pipeline]
                where = f"{name}.{key}"
                inner = sub_table(source, table, key, TrainConfigError, section=where)
                known = "one of " + ", ".join(keys)
                out[name][key] = read_table(
                    source, where, inner, keys, TrainConfigError, known=known
                )
    return out


def parse_train_config(text: str, source: str = "<string>") -> TrainConfig:
    """Parse a training config document.

    Args:
        text: TOML.
        source: Where it came from (for errors).

    Returns:
        The config, defaults filled in.

    Raises:
        TrainConfigError: Unknown key, wrong type, impossible value, bad TOML.
    """
    doc = _checked(parse_toml(text, source, TrainConfigError), source)
    base = TrainConfig()
    env_values = dict(doc.get("env", {}))  # lists come as tuples (list_of)
    env_values.setdefault("scenarios", base.env.scenarios)
    if "pipeline" in env_values:
        env_values["pipeline"] = PipelineParams(**env_values["pipeline"])
    if "latency_randomization" in doc:
        if "pipeline" in env_values:
            raise TrainConfigError(
                source,
                "[latency_randomization]",
                "no [env.pipeline] beside it (fixed knobs or drawn ones)",
                None,
                found_text="both tables",
            )
        try:
            rand = latency_randomization(doc["latency_randomization"])
        except ValueError as exc:
            raise TrainConfigError(
                source, "[latency_randomization]", "valid values", None, found_text=str(exc)
            ) from None
        env_values["latency_randomization"] = rand
    try:
        env = EnvConfig(**env_values)
    except ValueError as exc:
        raise TrainConfigError(source, "[env]", "valid values", None, found_text=str(exc)) from None
    ppo = replace(base.ppo, **doc.get("ppo", {}))
    network = NetworkConfig(**doc.get("network", {}))
    train = doc.get("train", {})
    config = replace(base, **train, env=env, ppo=ppo, network=network)
    if config.ppo.batch_size > config.ppo.n_steps * config.n_envs:
        raise TrainConfigError(
            source, "[ppo] batch_size", "at most n_steps x n_envs", config.ppo.batch_size
        )
    return config


def load_train_config(path: str | os.PathLike[str] | None) -> TrainConfig:
    """Read a training config file (None: the defaults).

    Args:
        path: The TOML file.

    Returns:
        The config.

    Raises:
        TrainConfigError: Missing or unreadable file, or a bad document.
    """
    if path is None:
        return TrainConfig()
    source, text = read_toml_text(path, TrainConfigError)
    return parse_train_config(text, source)


def config_to_dict(config: TrainConfig) -> dict[str, Any]:
    """The config as plain data (recorded in the policy file's metadata)."""

    def plain(obj: Any) -> dict[str, Any]:
        return {
            f.name: (list(v) if isinstance(v := getattr(obj, f.name), tuple) else v)
            for f in fields(obj)
        }

    tables = ("env", "ppo", "network")
    top = {k: v for k, v in plain(config).items() if k not in tables}
    env = plain(config.env)
    del env["latency_randomization"]  # its own table, below
    if config.env.pipeline is not None:
        env["pipeline"] = pipeline_table(config.env.pipeline)
    out = {
        "train": top,
        "env": env,
        "ppo": plain(config.ppo),
        "network": plain(config.network),
    }
    if config.latency_randomization is not None:  # absent when off: metadata unchanged
        out["latency_randomization"] = plain(config.latency_randomization)
    return out
