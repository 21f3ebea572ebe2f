"""``hil train-detector``: deterministic from a seed, and what it writes flies."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import onnx
import pytest
import torch

from hil.cli import main
from hil.detect.onnx_detector import load_onnx_detector
from hil.learn.detector_config import (
    DetectorNetworkConfig,
    DetectorTrainConfig,
    DetectorTrainConfigError,
    parse_detector_train_config,
)
from hil.learn.detector_data import DataConfig, render_images
from hil.learn.detector_train import train_detector

from ..json_contract import check_documented

TINY = DetectorTrainConfig(
    images=24,
    val_images=8,
    epochs=2,
    batch_size=8,
    workers=1,
    data=DataConfig(grounds=("grass",), texture_seeds=1),
    network=DetectorNetworkConfig((4, 8, 8, 8), 8),
)

TINY_TOML = """
[train]
images = 24
val_images = 8
epochs = 1
batch_size = 8
workers = 1
[data]
grounds = ["grass"]
texture_seeds = 1
[network]
widths = [4, 8, 8, 8]
head = 8
"""


def _weights(net):
    return [p.detach().clone() for p in net.state_dict().values()]


def test_the_same_seed_trains_the_same_weights_and_another_seed_others():
    a = train_detector(TINY)
    b = train_detector(TINY)
    c = train_detector(DetectorTrainConfig(**{**_fields(TINY), "seed": 1}))
    assert all(torch.equal(x, y) for x, y in zip(_weights(a.net), _weights(b.net), strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(_weights(a.net), _weights(c.net), strict=True))
    assert [r["loss"] for r in a.curve] == [r["loss"] for r in b.curve]
    assert len(a.curve) == 2
    assert a.curve[1]["images_seen"] == 2 * 24


def _fields(config):
    return {f: getattr(config, f) for f in config.__dataclass_fields__}


def test_rendering_in_two_processes_gives_the_images_of_one():
    data = DataConfig(grounds=("grass",), texture_seeds=1)
    one = render_images(5, 0, 7, workers=1, data=data, chunk=4)  # two chunks
    two = render_images(5, 0, 7, workers=2, data=data, chunk=4)
    assert np.array_equal(one.images, two.images)
    assert one.boxes == two.boxes


def test_hil_train_detector_writes_a_detector_that_loads_with_its_curve(tmp_path, capsys):
    config = tmp_path / "tiny.toml"
    config.write_text(TINY_TOML)
    out = tmp_path / "tiny.onnx"
    code = main(["train-detector", "--config", str(config), "-o", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    check_documented(summary)
    assert summary["onnx"] == str(out)
    assert {"recall", "precision", "false_positive_rate", "mean_iou"} <= set(summary["held_out"])
    assert (tmp_path / "tiny.csv").read_text().startswith("epoch,images_seen,loss")
    assert (tmp_path / "tiny.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    detector = load_onnx_detector(str(out), "cpu")
    assert detector.input_size == (320, 192)
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    training = json.loads(meta["hil_training"])
    assert training["config"]["train"]["images"] == 24
    assert "train-detector" in training["command"]
    again = subprocess.run(
        [sys.executable, "-m", "hil.cli", "train-detector", "-o", str(out)],
        capture_output=True, text=True, check=False, timeout=60,
    )  # fmt: skip
    assert again.returncode == 2
    assert again.stderr.strip().count("\n") == 0
    assert "exists" in again.stderr


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("[train]\nimages = 0\n", ("[train] images", "0")),
        ("[train]\nepochs = 1.5\n", ("[train] epochs",)),
        ("[network]\nwidths = [8, 8]\n", ("[network] widths", "4 channel counts")),
        ("[oops]\n", ("unknown section [oops]",)),
        ("[train]\nlearning_rate = 0\n", ("[train] learning_rate",)),
    ],
)
def test_a_bad_config_is_one_error_naming_the_key(text, words):
    with pytest.raises(DetectorTrainConfigError) as err:
        parse_detector_train_config(text, "bad.toml")
    message = str(err.value)
    assert "\n" not in message
    assert "bad.toml" in message
    for word in words:
        assert word in message


def test_a_refine_table_trains_a_second_stage_that_the_sidecar_names_and_the_slot_loads(
    tmp_path, capsys
):
    config = tmp_path / "two.toml"
    config.write_text(
        TINY_TOML
        + "[export]\nscore_threshold = 0.01\n"
        + "[refine]\nframes = 12\nval_frames = 8\nepochs = 2\nbatch_size = 8\nsize = 32\n"
    )
    out = tmp_path / "two.onnx"
    code = main(["train-detector", "--config", str(config), "-o", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    check_documented(summary)
    assert summary["refine_onnx"] == str(tmp_path / "two.refine.onnx")
    assert set(summary["first_stage_held_out"]) == set(summary["held_out"])
    header = (tmp_path / "two.refine.csv").read_text().splitlines()[0]
    assert header.startswith("epoch,windows_seen,loss,bce,l1,giou,val_recall")
    assert len((tmp_path / "two.refine.csv").read_text().splitlines()) == 3  # 2 epochs
    assert (tmp_path / "two.refine.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    detector = load_onnx_detector(str(out), "cpu")
    assert detector.refiner is not None
    assert detector.refiner.source == str(tmp_path / "two.refine.onnx")
    assert detector.refiner.settings.window.size == 32
    assert detector.sidecar.output.score_threshold == pytest.approx(0.01)
    meta = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    training = json.loads(meta["hil_training"])
    assert training["config"]["refine"]["frames"] == 12
    assert training["refine_final"]["epoch"] == 2
    found = detector.detect(np.zeros((720, 1280, 3), np.uint8))
    assert 0.0 <= found.confidence <= 1.0
