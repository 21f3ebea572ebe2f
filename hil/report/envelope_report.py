"""What ``hil envelope`` shows: the text grids, the heatmaps (matplotlib) and the HTML page.

Both heatmaps are drawn from the cells of the results document
(`hil.report.envelope.envelope_json`): the success rate (landings inside the paper's
60x60 cm target, over runs), annotated with the count and the Wilson 95 %
interval; and the mean deviation at touchdown, whose colour scale breaks at 30 cm,
half the target's side: green cells land within it on average, red ones beyond. A
cell with no touchdown is grey. Figures use matplotlib's `Figure` (Agg), as
`hil.report.plots`.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

from hil import __version__
from hil.report.plots import TARGET_HALF_M

__all__ = ["format_envelope", "heatmap_png", "render_envelope_html"]


def _grid(doc: Mapping[str, Any], key: str) -> np.ndarray:
    env = doc["envelope"]
    out = np.full((len(env["y"]["values"]), len(env["x"]["values"])), np.nan)
    for cell in doc["cells"]:
        value = cell[key]
        out[cell["j"], cell["i"]] = np.nan if value is None else value
    return out


def _cells(doc: Mapping[str, Any]) -> dict[tuple[int, int], Mapping[str, Any]]:
    return {(c["i"], c["j"]): c for c in doc["cells"]}


def _axis_title(axis: Mapping[str, Any]) -> str:
    unit = f", {axis['unit']}" if axis.get("unit") else ""
    return f"{axis['key']}{unit}"


def heatmap_png(doc: Mapping[str, Any]) -> bytes:
    """The success-rate and mean-deviation heatmaps of an envelope, as PNG bytes.

    Args:
        doc: The results document (`hil.report.envelope.envelope_json`).

    Returns:
        The PNG.
    """
    env = doc["envelope"]
    xs, ys = env["x"]["values"], env["y"]["values"]
    nx, ny = len(xs), len(ys)
    cells = _cells(doc)
    width = max(4.5, 0.85 * nx + 2.5)
    fig = Figure(figsize=(2 * width, max(3.8, 0.7 * ny + 2.2)), layout="constrained")
    seeds = len(env["seeds"])
    fig.suptitle(
        f"hil envelope {env['name']}: {env['scenario']}, {seeds} seed(s) a cell, "
        f"policy {env['policy']}, detector {env['detector']}"
    )
    rate = _grid(doc, "success_rate")
    dev_cm = 100 * _grid(doc, "mean_deviation_m")
    half_cm = 100 * TARGET_HALF_M
    top = max(2 * half_cm, float(np.nanmax(dev_cm)) if np.isfinite(dev_cm).any() else 0.0)
    panels = (
        ("success rate: inside the 60x60 cm target", rate, "RdYlGn", None, (0.0, 1.0)),
        (
            f"mean deviation at touchdown, cm (colour break: {half_cm:g} cm, half the target)",
            dev_cm,
            "RdYlGn_r",
            TwoSlopeNorm(vmin=0.0, vcenter=half_cm, vmax=top),
            None,
        ),
    )
    for k, (title, data, cmap, norm, limits) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1)
        ax.set_facecolor("0.8")  # cells without a value (no touchdown)
        masked = np.ma.masked_invalid(data)
        extra: dict[str, Any] = {"norm": norm} if norm is not None else {}
        if limits is not None:
            extra.update(vmin=limits[0], vmax=limits[1])
        image = ax.imshow(masked, origin="lower", cmap=cmap, aspect="auto", **extra)
        bar = fig.colorbar(image, ax=ax, shrink=0.9)
        if k == 0:
            bar.set_ticks([0, 0.25, 0.5, 0.75, 1.0], labels=["0%", "25%", "50%", "75%", "100%"])
        else:
            bar.ax.axhline(half_cm, color="k", lw=1.2)
        ax.set_title(title, fontsize=9)
        ax.set_xticks(range(nx), [f"{v:g}" for v in xs])
        ax.set_yticks(range(ny), [f"{v:g}" for v in ys])
        ax.set_xlabel(_axis_title(env["x"]))
        ax.set_ylabel(_axis_title(env["y"]))
        size = 8 if max(nx, ny) <= 6 else 6
        for (i, j), cell in cells.items():
            if k == 0:
                lo, hi = cell["ci95"]
                label = f"{cell['inside_target']}/{cell['runs']}\n{100 * lo:.0f}-{100 * hi:.0f}%"
            elif cell["mean_deviation_m"] is None:
                label = "no\ntouchdown"
            else:
                label = f"{100 * cell['mean_deviation_m']:.0f}"
                if cell.get("deviation_ci95"):
                    dlo, dhi = cell["deviation_ci95"]
                    label += f"\n{100 * dlo:.0f}-{100 * dhi:.0f}"
            ax.text(i, j, label, ha="center", va="center", fontsize=size, color="k")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


def _cell_text(cell: Mapping[str, Any] | None, key: str) -> str:
    if cell is None:
        return "-"
    if key == "success_rate":
        return f"{cell['inside_target']}/{cell['runs']}"
    value = cell["mean_deviation_m"]
    return "-" if value is None else f"{100 * value:.1f}"


def _text_grid(doc: Mapping[str, Any], key: str) -> list[str]:
    env = doc["envelope"]
    xs, ys = env["x"]["values"], env["y"]["values"]
    cells = _cells(doc)
    corner = f"{env['y']['key']} \\ {env['x']['key']}"
    width = max(9, *(len(f"{v:g}") + 2 for v in xs))
    lines = [f"{corner:<30}" + "".join(f"{v:>{width}g}" for v in xs)]
    for j in reversed(range(len(ys))):  # the highest row first, as on the heatmap
        row = "".join(f"{_cell_text(cells.get((i, j)), key):>{width}}" for i in range(len(xs)))
        lines.append(f"{ys[j]:<30g}{row}")
    return lines


def format_envelope(doc: Mapping[str, Any]) -> str:
    """The text ``hil envelope`` prints: both grids and the totals.

    Args:
        doc: The results document.

    Returns:
        The lines.
    """
    env = doc["envelope"]
    nx, ny = len(env["x"]["values"]), len(env["y"]["values"])
    t = doc["totals"]
    lines = [
        f"hil envelope {env['name']}: {env['scenario']}, {nx} x {ny} cells x "
        f"{len(env['seeds'])} seed(s) = {t['runs']} runs, {doc['wall_s']:.1f} s "
        f"({doc['jobs']} job(s))",
        "",
        "landings inside the 60x60 cm target / runs",
        *_text_grid(doc, "success_rate"),
        "",
        "mean deviation at touchdown, cm (- : no touchdown)",
        *_text_grid(doc, "mean_deviation_m"),
        "",
        f"all cells: {t['inside_target']}/{t['runs']} inside the target, {t['errors']} error(s)",
    ]
    return "\n".join(lines)


def _cells_table(doc: Mapping[str, Any]) -> str:
    env = doc["envelope"]
    rows = [
        f"<table><tr><th>{html.escape(env['x']['key'])}</th><th>{html.escape(env['y']['key'])}"
        "</th><th>runs</th><th>errors</th><th>inside</th><th>success rate (Wilson 95% CI)</th>"
        "<th>mean deviation (t 95% CI)</th><th>mean time</th></tr>"
    ]
    for c in doc["cells"]:
        lo, hi = c["ci95"]
        rate = "-" if c["success_rate"] is None else f"{100 * c['success_rate']:.0f}%"
        dev = "-" if c["mean_deviation_m"] is None else f"{100 * c['mean_deviation_m']:.1f} cm"
        if c.get("deviation_ci95"):
            dev += f" ({100 * c['deviation_ci95'][0]:.1f}-{100 * c['deviation_ci95'][1]:.1f})"
        time = "-" if c["mean_time_s"] is None else f"{c['mean_time_s']:.1f} s"
        rows.append(
            f"<tr><td>{c['x']:g}</td><td>{c['y']:g}</td><td>{c['runs']}</td><td>{c['errors']}</td>"
            f"<td>{c['inside_target']}</td><td>{rate} ({100 * lo:.0f}-{100 * hi:.0f}%)</td>"
            f"<td>{dev}</td><td>{time}</td></tr>"
        )
    rows.append("</table>")
    return "\n".join(rows)


def render_envelope_html(doc: Mapping[str, Any], png: bytes, comparison: str | None = None) -> str:
    """A self-contained page: settings, the heatmaps inline, every cell, the comparison.

    Args:
        doc: The results document.
        png: `heatmap_png` of it.
        comparison: The text of `hil.report.envelope_regress.format_envelope_comparison`.

    Returns:
        The HTML document.
    """
    env = doc["envelope"]
    data = base64.b64encode(png).decode("ascii")
    name = html.escape(env["name"])
    parts: Sequence[str] = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>hil envelope {name}</title>",
        "<style>body { font-family: system-ui, sans-serif; margin: 2em; color: #222; } "
        "table { border-collapse: collapse; font-size: 0.9em; } "
        "th, td { border: 1px solid #ccc; padding: 0.2em 0.6em; text-align: right; } "
        "th { background: #f2f2f2; } img { max-width: 100%; } "
        "pre { background: #f7f7f7; padding: 0.8em; }</style></head><body>",
        f"<h1>hil envelope {name}</h1>",
        f"<p>{html.escape(env.get('description', ''))}</p>",
        f"<p>scenario <code>{html.escape(env['scenario'])}</code> &middot; "
        f"{len(env['seeds'])} seed(s) a cell &middot; policy "
        f"<code>{html.escape(env['policy'])}</code> &middot; detector "
        f"<code>{html.escape(env['detector'])}</code> &middot; {doc['jobs']} job(s), "
        f"{doc['wall_s']:.1f} s &middot; hil {html.escape(__version__)}</p>",
        f'<img alt="success rate and mean deviation heatmaps" src="data:image/png;base64,{data}">',
        "<h2>Cells</h2>",
        _cells_table(doc),
    ]
    if comparison:
        parts = [*parts, "<h2>Against the baseline</h2>", f"<pre>{html.escape(comparison)}</pre>"]
    return "\n".join([*parts, "</body></html>"]) + "\n"
