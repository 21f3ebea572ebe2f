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
from pathlib import Path

from hil import __version__
from hil.report import plots
from hil.report.runner import SuiteRun
from hil.report.summary import format_suite_summary, run_counts
from hil.report.table import paper_table
from hil.results import LandingResult, RunError, landings, run_id, totals_json

__all__ = ["render_html", "write_html"]

_CSS = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; max-width: 1400px; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 0.2em; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0 1em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f2f2f2; } td.l, th.l { text-align: left; }
tr.inside td { background: #eefaf0; } tr.outside td, tr.timeout td { background: #fdecea; }
tr.error td { background: #fff4d6; }
.pass { color: #17803d; font-weight: bold; } .fail { color: #b3261e; font-weight: bold; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; }
code { font-size: 0.85em; }
"""


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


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
        rate = (
            f"{_fmt(t['success_rate'], '%', 100)} ({100 * ci[0]:.1f}-{100 * ci[1]:.1f}%)"
            if t["success_rate"] is not None
            else "-"
        )
        cls = ' style="font-weight:bold"' if name == "all" else ""
        rows.append(
            f'<tr{cls}><td class="l">{html.escape(name)}</td><td>{t["runs"]}</td>'
            f"<td>{t['errors']}</td><td>{t['inside_target']}</td><td>{rate}</td>"
            f"<td>{_fmt(t['mean_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['median_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['p95_deviation_m'], ' cm', 100)}</td>"
            f"<td>{_fmt(t['mean_time_s'], ' s')}</td><td>{t['target_lost_frames']}</td></tr>"
        )
    rows.append("</table>")
    return "\n".join(rows)


def _runs_table(run: SuiteRun) -> str:
    rows = [
        '<table><tr><th class="l">run</th><th class="l">outcome</th><th>deviation</th>'
        "<th>dx</th><th>dy</th><th>time</th><th>frames</th><th>target lost</th>"
        "<th>excursion</th>"
        '<th>wall</th><th class="l">digest</th><th class="l">why it failed</th></tr>'
    ]
    for r in run.records:
        rid = html.escape(run_id(r.scenario, r.seed))
        if isinstance(r, RunError):
            rows.append(
                f'<tr class="error"><td class="l">{rid}</td><td class="l">error</td>'
                f'<td colspan="10" class="l">{html.escape(r.error)}</td></tr>'
            )
            continue
        outcome = "inside" if r.inside_target else ("outside" if r.landed else "timeout")
        why = "" if r.inside_target else html.escape(r.outcome())
        excursion = _fmt(r.excursion_m, " m") + (" <b>fly-away</b>" if r.fly_away else "")
        rows.append(
            f'<tr class="{outcome}"><td class="l">{rid}</td><td class="l">{outcome}</td>'
            f"<td>{_fmt(r.deviation_m, ' cm', 100)}</td><td>{_fmt(r.dx_m, ' cm', 100)}</td>"
            f"<td>{_fmt(r.dy_m, ' cm', 100)}</td><td>{_fmt(r.time_s, ' s')}</td>"
            f"<td>{r.frames_processed}</td><td>{r.target_lost_frames}</td><td>{excursion}</td>"
            f"<td>{_fmt(r.wall_s, ' s', digits=2)}</td>"
            f'<td class="l"><code>{html.escape(r.digest[:16])}</code></td>'
            f'<td class="l">{why}</td></tr>'
        )
    rows.append("</table>")
    return "\n".join(rows)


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
        # The file's description is its author's words (they may name the file's
        # seed count); the counts after it are those of the runs flown.
        f"<p>{html.escape(suite.description)}</p>" if suite.description else "",
        f"<p>{html.escape(run_counts(suite, records, '×'))} &middot; policy "
        f"<code>{html.escape(suite.policy_spec)}</code> "
        f"&middot; detector <code>{html.escape(suite.detector)}</code> &middot; geometry "
        f"<code>{html.escape(suite.geometry)}</code> &middot; {run.jobs} job(s), "
        f"{run.wall_s:.1f} s wall &middot; hil {html.escape(__version__)}</p>",
        f"<p>Verdict: {status}</p>",
        "<h2>Totals</h2>",
        _totals_table(run),
    ]
    if comparison is not None:
        parts += ["<h2>Against the baseline</h2>", f"<pre>{html.escape(comparison)}</pre>"]
    parts.append("<h2>Trajectories (top-down)</h2>")
    parts.append(_img(plots.trajectories_png(suite, records, traces), "top-down trajectories"))
    parts.append("<h2>Altitude</h2>")
    parts.append(_img(plots.altitude_png(suite, records, traces), "altitude against time"))
    parts.append("<h2>Deviation at touchdown</h2>")
    parts.append(_img(plots.deviation_cdf_png(suite, records), "deviation CDF"))
    parts.append("<h2>Latency</h2>")
    parts.append(_img(plots.latency_png(traces), "latency histograms"))
    parts.append("<h2>The paper's table, per scenario</h2>")
    for scenario in suite.scenarios:
        mine: list[LandingResult] = landings([r for r in records if r.scenario == scenario.name])
        table = paper_table(mine) if mine else "(no landing finished)"
        parts.append(f"<h3>{html.escape(scenario.name)}</h3><pre>{html.escape(table)}</pre>")
    parts += ["<h2>Runs</h2>", _runs_table(run)]
    errors = [r for r in records if isinstance(r, RunError)]
    if errors:
        parts.append("<h2>Errors</h2>")
        for r in errors:
            parts.append(
                f"<details><summary>{html.escape(run_id(r.scenario, r.seed))}: "
                f"{html.escape(r.error)}</summary><pre>{html.escape(r.detail)}</pre></details>"
            )
    parts += [
        "<h2>Summary (as printed)</h2>",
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
