"""ONNX detectors the tests build themselves, and the YOLO layouts encoded by hand.

`encode` writes boxes in one of the four output layouts the way each exporter does
(docs/detectors.md), so the decoder is checked against an encoding we control.
`constant_detector` is a graph whose output is a fixed tensor (plus 0 x the input, so
the input is used); `red_detector` is a real one: it thresholds redness, takes the
bounding box of the red pixels and writes it in the YOLOv8 layout (two classes, two
anchors: the box, and a near copy scoring less that NMS must drop).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OPSET = 13


def encode(layout, boxes, scores, classes, n_classes, *, input_w, input_h, normalized=False):
    """Rows of ``boxes`` (N x 4, xyxy input pixels) in a layout's output tensor."""
    boxes = np.asarray(boxes, np.float64).reshape(-1, 4)
    scores = np.asarray(scores, np.float64).reshape(-1)
    classes = np.asarray(classes, np.int64).reshape(-1)
    if normalized:
        boxes = boxes / np.array([input_w, input_h, input_w, input_h])
    if layout == "plain":
        rows = np.column_stack([boxes, scores, classes.astype(np.float64)])
        return rows
    cx = (boxes[:, 0] + boxes[:, 2]) / 2
    cy = (boxes[:, 1] + boxes[:, 3]) / 2
    w = boxes[:, 2] - boxes[:, 0]
    h = boxes[:, 3] - boxes[:, 1]
    n = len(boxes)
    if layout == "yolov5":
        # Objectness and class probability whose product is the score.
        root = np.sqrt(scores)
        per_class = np.tile(root[:, None] * 0.5, (1, n_classes))
        per_class[np.arange(n), classes] = root
        rows = np.column_stack([cx, cy, w, h, root, per_class])
        return rows[None]
    per_class = np.tile(scores[:, None] * 0.5, (1, n_classes))
    per_class[np.arange(n), classes] = scores
    if layout == "darknet":
        # OpenCV's region layer: the class columns are objectness x probability already.
        return np.column_stack([cx, cy, w, h, scores, per_class])
    rows = np.column_stack([cx, cy, w, h, per_class])
    return rows.T[None]  # yolov8: [1, 4 + C, A]


def _save(model, path):
    onnx.checker.check_model(model)
    Path(path).write_bytes(model.SerializeToString())
    return Path(path)


def constant_detector(path, value, *, input_shape=(1, 3, 64, 96), elem=TensorProto.FLOAT):
    """A graph ``images -> output0`` whose output is ``value`` whatever the image."""
    value = np.asarray(value, np.float32)
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
        helper.make_node("Add", ["constant", "nothing"], ["output0"]),
    ]
    init = [
        numpy_helper.from_array(value, "constant"),
        numpy_helper.from_array(np.zeros((), np.float32), "zero"),
    ]
    if elem == TensorProto.FLOAT16:
        nodes.insert(0, helper.make_node("Cast", ["images16"], ["images"], to=TensorProto.FLOAT))
        inp = helper.make_tensor_value_info("images16", elem, list(input_shape))
    else:
        inp = helper.make_tensor_value_info("images", elem, list(input_shape))
    out = helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(value.shape))
    graph = helper.make_graph(nodes, "constant", [inp], [out], init)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    return _save(model, path)


def write_sidecar(onnx_path, text):
    sidecar = Path(str(onnx_path) + ".toml")
    sidecar.write_text(text, encoding="utf-8")
    return sidecar


RED_SIDECAR = """\
[input]
width = {width}
height = {height}
channels = "rgb"
resize = "letterbox"

[output]
layout = "yolov8"
class_index = 1
score_threshold = 0.5
iou_threshold = 0.5
"""


def red_detector(path, *, width=640, height=384, threshold=0.3, pool=2, min_pixels=12):
    """A hand-set helipad finder, exported in the YOLOv8 layout with its sidecar.

    images [1, 3, H, W] (RGB, 0-1) -> 2x2 average pool (noise) -> red = R - max(G, B)
    > threshold -> the bounding box of the red pixels and a score that reaches 1 at
    ``min_pixels`` pooled red pixels. Output [1, 4 + 2, 2]: class 0 is a decoy at a
    tenth of the score, class 1 the helipad; anchor 1 is the box shifted by one
    pixel at 0.9 of the score (NMS drops it).
    """
    h, w = height // pool, width // pool
    big = float(10 * max(width, height))
    f = np.float32
    consts = {
        "xs": np.arange(w, dtype=f),
        "ys": np.arange(h, dtype=f),
        "one": np.array(1.0, f),
        "big": np.array(big, f),
        "thr": np.array(threshold, f),
        "pool": np.array(float(pool), f),
        "half": np.array(0.5, f),
        "count_scale": np.array(float(h * w) / min_pixels, f),
        "decoy": np.array(0.1, f),
        "shadow": np.array(0.9, f),
        "shift": np.array(1.0, f),
        "shape": np.array([1, 6, 1], np.int64),
        "vec": np.array([1], np.int64),
    }
    n = helper.make_node
    nodes = [
        n("AveragePool", ["images"], ["small"], kernel_shape=[pool, pool], strides=[pool, pool]),
        n("Split", ["small"], ["r", "g", "b"], axis=1),
        n("Max", ["g", "b"], ["gb"]),
        n("Sub", ["r", "gb"], ["redness"]),
        n("Greater", ["redness", "thr"], ["is_red"]),
        n("Cast", ["is_red"], ["mask"], to=TensorProto.FLOAT),
        n("ReduceMax", ["mask"], ["cols"], axes=[0, 1, 2], keepdims=0),
        n("ReduceMax", ["mask"], ["rows"], axes=[0, 1, 3], keepdims=0),
        n("ReduceMean", ["mask"], ["frac"], keepdims=0),
        n("Mul", ["frac", "count_scale"], ["count"]),
        n("Min", ["count", "one"], ["score"]),
    ]
    for axis, line in (("x", "cols"), ("y", "rows")):
        idx = "xs" if axis == "x" else "ys"
        nodes += [
            n("Mul", [idx, line], [f"{axis}_on"]),
            n("Sub", ["one", line], [f"{axis}_off"]),
            n("Mul", [f"{axis}_off", "big"], [f"{axis}_far"]),
            n("Add", [f"{axis}_on", f"{axis}_far"], [f"{axis}_lo_all"]),
            n("ReduceMin", [f"{axis}_lo_all"], [f"{axis}_lo_cell"], keepdims=0),
            n("ReduceMax", [f"{axis}_on"], [f"{axis}_hi_cell0"], keepdims=0),
            n("Add", [f"{axis}_hi_cell0", "one"], [f"{axis}_hi_cell"]),
            n("Mul", [f"{axis}_lo_cell", "pool"], [f"{axis}1"]),
            n("Mul", [f"{axis}_hi_cell", "pool"], [f"{axis}2"]),
            n("Add", [f"{axis}1", f"{axis}2"], [f"{axis}_sum"]),
            n("Mul", [f"{axis}_sum", "half"], [f"c{axis}"]),
            n("Sub", [f"{axis}2", f"{axis}1"], [f"{axis}_size"]),
        ]
    nodes += [
        n("Mul", ["score", "decoy"], ["p0"]),
        n("Reshape", ["cx", "vec"], ["cx1"]),
        n("Reshape", ["cy", "vec"], ["cy1"]),
        n("Reshape", ["x_size", "vec"], ["w1"]),
        n("Reshape", ["y_size", "vec"], ["h1"]),
        n("Reshape", ["p0", "vec"], ["p01"]),
        n("Reshape", ["score", "vec"], ["p11"]),
        n("Concat", ["cx1", "cy1", "w1", "h1", "p01", "p11"], ["col0"], axis=0),
        n("Reshape", ["col0", "shape"], ["anchor0"]),
        # The near copy: cx + 1 px, scores x 0.9.
        n("Add", ["cx1", "shift"], ["cx_shadow"]),
        n("Mul", ["p01", "shadow"], ["p0_shadow"]),
        n("Mul", ["p11", "shadow"], ["p1_shadow"]),
        n(
            "Concat",
            ["cx_shadow", "cy1", "w1", "h1", "p0_shadow", "p1_shadow"],
            ["col1"],
            axis=0,
        ),
        n("Reshape", ["col1", "shape"], ["anchor1"]),
        n("Concat", ["anchor0", "anchor1"], ["output0"], axis=2),
    ]
    init = [numpy_helper.from_array(v, k) for k, v in consts.items()]
    inp = helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, height, width])
    out = helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 6, 2])
    graph = helper.make_graph(nodes, "red_detector", [inp], [out], init)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    _save(model, path)
    write_sidecar(path, RED_SIDECAR.format(width=width, height=height))
    return Path(path)


def window_refiner(path, box, *, size=64, input_shape=None, columns=5):
    """A second stage ``windows [K, 3, S, S] -> refined [K, 5]`` the tests can predict.

    Each row's score is the window's mean (0-1: the part beyond the frame is black,
    so it says how much of the window is frame), its box the constant ``box``
    (``cx, cy, w, h`` in the window's unit square). ``columns`` other than 5 gives a
    misfit output.
    """
    shape = list(input_shape) if input_shape is not None else ["k", 3, size, size]
    rank = len(shape)
    n = helper.make_node
    nodes = [
        n("ReduceMean", ["windows"], ["mean"], axes=list(range(1, rank)), keepdims=0),
        n("Unsqueeze", ["mean", "axis1"], ["score"]),
        n("Mul", ["score", "zero"], ["nothing"]),
        n("Add", ["nothing", "box"], ["boxes"]),
        n("Concat", ["score", "boxes"], ["refined"], axis=1),
    ]
    init = [
        numpy_helper.from_array(np.array([1], np.int64), "axis1"),
        numpy_helper.from_array(np.zeros((), np.float32), "zero"),
        numpy_helper.from_array(np.asarray([box], np.float32)[:, : columns - 1], "box"),
    ]
    inp = helper.make_tensor_value_info("windows", TensorProto.FLOAT, shape)
    out = helper.make_tensor_value_info("refined", TensorProto.FLOAT, ["k", columns])
    graph = helper.make_graph(nodes, "window_refiner", [inp], [out], init)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    return _save(model, path)
