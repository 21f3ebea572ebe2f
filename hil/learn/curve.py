"""A training run's learning curve: one CSV row per evaluation, and its two-axis plot.

`hil train` (PPO) and `hil train-detector` both write their curve as CSV beside the
model and plot it as PNG: a loss or return on the left axis, rates on the right
(0-1), against the training done so far.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Series", "plot_curve", "write_curve"]


@dataclass(frozen=True, slots=True)
class Series:
    """One line of the plot.

    Attributes:
        key: The curve's column.
        label: Its legend text.
        colour: A matplotlib colour.
        style: A matplotlib format (``"o-"``: dots joined by lines).
    """

    key: str
    label: str
    colour: str
    style: str = "-"


def write_curve(
    path: str | os.PathLike[str], curve: list[dict[str, float]], fields: Sequence[str]
) -> None:
    """Write the curve as CSV, ``fields`` in order, six significant digits."""
    with Path(path).open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(fields))
        writer.writeheader()
        for row in curve:
            writer.writerow({k: f"{row[k]:.6g}" for k in fields})


def plot_curve(
    path: str | os.PathLike[str],
    curve: list[dict[str, float]],
    *,
    title: str,
    x: tuple[str, float, str],
    left: tuple[Series, str],
    right: tuple[Sequence[Series], str],
) -> None:
    """Plot a curve: one series on the left axis, rates (0-1) on the right.

    Args:
        path: The PNG to write.
        curve: The rows.
        title: The plot's title.
        x: ``(key, divisor, axis label)`` of the horizontal axis.
        left: The left axis' series and axis label.
        right: The right axis' series and axis label.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x_key, divisor, x_label = x
    xs = [r[x_key] / divisor for r in curve]
    fig, ax = plt.subplots(figsize=(7.0, 4.0), dpi=110)
    series, label = left
    ax.plot(
        xs, [r[series.key] for r in curve], series.style, color=series.colour, label=series.label
    )
    ax.set_xlabel(x_label)
    ax.set_ylabel(label, color=series.colour)
    ax.grid(alpha=0.3)
    ax2 = ax.twinx()
    rates, label = right
    for s in rates:
        ax2.plot(xs, [r[s.key] for r in curve], s.style, color=s.colour, label=s.label)
    ax2.set_ylim(0.0, 1.02)
    if len(rates) == 1:
        ax2.set_ylabel(label, color=rates[0].colour)
    else:
        ax2.set_ylabel(label)
        ax2.legend(loc="center right")
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
