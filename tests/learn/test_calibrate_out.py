"""tools/calibrate_detection.py writes where it is told, never into the package (issue 33)."""

import pytest

from hil.learn.detection_config import DEFAULT_DETECTION_MODEL_PATH, load_detection_model

from ..tool_module import load_tool


@pytest.mark.slow
def test_by_default_it_writes_in_the_current_folder_and_leaves_the_shipped_model(
    tmp_path, monkeypatch, capsys
):
    shipped = DEFAULT_DETECTION_MODEL_PATH.read_bytes()
    monkeypatch.chdir(tmp_path)
    assert load_tool("calibrate_detection").main(["--samples", "100"]) == 0
    assert DEFAULT_DETECTION_MODEL_PATH.read_bytes() == shipped
    written = tmp_path / "detection_model.toml"
    assert f"wrote the detection model to {written.name}" in capsys.readouterr().out
    load_detection_model(written)  # a model file, as the shipped one
    # Again: the file is there now, so it needs --force (checked before any rendering).
    assert load_tool("calibrate_detection").main(["--samples", "100"]) == 2
    assert "--force" in capsys.readouterr().err


def test_an_out_in_a_missing_folder_is_one_line_before_any_work(tmp_path, capsys):
    assert load_tool("calibrate_detection").main(["--out", str(tmp_path / "nope" / "m.toml")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --out ")
    assert err.count("\n") == 1
