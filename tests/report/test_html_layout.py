"""The report's page as a browser lays it out, checked from the HTML it writes: the
findings of a screenshot check (tools/screenshot_report.py) at 1400 and 800 px,
each turned into a rule on the page's text, so no browser is needed here."""

import base64
import dataclasses
import re
import struct
from html.parser import HTMLParser

from matplotlib.backends.backend_agg import FigureCanvasAgg

from hil.report.html import render_html
from hil.report.plots import deviation_cdf_figure
from hil.report.runner import SuiteRun
from hil.report.suite_file import load_suite
from hil.results import RunError

from .conftest import REPO, make_landing

#: The content width of an 800 px window (the narrow page's margins are 1em).
NARROW_PX = 800 - 2 * 16
#: What a panel may be for two to sit side by side there (a 0.5em gap, borders).
PANEL_PX = (NARROW_PX - 8) // 2 - 2


class Page(HTMLParser):
    """The tags of a page as (tag, attributes, parent tags), and each cell's text."""

    def __init__(self, text: str) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str], tuple[str, ...]]] = []
        self.stack: list[str] = []
        self.rows: list[list[tuple[dict[str, str], str]]] = []
        self._cell: dict[str, str] | None = None
        self._text = ""
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = {k: v or "" for k, v in attrs}
        self.tags.append((tag, a, tuple(self.stack)))
        if tag in ("wbr", "img", "meta", "br"):
            return
        self.stack.append(f"{tag}.{a.get('class', '')}#{a.get('id', '')}")
        if tag == "tr":
            self.rows.append([])
        elif tag in ("td", "th"):
            self._cell, self._text = a, ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.rows[-1].append((self._cell, self._text))
            self._cell = None
        while self.stack:
            if self.stack.pop().startswith(f"{tag}."):
                break

    def handle_data(self, data):
        if self._cell is not None:
            self._text += data


def _png_width(src: str) -> int:
    data = base64.b64decode(src.removeprefix("data:image/png;base64,"))
    return struct.unpack(">I", data[16:20])[0]  # IHDR's width


def _run(suite_path=None, records=None, seeds=None):
    suite = load_suite(suite_path or REPO / "fixtures" / "suites" / "smoke.toml")
    if seeds is not None:
        suite = suite.with_seeds(seeds)
    if records is None:
        records = [
            make_landing("static", 1),
            make_landing("static", 2, inside=False, deviation=0.58),
            make_landing(
                "linear",
                1,
                landed=False,
                time_s=75.0,
                final_phase="TRACKING",
                estimate_error_m=50.8,
                end_distance_m=47.4,
                first_seen_s=0.0,
                first_seen_distance_m=4.8,
                excursion_m=47.4,
                fly_away=True,
            ),
            make_landing("linear", 2),
        ]
    return SuiteRun(suite, tuple(records), tuple(None for _ in records), 1.0, 1)


def _css(text: str) -> str:
    return re.search(r"<style>(.*?)</style>", text, re.S).group(1)


def test_a_failure_s_reason_is_a_row_of_the_table_s_width_under_its_run():
    # At 800 px the reason was a 12th column off the page's right edge, one word a
    # line: rows 400 px tall, the reason out of sight.
    run = _run()
    page = Page(render_html(run))
    runs = [r for r in page.rows if r and r[0][1].replace("-", "").startswith(("static", "linear"))]
    header = next(r for r in page.rows if r and r[0][1] == "run")
    columns = len(header)
    assert "why it failed" not in [h for _, h in header]
    for record in run.records:
        name = f"{record.scenario}-seed{record.seed}"
        i = next(i for i, r in enumerate(page.rows) if r and r[0][1] == name)
        assert len(page.rows[i]) == columns
        below = page.rows[i + 1] if i + 1 < len(page.rows) else []
        if record.inside_target:
            assert not below or not below[0][1].startswith("why it failed")
            continue
        ((attrs, text),) = below
        assert attrs["colspan"] == str(columns)
        assert text == f"why it failed: {record.outcome()}"
    assert len(runs) >= 4


def test_every_table_is_in_a_box_of_the_page_s_width_and_text_wraps():
    # A table wider than the page widened the page (944 px at 800); the printed
    # summary's long lines ran off the right edge.
    text = render_html(_run())
    page = Page(text)
    tables = [parents for tag, _, parents in page.tags if tag == "table"]
    assert tables
    for parents in tables:
        assert parents[-1].startswith("div.scroll")
    css = _css(text)
    assert re.search(r"\.scroll \{[^}]*overflow-x: auto", css)
    assert re.search(r"pre \{[^}]*white-space: pre-wrap", css)
    # A number never breaks from its unit ("20.2 / s" at 1400 px); a sentence may.
    assert re.search(r"(^|\n)td \{ white-space: nowrap; \}", css)
    assert re.search(r"td\.why[^{]*\{ white-space: normal; \}", css)


def test_a_run_s_name_breaks_only_before_its_seed():
    # "red- / clay- / wind- / seed1" at 800 px; now "red-clay-wind- / seed1".
    text = render_html(_run())
    cell = '<td class="l run"><span class="nw">static</span>-<wbr><span class="nw">seed1</span>'
    assert cell in text
    assert re.search(r"\.nw \{ white-space: nowrap; \}", _css(text))


def test_every_plot_is_shown_at_its_size_on_an_800_px_page():
    # The panels were one PNG per plot, 1134 px (3 scenarios) to 1512 px (4 columns)
    # wide: at 800 px shrunk to half, their 6 pt legends 4 px tall. Now one PNG per
    # panel, two side by side there, and the CDF within the page even for the
    # release suite's 28 scenarios (its legend goes under the axes).
    suite = load_suite(REPO / "fixtures" / "suites" / "release.toml").with_seeds(1)
    records = [make_landing(s.name, 1) for s in suite.scenarios]
    text = render_html(SuiteRun(suite, tuple(records), tuple(None for _ in records), 1.0, 1))
    page = Page(text)
    images = [(a, parents) for tag, a, parents in page.tags if tag == "img"]
    panels = [a for a, parents in images if parents[-1].startswith("div.panels")]
    assert len(panels) == 2 * len(suite.scenarios) + 1  # + "no timings recorded"
    for a in panels:
        assert _png_width(a["src"]) <= PANEL_PX, a["alt"]
    for a, _ in images:
        assert _png_width(a["src"]) <= NARROW_PX, a["alt"]


def test_the_cdf_legend_names_a_scenario_none_of_whose_runs_landed():
    # Missing from the legend, it looked as if the scenario had not been flown.
    suite = load_suite(REPO / "fixtures" / "suites" / "smoke.toml")
    records = [make_landing("static", 1), make_landing("linear", 1, landed=False)]
    fig = deviation_cdf_figure(suite, records)
    (legend,) = fig.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels[:2] == ["static", "linear (none landed)"]
    (ax,) = fig.axes
    line = next(ln for ln in ax.get_lines() if ln.get_label() == "linear (none landed)")
    assert set(line.get_ydata()) == {0.0}
    assert ax.get_ylim()[0] < 0.0  # drawn above the axis' spine, not on it


def test_the_cdf_overflow_count_and_legend_lie_outside_the_plotted_area():
    # The count's box sat inside the axes, over the target line at 30 cm.
    suite = load_suite(REPO / "fixtures" / "suites" / "smoke.toml")
    body = [make_landing("static", i, deviation=0.01 * i) for i in range(1, 20)]
    records = [*body, make_landing("linear", 1, inside=False, deviation=0.58)]
    fig = deviation_cdf_figure(suite, records)
    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw_without_rendering()
    (ax,) = fig.axes
    plotted = ax.get_window_extent(renderer)
    holders = [t for t in [*ax.texts, ax.title] if "beyond" in t.get_text()]
    assert holders
    for artist in [*holders, *fig.legends]:
        box = artist.get_window_extent(renderer)
        assert not box.overlaps(plotted), artist


def test_the_description_says_which_seeds_this_run_flew():
    # "every built-in scenario x 10 seeds" above "28 scenarios x 2 seeds = 56 runs".
    run = _run(seeds=1, records=[make_landing("static", 1)])

    def described(words):
        suite = dataclasses.replace(run.suite, description=words)
        return render_html(dataclasses.replace(run, suite=suite))

    flew = "x 10 seeds <em>(the suite file's words; this run flew 1 seed)</em>"
    assert flew in described("x 10 seeds")
    # Where the words match the run, they stand alone.
    assert '<p class="desc">1 seed</p>' in described("1 seed")


def test_an_error_row_spans_the_table():
    records = [
        make_landing("static", 1),
        RunError(scenario="linear", seed=1, policy="baseline", error="boom", detail="tb"),
    ]
    page = Page(render_html(_run(records=records)))
    header = next(r for r in page.rows if r and r[0][1] == "run")
    row = next(r for r in page.rows if r and r[0][1] == "linear-seed1")
    assert sum(int(a.get("colspan", "1")) for a, _ in row) == len(header)
