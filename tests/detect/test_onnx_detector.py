"""ONNX detectors built by the tests: each layout gives back its box, and misfits fail at load."""

from __future__ import annotations

import numpy as np
import onnxruntime as ort
import pytest
from onnx import TensorProto

from hil.cli import main
from hil.detect import DetectorDeviceError, DetectorFileError, DetectorSpecError, load_detector
from hil.detect.device import CUDA_PROVIDER, onnx_providers
from hil.detect.letterbox import fit_frame
from hil.detect.onnx_detector import OnnxDetector
from hil.detect.registry import NOT_SHIPPED

from .onnx_helpers import constant_detector, encode, write_sidecar

FRAME_W, FRAME_H = 1280, 720
IN_W, IN_H = 96, 64
#: In frame pixels; letterboxed to 96 x 64 (scale 0.075, 5 rows of padding above)
#: it is [30, 20, 54, 44]: exact in float32.
BOX = (400.0, 200.0, 720.0, 520.0)
HAS_CUDA = CUDA_PROVIDER in ort.get_available_providers()


def frame():
    return np.zeros((FRAME_H, FRAME_W, 3), np.uint8)


def build(tmp_path, layout, sidecar_extra="", *, n_classes=2, helipad=1, score=0.8, **graph):
    """A constant detector whose output holds BOX (class ``helipad``) and a decoy."""
    normalized = layout == "darknet"
    fit = fit_frame("letterbox", FRAME_W, FRAME_H, IN_W, IN_H)
    boxes = np.vstack([fit.to_input([BOX]), [[1.0, 1.0, 9.0, 9.0]]])
    decoy_class = 0 if helipad != 0 else n_classes - 1
    value = encode(
        layout,
        boxes,
        [score, 0.95],
        [helipad, decoy_class],
        n_classes,
        input_w=IN_W,
        input_h=IN_H,
        normalized=normalized,
    )
    path = constant_detector(tmp_path / f"{layout}.onnx", value, **graph)
    write_sidecar(path, f'[output]\nlayout = "{layout}"\nclass_index = {helipad}\n{sidecar_extra}')
    return path


@pytest.mark.parametrize("layout", ["darknet", "yolov5", "yolov8", "plain"])
def test_each_layout_finds_its_box_back_in_frame_pixels(tmp_path, layout):
    det = load_detector(str(build(tmp_path, layout)))
    assert isinstance(det, OnnxDetector)
    assert (det.input_size, det.device) == ((IN_W, IN_H), "cpu")
    assert det.providers == ["CPUExecutionProvider"]
    assert det.classes == (None if layout == "plain" else 2)
    found = det.detect(frame())
    assert found.found
    assert (found.xmin, found.ymin, found.xmax, found.ymax) == pytest.approx(BOX, abs=1e-3)
    assert found.confidence == pytest.approx(0.8, abs=1e-6)
    # The decoy belongs to the other class: it never counts.
    assert len(det.detect_all(frame())) == 1


def test_a_box_under_the_score_threshold_is_not_found(tmp_path):
    det = load_detector(str(build(tmp_path, "yolov8", "score_threshold = 0.9\n")))
    assert not det.detect(frame()).found


def test_float16_and_nhwc_inputs_are_fed_as_the_graph_declares_them(tmp_path):
    half = load_detector(str(build(tmp_path, "yolov8", elem=TensorProto.FLOAT16)))
    assert half.prepare(frame())[0].dtype == np.float16
    assert half.detect(frame()).found
    nhwc = build(tmp_path, "plain", input_shape=(1, IN_H, IN_W, 3))
    write_sidecar(nhwc, '[input]\nlayout = "nhwc"\n[output]\nlayout = "plain"\nclass_index = 1\n')
    det = load_detector(str(nhwc))
    assert det.prepare(frame())[0].shape == (1, IN_H, IN_W, 3)
    assert det.detect(frame()).found


def test_the_input_tensor_is_the_letterboxed_normalised_rgb_frame(tmp_path):
    det = load_detector(str(build(tmp_path, "yolov8", elem=TensorProto.FLOAT)))
    img = np.zeros((FRAME_H, FRAME_W, 3), np.uint8)
    img[..., 2] = 255  # pure red in BGR
    tensor, fit = det.prepare(img)
    assert tensor.shape == (1, 3, IN_H, IN_W)
    assert (fit.top, fit.bottom) == (5, 5)
    inside = tensor[0, :, fit.top : fit.top + fit.scaled_h]
    assert inside[0].min() == 1.0
    assert inside[1:].max() == 0.0
    assert tensor[0, :, 0].max() == pytest.approx(114 / 255)  # the padding


def misfit(tmp_path, message, sidecar, **graph):
    value = encode("yolov8", [[1, 1, 9, 9]], [0.9], [0], 1, input_w=IN_W, input_h=IN_H)
    path = constant_detector(tmp_path / "m.onnx", graph.pop("value", value), **graph)
    write_sidecar(path, sidecar)
    with pytest.raises(DetectorFileError) as info:
        load_detector(str(path))
    assert str(info.value) == message.format(path=path, sidecar=f"{path}.toml")


def test_a_graph_with_the_wrong_input_rank_fails_at_load_in_one_line(tmp_path):
    misfit(
        tmp_path,
        "detector file {path}: input images: expected a float image [1, 3, H, W] "
        "([input] layout 'nchw'), found float [1, 3, 64]",
        '[output]\nlayout = "yolov8"\n',
        input_shape=(1, 3, 64),
    )


def test_a_class_index_the_output_does_not_hold_fails_at_load_naming_the_sidecar(tmp_path):
    misfit(
        tmp_path,
        "detector file {sidecar}: [output] class_index: expected a class of the output: "
        "0..0 (1 in output output0 [1, 5, 1]), found 1",
        '[output]\nlayout = "yolov8"\nclass_index = 1\n',
    )


def test_an_output_that_is_not_the_declared_layout_fails_at_load(tmp_path):
    misfit(
        tmp_path,
        "detector file {path}: output output0: expected the yolov5 layout [1, A, 5 + C], "
        "found float [1, 5, 1] (1 values a box, no class)",
        '[output]\nlayout = "yolov5"\n',
    )


def test_an_input_size_the_graph_leaves_open_must_be_in_the_sidecar(tmp_path):
    misfit(
        tmp_path,
        "detector file {sidecar}: [input] width: expected the network's input width (the "
        "graph's input images [1, 3, h, w] leaves it open), found none",
        '[output]\nlayout = "yolov8"\n',
        input_shape=(1, 3, "h", "w"),
    )


def test_a_sidecar_size_other_than_the_graphs_fails_at_load(tmp_path):
    misfit(
        tmp_path,
        "detector file {sidecar}: [input] height: expected 64, the graph's input images "
        "[1, 3, 64, 96], found 60",
        '[input]\nheight = 60\n[output]\nlayout = "yolov8"\n',
    )


def test_an_output_name_the_graph_lacks_fails_at_load(tmp_path):
    misfit(
        tmp_path,
        "detector file {sidecar}: [output] name: expected one of the graph's outputs "
        "'output0', found 'boxes'",
        '[output]\nlayout = "yolov8"\nname = "boxes"\n',
    )


def test_a_file_that_is_not_onnx_fails_at_load(tmp_path):
    path = tmp_path / "junk.onnx"
    path.write_bytes(b"not a model")
    write_sidecar(path, '[output]\nlayout = "plain"\n')
    with pytest.raises(DetectorFileError, match=r"expected an ONNX model that onnxruntime can"):
        load_detector(str(path))
    with pytest.raises(DetectorFileError, match=r"found no such file$"):
        load_detector(str(tmp_path / "absent.onnx"))


def test_a_reserved_name_says_it_is_not_shipped_and_an_unknown_name_lists_the_choices(
    monkeypatch,
):
    monkeypatch.setitem(NOT_SHIPPED, "dronet", "the paper's DroNet weights are not public")
    with pytest.raises(DetectorSpecError) as info:
        load_detector("dronet")
    assert str(info.value) == (
        "bad detector: detector='dronet', expected one of 'cnn', 'fused', 'hsv', 'dronet' "
        "(not shipped yet), a plugin MODULE:FACTORY or a PATH.onnx: the paper's DroNet weights "
        "are not public"
    )
    with pytest.raises(
        DetectorSpecError, match=r"detector='yolo', expected one of 'cnn', 'fused', 'hsv'"
    ):
        load_detector("yolo")
    with pytest.raises(DetectorDeviceError, match=r"device='gpu', expected one of auto, cpu"):
        load_detector("hsv", "gpu")


def test_cuda_asked_where_onnxruntime_has_no_cuda_provider_is_an_error_auto_falls_back():
    providers, device, note = onnx_providers("auto", ["CPUExecutionProvider"])
    assert (providers, device) == (["CPUExecutionProvider"], "cpu")
    assert "no CUDAExecutionProvider" in note
    with pytest.raises(DetectorDeviceError, match=r"CUDAExecutionProvider is not available"):
        onnx_providers("cuda", ["CPUExecutionProvider"])
    cuda = onnx_providers("cuda", ["CUDAExecutionProvider", "CPUExecutionProvider"])
    assert cuda[:2] == (["CUDAExecutionProvider", "CPUExecutionProvider"], "cuda")


@pytest.mark.skipif(HAS_CUDA, reason="this onnxruntime has the CUDA provider")
def test_the_runner_refuses_device_cuda_where_onnxruntime_has_no_cuda_provider(tmp_path, capsys):
    path = build(tmp_path, "yolov8")
    args = ["node", "jetson-runner", "--scenario", "static", "--detector", str(path)]
    assert main([*args, "--device", "cuda"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bad device: device='cuda', expected a device onnxruntime")
    assert len(err.splitlines()) == 1


@pytest.mark.skipif(not HAS_CUDA, reason="no CUDAExecutionProvider (no NVIDIA GPU build here)")
def test_on_a_gpu_the_detector_runs_on_the_cuda_provider_and_finds_the_same_box(tmp_path):
    path = str(build(tmp_path, "yolov8"))
    gpu, cpu = load_detector(path, "cuda"), load_detector(path, "cpu")
    assert gpu.device == "cuda"
    assert gpu.providers[0] == "CUDAExecutionProvider"
    a, b = gpu.detect(frame()), cpu.detect(frame())
    assert (a.xmin, a.ymin, a.xmax, a.ymax) == pytest.approx((b.xmin, b.ymin, b.xmax, b.ymax))


@pytest.mark.parametrize(
    ("spec_file", "message"),
    [
        ("bad-sidecar", "error: detector file {p}.toml: [output] layout: expected one of"),
        ("no-sidecar", "error: detector file {p}.toml: expected a sidecar TOML beside {p}"),
    ],
    ids=["bad-sidecar", "no-sidecar"],
)
def test_hil_land_with_a_bad_detector_is_one_error_line_and_exit_2(
    tmp_path, capsys, spec_file, message
):
    path = build(tmp_path, "yolov8")
    sidecar = tmp_path / "yolov8.onnx.toml"
    if spec_file == "bad-sidecar":
        sidecar.write_text('[output]\nlayout = "ssd"\n')
    else:
        sidecar.unlink()
    assert main(["land", "--scenario", "static", "--detector", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message.format(p=path))
    assert len(err.splitlines()) == 1
    assert main(["land", "--scenario", "static", "--detector", "dronet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(
        "error: bad detector: detector='dronet', expected one of 'cnn', 'fused', 'hsv'"
    )
    assert len(err.splitlines()) == 1


def test_hil_up_refuses_a_bad_detector_or_device_in_one_line_before_starting_a_node(
    tmp_path, capsys
):
    assert main(["up", "--scenario", "static", "--detector", "dronet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: bad detector: detector='dronet'")
    assert len(err.splitlines()) == 1
    if not HAS_CUDA:
        path = str(build(tmp_path, "yolov8"))
        assert main(["up", "--scenario", "static", "--detector", path, "--device", "cuda"]) == 2
        assert "CUDAExecutionProvider is not available" in capsys.readouterr().err
