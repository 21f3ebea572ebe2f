"""A self-contained HTML report of a suite run: one file, plots inlined as PNG.

The page holds the verdict, the totals, the paper's table per scenario, the plots
of `hil.report.plots` (embedded as ``data:image/png;base64`` URIs, so the file can
be mailed or archived as a CI artifact and opens offline), every run with its
outcome, excursion (a fly-away flagged), digest and the reason of a failure in
words, the tracebacks of the runs that raised and, when a baseline was given, the
comparison of `hil.report.regress`.
"""

from __future__ import annotations

import base64
import html
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path

from hil import __version__
from hil.report import plots
from hil.report.runner import SuiteRun
from hil.report.suite import Suite
from hil.report.summary import format_suite_summary, run_counts
from hil.report.table import paper_table
from hil.results import LandingResult, Record, RunError, landings, run_id, totals_json

__all__ = ["render_html", "write_html"]

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; max-width: 1400px; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0 1em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
td { white-space: nowrap; } td.why, td.rate { white-space: normal; }
.nw { white-space: nowrap; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
tr.inside td { background: #eefaf0; } tr.outside td, tr.timeout td { background: #fdecea; }
tr.error td { background: #fff4d6; }
tr.why td { border-top: none; color: #5a1a14; }
.pass { color: #17803d; font-weight: bold; } .fail { color: #b3261e; font-weight: bold; }
pre { background: #f7f7f7; padding: 0.8em; font-size: 0.85em;
      white-space: pre-wrap; overflow-wrap: anywhere; }
.scroll { max-width: 100%; overflow-x: auto; }
.panels { display: flex; flex-wrap: wrap; gap: 0.5em; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
.panels img { margin: 0; }
code { font-size: 0.85em; }
td.digest code { word-break: break-all; }
@media (max-width: 1000px) {
  body { margin: 1em; }
  table { font-size: 0.78em; } th, td { padding: 0.2em 0.35em; }
  td.digest, td.run, td.exc { white-space: normal; }
}
"""

#: The runs table's columns (the reason of a failure is a row of its own beneath).
_RUN_COLUMNS = (
    "run",
    "outcome",
    "deviation",
    "dx",
    "dy",
    "time",
    "frames",
    "target lost",
    "excursion",
    "wall",
    "digest",
)


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _panels(panels: list[tuple[str, bytes]], what: str) -> str:
    """Panels side by side, as many as the page's width holds, none shrunk."""
    images = "".join(_img(png, f"{name}: {what}") for name, png in panels)
    return f'<div class="panels">{images}</div>'


def _h2(anchor: str, title: str) -> str:
    """A section's heading, its anchor for a link (``report.html#runs``)."""
    return f'<h2 id="{anchor}">{html.escape(title)}</h2>'


def _scroll(table: str) -> str:
    """A table in a box of the page's width: wider, it scrolls there, not the page."""
    return f'<div class="scroll">{table}</div>'


def _fmt(value: object, unit: str = "", scale: float = 1.0, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, int | float):
        return f"{scale * value:.{digits}f}{unit}"
    return html.escape(str(value))


def _totals_table(run: SuiteRun) -> str:
    rows = [
        '<table><tr><th class="l">scenario</th><th>runs</th><th>errors</th><th>inside</th>'
        "<th>success rate (95% CI)</th><th>mean dev</th><th>median dev</th><th>p95 dev</th>"
        "<th>mean time</th><th>target-lost frames</th></tr>"
    ]
    groups = [
        (s.name, [r for r in run.records if r.scenario == s.name]) for s in run.suite.scenarios
    ]
    for name, mine in [*groups, ("all", list(run.records))]:
        t = totals_json(mine)
        ci = t["ci95"]
        assert isinstance(ci, list)
        # The interval may go to a line of its own, never split itself.
        rate = (
            f'<span class="nw">{_fmt(t["success_rate"], "%", 100)}</span> '
            f'<span class="nw">({100 * ci[0]:.1f}-{100 * ci[1]:.1f}%)</span>'
            if t["success_rate"] is not None
            else "-"
        )
        cls = ' style="font-weight:bold"' if name == "all" else ""
        rows.append(
            f'<tr{cls}><td class="l">{html.escape(name)}</td><td>{t["runs"]}</td>'
            f"<td>{t['errors']}</td><td>{t['inside_target']}</td>"
            f'<td class="rate">{rate}</td>'
            f"<td>{_fmt(t['mean_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['median_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['p95_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['mean_time_s'], ' s')}</td><td>{t['target_lost_frames']}</td></tr>"
        )
    rows.append("</table>")
    return _scroll("\n".join(rows))


def _run_cell(scenario: str, seed: int) -> str:
    """A run's name; on a narrow page it may break before its seed, nowhere else."""
    rid = run_id(scenario, seed)
    head, _, tail = rid.rpartition("-")
    return (
        f'<td class="l run"><span class="nw">{html.escape(head)}</span>-<wbr>'
        f'<span class="nw">{html.escape(tail)}</span></td>'
    )


def _runs_table(run: SuiteRun) -> str:
    head = "".join(
        f'<th class="l">{c}</th>' if c in ("run", "outcome", "digest") else f"<th>{c}</th>"
        for c in _RUN_COLUMNS
    )
    rows = [f"<table><tr>{head}</tr>"]
    span = len(_RUN_COLUMNS)
    for r in run.records:
        rid = _run_cell(r.scenario, r.seed)
        if isinstance(r, RunError):
            rows.append(
                f'<tr class="error">{rid}<td class="l">error</td>'
                f'<td colspan="{span - 2}" class="l why">{html.escape(r.error)}</td></tr>'
            )
            continue
        outcome = "inside" if r.inside_target else ("outside" if r.landed else "timeout")
        excursion = f'<span class="nw">{_fmt(r.excursion_m, " m")}</span>' + (
            ' <b class="nw">fly-away</b>' if r.fly_away else ""
        )
        rows.append(
            f'<tr class="{outcome}">{rid}<td class="l">{outcome}</td>'
            f"<td>{_fmt(r.deviation_m, ' cm', 100)}</td><td>{_fmt(r.dx_m, ' cm', 100)}</td>"
            f"<td>{_fmt(r.dy_m, ' cm', 100)}</td><td>{_fmt(r.time_s, ' s')}</td>"
            f"<td>{r.frames_processed}</td><td>{r.target_lost_frames}</td>"
            f'<td class="exc">{excursion}</td>'
            f"<td>{_fmt(r.wall_s, ' s', digits=2)}</td>"
            f'<td class="l digest"><code>{html.escape(r.digest[:16])}</code></td></tr>'
        )
        if not r.inside_target:
            # The reason is a sentence: a row of the table's width, under its run.
            rows.append(
                f'<tr class="{outcome} why"><td colspan="{span}" class="l why">'
                f"why it failed: {html.escape(r.outcome())}</td></tr>"
            )
    rows.append("</table>")
    return _scroll("\n".join(rows))


def _description(suite: Suite, records: Sequence[Record]) -> str:
    """The file's description, marked as its words where it names another seed count.

    The description is its author's text (``x 10 seeds``); on a ``--seeds 3`` run
    it would contradict the counts beside it, so it says what this run flew.
    """
    if not suite.description:
        return ""
    text = html.escape(suite.description)
    flown = len({r.seed for r in records})
    said = [int(n) for n in re.findall(r"(\d+)\s*seeds?\b", suite.description)]
    if records and any(n != flown for n in said):
        seeds = "seed" if flown == 1 else "seeds"
        text += f" <em>(the suite file's words; this run flew {flown} {seeds})</em>"
    return f'<p class="desc">{text}</p>'


def render_html(
    run: SuiteRun, *, verdict: list[str] | None = None, comparison: str | None = None
) -> str:
    """Build the report page.

    Args:
        run: The suite run (with traces for the trajectory and latency plots).
        verdict: The reasons the suite failed (empty or None: it passed).
        comparison: The text of `hil.report.regress.format_comparison`, if any.

    Returns:
        The HTML document.
    """
    suite, records, traces = run.suite, run.records, run.traces
    reasons = verdict or []
    status = (
        '<span class="pass">PASS</span>'
        if not reasons
        else '<span class="fail">FAIL</span>: ' + html.escape("; ".join(reasons))
    )
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>hil suite {html.escape(suite.name)}</title>",
        f"<style>{_CSS}</style></head><body>",
        f"<h1>hil suite {html.escape(suite.name)}</h1>",
        _description(suite, records),
        f"<p>{html.escape(run_counts(suite, records, '×'))} &middot; policy "
        f"<code>{html.escape(suite.policy_spec)}</code> "
        f"&middot; detector <code>{html.escape(suite.detector)}</code> &middot; geometry "
        f"<code>{html.escape(suite.geometry)}</code> &middot; {run.jobs} job(s), "
        f"{run.wall_s:.1f} s wall &middot; hil {html.escape(__version__)}</p>",
        f"<p>Verdict: {status}</p>",
        _h2("totals", "Totals"),
        _totals_table(run),
    ]
    if comparison is not None:
        parts += [_h2("baseline", "Against the baseline"), f"<pre>{html.escape(comparison)}</pre>"]
    parts += [
        _h2("trajectories", "Trajectories (top-down)"),
        "<p>The aircraft per seed (colour, a triangle at its start), the platform (grey, "
        "a square at its end); a touchdown is a green dot inside the target, a red cross "
        "outside it.</p>",
        _panels(plots.trajectory_pngs(suite, records, traces), "top-down trajectories"),
        _h2("altitude", "Altitude"),
        _panels(plots.altitude_pngs(suite, records, traces), "altitude against time"),
        _h2("deviation", "Deviation at touchdown"),
        _img(plots.deviation_cdf_png(suite, records), "deviation CDF"),
        _h2("latency", "Latency"),
        f"<p>Wall-clock per processed frame and stage (budget "
        f"{plots.FRAME_BUDGET_MS:.0f} ms at 8 FPS); the dashed line is the p99.</p>",
        _panels(plots.latency_pngs(traces), "latency histogram"),
    ]
    parts.append(_h2("paper", "The paper's table, per scenario"))
    for scenario in suite.scenarios:
        mine: list[LandingResult] = landings([r for r in records if r.scenario == scenario.name])
        table = paper_table(mine) if mine else "(no landing finished)"
        parts.append(f"<h3>{html.escape(scenario.name)}</h3><pre>{html.escape(table)}</pre>")
    parts += [_h2("runs", "Runs"), _runs_table(run)]
    errors = [r for r in records if isinstance(r, RunError)]
    if errors:
        parts.append(_h2("errors", "Errors"))
        for r in errors:
            parts.append(
                f"<details><summary>{html.escape(run_id(r.scenario, r.seed))}: "
                f"{html.escape(r.error)}</summary><pre>{html.escape(r.detail)}</pre></details>"
            )
    parts += [
        _h2("summary", "Summary (as printed)"),
        f"<pre>{html.escape(format_suite_summary(run))}</pre>",
        "</body></html>",
    ]
    return "\n".join(p for p in parts if p) + "\n"


def write_html(
    path: str | os.PathLike[str],
    run: SuiteRun,
    *,
    verdict: list[str] | None = None,
    comparison: str | None = None,
) -> None:
    """Write `render_html` to a file (overwrites: it is an output)."""
    Path(path).write_text(render_html(run, verdict=verdict, comparison=comparison), "utf-8")
