"""The detector training config: ``hil train-detector --config FILE`` (TOML).

```toml
[train]
seed = 0               # every image and every weight derives from it
images = 16000         # training images rendered (each seen once an epoch)
val_images = 800       # held-out images for the curve (their own seed stream)
epochs = 5
batch_size = 32
learning_rate = 2e-3   # Adam, cosine decay to 1/20 of it
threads = 1            # torch CPU threads (determinism holds per thread count)
workers = 2            # processes rendering the images (the images do not depend on it)

[data]                 # hil.learn.detector_data.DataConfig
grounds = ["asphalt", "grass", "sand", "red-clay"]
texture_seed = 0       # stream s (0 training, 1 held out) draws seeds from 1000 s on
texture_seeds = 20     # ground-texture seeds per ground and stream
negative_share = 0.12  # images whose platform is out of view
object_share = 0.6     # images with random distractors and shadows

[network]
widths = [24, 48, 64, 96]  # channels at strides 4, 8, 16, 32
head = 48

[export]
score_threshold = 0.3  # the sidecar's: a centre scoring less is no detection (a
                       #   candidate, with [refine])

[refine]               # optional: train a second stage (hil.detect.refine) too
frames = 4000          # full frames whose windows it learns from (seed stream 2)
val_frames = 800       # held-out frames scoring the whole detector (stream 3)
epochs = 16
batch_size = 128
learning_rate = 2e-3
size = 64              # window side as the second stage sees it (a multiple of 16)
context = 2.5          # window side over the candidate's longer side
min_side = 32          # the least window side, frame pixels
candidates = 3         # the first stage's best boxes looked at again
score_threshold = 0.3  # the sidecar's: both stages' scores multiplied, the least
```

Every table and key is optional (without ``[refine]``, one stage is trained); every
number has a range (`DETECTOR_TRAIN_BOUNDS`); an unknown key, a wrong type or a value
out of range is one line naming the file, the key, the range and the value.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, fields, replace
from typing import Any

from hil.detect.crop import WindowSettings
from hil.errors import SourceError
from hil.learn.detector_data import DataConfig
from hil.sim.texture import GROUNDS
from hil.tomlfile import parse_toml, read_toml_text
from hil.tomltable import (
    SEED,
    Bound,
    Checker,
    as_given,
    choice,
    list_of,
    read_sections,
)

__all__ = [
    "DETECTOR_TRAIN_BOUNDS",
    "DetectorNetworkConfig",
    "DetectorTrainConfig",
    "DetectorTrainConfigError",
    "RefineConfig",
    "load_detector_train_config",
    "parse_detector_train_config",
]


class DetectorTrainConfigError(SourceError):
    """A detector training config with an unknown key or an impossible value."""

    kind = "detector training config"


@dataclass(frozen=True, slots=True)
class DetectorNetworkConfig:
    """The network's shape (`hil.learn.detector_net.HelipadNet`)."""

    widths: tuple[int, int, int, int] = (24, 48, 64, 96)
    head: int = 48


@dataclass(frozen=True, slots=True)
class RefineConfig:
    """The second stage's training (`hil.learn.refine_train`).

    Attributes:
        frames: Full frames its training windows are cut from.
        val_frames: Held-out frames the whole detector is scored on each epoch.
        epochs: Passes over the windows.
        batch_size: Windows a step.
        learning_rate: Adam's initial learning rate.
        score_threshold: The exported sidecar's least product of the two scores.
        window: Which windows, and how they are cut.
    """

    frames: int = 4000
    val_frames: int = 800
    epochs: int = 16
    batch_size: int = 128
    learning_rate: float = 2e-3
    score_threshold: float = 0.3
    window: WindowSettings = field(default_factory=WindowSettings)


@dataclass(frozen=True, slots=True)
class DetectorTrainConfig:
    """Everything `hil.learn.detector_train.train_detector` needs.

    Attributes:
        seed: Seed of every random draw.
        images: Training images.
        val_images: Held-out images scored after each epoch.
        epochs: Passes over the training images.
        batch_size: Images a step.
        learning_rate: Adam's initial learning rate.
        threads: torch CPU threads.
        workers: Rendering processes.
        score_threshold: The exported sidecar's score threshold.
        data: What the images are drawn from.
        network: The network's shape.
        refine: The second stage's training, or None for one stage.
    """

    seed: int = 0
    images: int = 16000
    val_images: int = 800
    epochs: int = 5
    batch_size: int = 32
    learning_rate: float = 2e-3
    threads: int = 1
    workers: int = 2
    score_threshold: float = 0.3
    data: DataConfig = field(default_factory=DataConfig)
    network: DetectorNetworkConfig = field(default_factory=DetectorNetworkConfig)
    refine: RefineConfig | None = None


#: The range of every number, by the key its messages name.
DETECTOR_TRAIN_BOUNDS: dict[str, Bound] = {
    "[train] seed": SEED,
    "[train] images": Bound(8, 200_000, "images", "", integer=True),
    "[train] val_images": Bound(8, 50_000, "images", "", integer=True),
    "[train] epochs": Bound(1, 1000, "", "", integer=True),
    "[train] batch_size": Bound(1, 1024, "images", "", integer=True),
    "[train] learning_rate": Bound(0.0, 1.0, "", "", lo_open=True),
    "[train] threads": Bound(1, 64, "", "", integer=True),
    "[train] workers": Bound(1, 64, "processes", "", integer=True),
    "[network] widths: each": Bound(4, 512, "channels", "", integer=True),
    "[network] head": Bound(4, 512, "channels", "", integer=True),
    "[export] score_threshold": Bound(0.0, 1.0, "", "", lo_open=True),
    "[data] texture_seed": SEED,
    "[data] texture_seeds": Bound(1, 1000, "seeds", "", integer=True),
    "[data] negative_share": Bound(0.0, 1.0, "", ""),
    "[data] object_share": Bound(0.0, 1.0, "", ""),
    "[refine] frames": Bound(8, 200_000, "frames", "", integer=True),
    "[refine] val_frames": Bound(8, 50_000, "frames", "", integer=True),
    "[refine] epochs": Bound(1, 1000, "", "", integer=True),
    "[refine] batch_size": Bound(1, 4096, "windows", "", integer=True),
    "[refine] learning_rate": Bound(0.0, 1.0, "", "", lo_open=True),
    "[refine] score_threshold": Bound(0.0, 1.0, "", "", lo_open=True),
    "[refine] size": Bound(16, 256, "pixels", "", integer=True),
    "[refine] context": Bound(1.0, 20.0, "", ""),
    "[refine] min_side": Bound(1, 4096, "pixels", "", integer=True),
    "[refine] candidates": Bound(1, 32, "", "", integer=True),
}


def _bounded(key: str) -> Checker[Any]:
    return as_given(DETECTOR_TRAIN_BOUNDS[key].check)


_WIDTH = DETECTOR_TRAIN_BOUNDS["[network] widths: each"]
_FIELDS: dict[str, dict[str, Checker[Any]]] = {
    "train": {
        key: _bounded(f"[train] {key}")
        for key in (
            "seed",
            "images",
            "val_images",
            "epochs",
            "batch_size",
            "learning_rate",
            "threads",
            "workers",
        )
    },
    "network": {
        "widths": list_of(
            _WIDTH.check,
            min_len=4,
            max_len=4,
            expected=f"a list of 4 channel counts, integers in {_WIDTH.interval}",
        ),
        "head": _bounded("[network] head"),
    },
    "export": {"score_threshold": _bounded("[export] score_threshold")},
    "data": {
        "grounds": list_of(
            choice(GROUNDS, expected=" or ".join(repr(g) for g in GROUNDS)),
            min_len=1,
            max_len=len(GROUNDS),
            expected="a non-empty list of ground names: " + ", ".join(GROUNDS),
        ),
        "texture_seed": _bounded("[data] texture_seed"),
        "texture_seeds": _bounded("[data] texture_seeds"),
        "negative_share": _bounded("[data] negative_share"),
        "object_share": _bounded("[data] object_share"),
    },
    "refine": {
        key: _bounded(f"[refine] {key}")
        for key in (
            "frames",
            "val_frames",
            "epochs",
            "batch_size",
            "learning_rate",
            "score_threshold",
            "size",
            "context",
            "min_side",
            "candidates",
        )
    },
}
_WINDOW_KEYS = ("size", "context", "min_side", "candidates")


def parse_detector_train_config(text: str, source: str = "<string>") -> DetectorTrainConfig:
    """Parse a detector training config document.

    Args:
        text: TOML.
        source: Where it came from (for errors).

    Returns:
        The config, defaults filled in.

    Raises:
        DetectorTrainConfigError: Unknown key, wrong type, impossible value, bad TOML.
    """
    doc = parse_toml(text, source, DetectorTrainConfigError)
    tables = "one of the tables " + ", ".join(f"[{name}]" for name in _FIELDS)
    _, values = read_sections(source, doc, {}, _FIELDS, DetectorTrainConfigError, known=tables)
    base = DetectorTrainConfig()
    network = replace(base.network, **values.get("network", {}))
    data = replace(base.data, **values.get("data", {}))
    refine = None
    if "refine" in doc:
        table = dict(values.get("refine", {}))
        if table.get("size", 64) % 16:
            raise DetectorTrainConfigError(
                source, "[refine] size", "a multiple of 16 pixels", table["size"]
            )
        window = WindowSettings(**{k: table.pop(k) for k in _WINDOW_KEYS if k in table})
        refine = RefineConfig(**table, window=window)
    return replace(
        base,
        **values.get("train", {}),
        **values.get("export", {}),
        data=data,
        network=network,
        refine=refine,
    )


def load_detector_train_config(path: str | os.PathLike[str] | None) -> DetectorTrainConfig:
    """Read a detector training config file (None: the defaults).

    Raises:
        DetectorTrainConfigError: Missing or unreadable file, or a bad document.
    """
    if path is None:
        return DetectorTrainConfig()
    source, text = read_toml_text(path, DetectorTrainConfigError)
    return parse_detector_train_config(text, source)


def detector_config_to_dict(config: DetectorTrainConfig) -> dict[str, Any]:
    """The config as plain data, in its TOML tables (recorded beside the model)."""
    top = {f.name: getattr(config, f.name) for f in fields(config)}
    network = top.pop("network")
    score = top.pop("score_threshold")
    data = top.pop("data")
    refine = top.pop("refine")
    out: dict[str, Any] = {
        "train": top,
        "data": {f.name: _plain(getattr(data, f.name)) for f in fields(data)},
        "network": {"widths": list(network.widths), "head": network.head},
        "export": {"score_threshold": score},
    }
    if refine is not None:
        table = {f.name: getattr(refine, f.name) for f in fields(refine) if f.name != "window"}
        window = refine.window
        out["refine"] = table | {f.name: getattr(window, f.name) for f in fields(window)}
    return out


def _plain(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value
