"""The HTML report's plots, made by matplotlib and returned as PNG bytes.

Figures are built with `matplotlib.figure.Figure` directly, never through pyplot:
no global state and no GUI backend, so they render the same (Agg) on a headless CI
machine and in a worker process.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from hil.report.suite import Suite
from hil.report.trace import Trace
from hil.results import LandingResult, Record, landings

__all__ = [
    "CdfClip",
    "altitude_pngs",
    "cdf_clip",
    "deviation_cdf_figure",
    "deviation_cdf_png",
    "latency_pngs",
    "trajectory_pngs",
]

#: Half the side of the 60x60 cm target, m.
TARGET_HALF_M = 0.3
#: The CDF's axis reaches at least the target's corner (half its diagonal), m ...
CDF_MIN_M = TARGET_HALF_M * math.sqrt(2.0)
#: ... and at most the 100x100 cm platform's corner: beyond it every landing is off
#: the platform, counted on the plot, its distance in the runs table, m.
CDF_MAX_M = 0.5 * math.sqrt(2.0)
#: The percentile of the touchdown deviations the axis is clipped at.
CDF_PERCENTILE = 95.0
#: The legend's columns under the CDF of a suite of more than 16 scenarios.
CDF_LEGEND_COLUMNS = 3
#: The budget of one processed frame at 8 FPS, ms.
FRAME_BUDGET_MS = 125.0
#: One panel's size, in: at `DPI` 360 px wide, so that two sit side by side
#: unshrunk on an 800 px page and three on a desktop's.
PANEL_W_IN = 4.0
PANEL_H_IN = 3.6
#: The PNGs' resolution, dots per inch (= px per inch at the page's 100 %).
DPI = 90


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _panel(width: float = PANEL_W_IN, height: float = PANEL_H_IN) -> tuple[Figure, Axes]:
    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


def _by_scenario(
    suite: Suite, records: Sequence[Record], traces: Sequence[Trace | None]
) -> dict[str, list[tuple[Record, Trace | None]]]:
    groups: dict[str, list[tuple[Record, Trace | None]]] = {s.name: [] for s in suite.scenarios}
    for record, trace in zip(records, traces, strict=True):
        groups.setdefault(record.scenario, []).append((record, trace))
    return groups


def _fly_aways(runs: Sequence[tuple[Record, Trace | None]]) -> str:
    n = sum(isinstance(r, LandingResult) and r.fly_away for r, _ in runs)
    return "" if not n else f", {n} fly-away" + ("" if n == 1 else "s")


def trajectory_pngs(
    suite: Suite, records: Sequence[Record], traces: Sequence[Trace | None]
) -> list[tuple[str, bytes]]:
    """Top-down paths of the aircraft (one colour per seed) and the platform (grey).

    One panel per scenario, each its own PNG (the page lays them out to its width,
    so none is shrunk below its size); a touchdown is a green dot inside the
    target, a red cross outside it; the title counts the fly-aways.

    Returns:
        (scenario, PNG bytes) in the suite's order.
    """
    panels = []
    for name, runs in _by_scenario(suite, records, traces).items():
        fig, ax = _panel()
        colours = _colours(len(runs))
        for (record, trace), colour in zip(runs, colours, strict=True):
            if trace is None or len(trace.t_s) == 0:
                continue
            ax.plot(trace.platform[:, 0], trace.platform[:, 1], color="0.55", lw=2.5, alpha=0.5)
            ax.plot(
                trace.uav[:, 0], trace.uav[:, 1], color=colour, lw=1.0, label=f"seed {record.seed}"
            )
            ax.plot(trace.uav[0, 0], trace.uav[0, 1], marker="^", color=colour, ms=5)
            ax.plot(trace.platform[-1, 0], trace.platform[-1, 1], marker="s", color="0.4", ms=7)
            if trace.touchdown is not None and isinstance(record, LandingResult):
                x, y = trace.touchdown
                if record.inside_target:
                    ax.plot(x, y, marker="o", color="tab:green", ms=6, mec="k", mew=0.5)
                else:
                    ax.plot(x, y, marker="x", color="tab:red", ms=8, mew=2)
        ax.set_title(f"{name}{_fly_aways(runs)}", fontsize=9)
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        if 0 < len(runs) <= 10 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="best")
        panels.append((name, _png(fig)))
    return panels


def altitude_pngs(
    suite: Suite, records: Sequence[Record], traces: Sequence[Trace | None]
) -> list[tuple[str, bytes]]:
    """Altitude against stream time, one panel (PNG) per scenario, one line per run.

    Returns:
        (scenario, PNG bytes) in the suite's order.
    """
    panels = []
    for name, runs in _by_scenario(suite, records, traces).items():
        fig, ax = _panel(height=3.0)
        colours = _colours(len(runs))
        for (record, trace), colour in zip(runs, colours, strict=True):
            if trace is None or len(trace.t_s) == 0:
                continue
            ax.plot(trace.t_s, trace.uav[:, 2], color=colour, lw=1.0, label=f"seed {record.seed}")
        ax.set_title(f"{name}: altitude", fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("height (m)")
        ax.set_ylim(bottom=0)
        ax.grid(True, alpha=0.3)
        panels.append((name, _png(fig)))
    return panels


@dataclass(frozen=True, slots=True)
class CdfClip:
    """Where the deviation CDF's axis ends, and what lies beyond it.

    Attributes:
        limit_m: The axis' right end: the deviations' `CDF_PERCENTILE`, kept
            within [`CDF_MIN_M`, `CDF_MAX_M`].
        beyond: Touchdowns farther than ``limit_m`` from the centre (off the plot).
        largest_m: The largest touchdown deviation (NaN: none landed).
        not_landed: Runs that did not touch down (never on the curve).
        basis: What set the limit: ``p95``, ``the target's corner`` (the
            percentile was inside it) or ``the platform's corner`` (beyond it).
    """

    limit_m: float
    beyond: int
    largest_m: float
    not_landed: int
    basis: str = "the target's corner"

    def note(self) -> str:
        """The overflow line printed on the plot, e.g. ``3 runs beyond 71 cm (max 9.1 m)``."""
        parts = []
        if self.beyond:
            runs = "run" if self.beyond == 1 else "runs"
            parts.append(
                f"{self.beyond} {runs} beyond {100 * self.limit_m:.0f} cm "
                f"(max {_metres(self.largest_m)})"
            )
        if self.not_landed:
            parts.append(f"{self.not_landed} did not land")
        return "; ".join(parts)


def cdf_clip(records: Sequence[Record]) -> CdfClip:
    """The axis limit of the deviation CDF and the count of runs beyond it.

    Args:
        records: The suite's records.

    Returns:
        The clip.
    """
    devs = np.array(
        [r.deviation_m for r in landings(records) if r.landed and math.isfinite(r.deviation_m)]
    )
    if devs.size == 0:
        return CdfClip(CDF_MIN_M, 0, math.nan, len(landings(records)))
    high = float(np.percentile(devs, CDF_PERCENTILE))
    limit = min(CDF_MAX_M, max(CDF_MIN_M, high))
    if high > CDF_MAX_M:
        basis = "the platform's corner"
    elif high < CDF_MIN_M:
        basis = "the target's corner"
    else:
        basis = f"p{CDF_PERCENTILE:.0f}"
    return CdfClip(
        limit_m=limit,
        beyond=int(np.sum(devs > limit)),
        largest_m=float(devs.max()),
        not_landed=sum(not r.landed for r in landings(records)),
        basis=basis,
    )


def deviation_cdf_figure(suite: Suite, records: Sequence[Record]) -> Figure:
    """Empirical CDF of the touchdown deviation, per scenario and over all runs.

    The curves are over all runs (a run that did not land never reaches the
    curve's top), so a curve's height at the target line reads as the success rate.
    The axis shows the body of the distribution (`cdf_clip`); the runs beyond it
    are counted in the title, and the legend sits outside the axes. A scenario
    none of whose runs landed is a line along 0, named so in the legend.
    """
    clip = cdf_clip(records)
    limit_cm = 100 * clip.limit_m
    names = [s.name for s in suite.scenarios]
    # One legend column holds about 18 entries beside a 4.5 in tall plot; more go
    # under it in three columns (beside it in two, the figure would be 900 px wide:
    # shrunk on an 800 px page).
    beside = len(names) <= 16
    rows = math.ceil((len(names) + 2) / CDF_LEGEND_COLUMNS)
    size = (8.5, 4.5) if beside else (8.0, 4.5 + 0.17 * rows)
    fig = Figure(figsize=size, layout="constrained")
    ax = fig.add_subplot()
    seen: set[str] = set()
    for name, colour in zip(names, _colours(len(names)), strict=True):
        mine = [r for r in records if r.scenario == name]
        _ecdf(ax, mine, colour, name, 1.2, limit_cm, ":" if colour in seen else "-")
        seen.add(colour)  # tab20 repeats past 20 scenarios: the repeat is dotted
    _ecdf(ax, records, "k", "all", 2.5, limit_cm)
    ax.axvline(
        100 * TARGET_HALF_M, color="tab:red", ls="--", lw=1, label="target half-width (30 cm)"
    )
    ax.set_xlabel("distance from the platform centre at touchdown (cm)")
    ax.set_ylabel("fraction of runs")
    ax.set_ylim(-0.02, 1.02)  # a line at 0 (none landed) shows above the axis
    ax.set_xlim(0, limit_cm)
    ax.grid(True, alpha=0.3)
    if beside:
        fig.legend(fontsize=8, loc="outside right upper")
    else:
        fig.legend(fontsize=8, loc="outside lower center", ncols=CDF_LEGEND_COLUMNS)
    # The overflow count is the title's second line: inside the axes it would sit
    # on the curves or the target line.
    note = clip.note()
    title = f"Deviation CDF (axis to {limit_cm:.0f} cm, {clip.basis})"
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=10)
    return fig


def deviation_cdf_png(suite: Suite, records: Sequence[Record]) -> bytes:
    """`deviation_cdf_figure` as PNG bytes."""
    return _png(deviation_cdf_figure(suite, records))


def _metres(value: float) -> str:
    return f"{100 * value:.0f} cm" if value < 1.0 else f"{value:.1f} m"


def _ecdf(
    ax: Axes,
    records: Sequence[Record],
    colour: str,
    label: str,
    lw: float,
    right_cm: float,
    ls: str = "-",
) -> None:
    n = len(records)
    devs = sorted(
        100 * r.deviation_m for r in landings(records) if r.landed and math.isfinite(r.deviation_m)
    )
    if not n:
        return
    if not devs:
        ax.plot([0, right_cm], [0, 0], color=colour, lw=lw, ls=ls, label=f"{label} (none landed)")
        return
    xs = np.repeat(np.array([0.0, *devs]), 2)[1:]
    ys = np.repeat(np.arange(len(devs) + 1) / n, 2)[:-1]
    # On to the axis' end, so that a curve's top level reads at the right edge.
    xs = np.append(xs, max(right_cm, xs[-1]))
    ys = np.append(ys, ys[-1])
    ax.plot(xs, ys, color=colour, lw=lw, ls=ls, label=label)


def latency_pngs(traces: Sequence[Trace | None]) -> list[tuple[str, bytes]]:
    """Histograms of the per-frame wall-clock latency of each pipeline stage.

    One panel (PNG) per stage, its p99 dashed; the frame budget (`FRAME_BUDGET_MS`)
    is the page's caption.

    Returns:
        (stage, PNG bytes); one panel saying so where no timings were recorded.
    """
    stages: dict[str, list[float]] = {}
    for trace in traces:
        if trace is None:
            continue
        for name, values in trace.latency_ms.items():
            stages.setdefault(name, []).extend(values.tolist())
    stages = {k: v for k, v in stages.items() if v}
    panels = []
    for name, samples in stages.items():
        fig, ax = _panel(width=3.8, height=3.0)
        data = np.array(samples)
        ax.hist(data, bins=40, color="tab:blue" if name != "total" else "tab:purple")
        p50, p99 = np.percentile(data, [50, 99])
        ax.axvline(p99, color="tab:red", ls="--", lw=1)
        ax.set_title(
            f"{name}: p50 {p50:.2f} ms, p99 {p99:.2f} ms, max {data.max():.2f} ms", fontsize=8
        )
        ax.set_xlabel("wall-clock per frame (ms)")
        ax.set_ylabel("frames")
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        panels.append((name, _png(fig)))
    if not panels:
        fig, ax = _panel(width=3.8, height=3.0)
        ax.text(0.5, 0.5, "no timings recorded", ha="center", va="center")
        panels.append(("none", _png(fig)))
    return panels


def _colours(n: int) -> list[str]:
    """``n`` distinct colours of the tab10/tab20 cycles."""
    from matplotlib import colormaps

    cmap = colormaps["tab10" if n <= 10 else "tab20"]
    return [_hex(cmap(i % cmap.N)) for i in range(n)]


def _hex(rgba: tuple[float, float, float, float]) -> str:
    r, g, b, _ = rgba
    return f"#{round(255 * r):02x}{round(255 * g):02x}{round(255 * b):02x}"
