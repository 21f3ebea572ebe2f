"""The topic-map presets shipped with hil: the TOML files in ``hil/log/presets``.

A preset is found by listing its folder, as the built-in scenarios are
(`hil.sim.scenario.builtin_scenarios`): a new preset is one new file. ``--topic-map
NAME`` takes one (`hil.log.topic_map.load_topic_map`); the help texts and the
errors list them from here, the field-log presets sorted and `OWN_PRESET` (hil's
own logs, which are the defaults) last. Light to import: the CLI builds its help
from it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

__all__ = ["OWN_PRESET", "PRESETS", "field_presets", "preset_names", "preset_text"]

#: The preset of hil's own logs: the default topics, so listed last.
OWN_PRESET = "hil"


def _preset_dir() -> Path:
    return Path(str(resources.files("hil.log") / "presets"))


def field_presets() -> tuple[str, ...]:
    """The presets of other recorders' logs (every preset but `OWN_PRESET`), sorted."""
    return tuple(sorted(p.stem for p in _preset_dir().glob("*.toml") if p.stem != OWN_PRESET))


def preset_names() -> tuple[str, ...]:
    """Every shipped preset: `field_presets`, then `OWN_PRESET` where it is shipped."""
    own = (OWN_PRESET,) if (_preset_dir() / f"{OWN_PRESET}.toml").is_file() else ()
    return field_presets() + own


#: The presets, by ``--topic-map`` name, as the folder holds them when hil starts.
PRESETS: tuple[str, ...] = preset_names()


def preset_text(name: str) -> str:
    """The TOML text of a shipped preset (one of `PRESETS`)."""
    return (_preset_dir() / f"{name}.toml").read_text(encoding="utf-8")
