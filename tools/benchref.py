"""The machine's reference figure, printed by every ``tools/bench_*.py``.

Benchmarks on shared machines drift; a fixed workload measured in the same run lets
a reader scale the figures (a figure twice as slow on a machine whose reference is
also twice as slow is no regression).
"""

from __future__ import annotations

import os
import platform
import statistics
import time

import cv2
import numpy as np


def reference_figure() -> str:
    """Time a fixed Python loop and a fixed OpenCV blur; return a one-line summary."""
    return reference_line(*reference_ms())


def reference_line(py_ms: float, blur_ms: float) -> str:
    """The one-line summary of `reference_ms`'s two figures and the machine."""
    return (
        f"reference: python 1e6-iteration loop {py_ms:.1f} ms, "
        f"cv2 9x9 blur 1280x720 {blur_ms:.2f} ms "
        f"({platform.processor() or platform.machine()}, {os.cpu_count()} cpus, "
        f"cv2 {cv2.__version__}, numpy {np.__version__})"
    )


def reference_ms() -> tuple[float, float]:
    """The medians (ms) of a fixed Python 1e6 loop and of a cv2 9x9 blur of 1280x720."""

    def py_loop() -> None:
        acc = 0
        for i in range(1_000_000):
            acc += i * i % 7
        if acc < 0:
            raise AssertionError

    img = np.random.default_rng(0).integers(0, 255, (720, 1280, 3), dtype=np.uint8)

    def blur() -> None:
        cv2.GaussianBlur(img, (9, 9), 2.0)

    def med(fn: object, n: int) -> float:
        assert callable(fn)
        fn()
        out = []
        for _ in range(n):
            t = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t)
        return statistics.median(out) * 1e3

    return med(py_loop, 5), med(blur, 20)
