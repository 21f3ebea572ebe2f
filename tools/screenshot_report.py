"""Screenshots of a suite's HTML report, rendered by Debian's Chromium (headless).

Usage: python tools/screenshot_report.py REPORT.html [--out DIR] [--widths 1400,800]
       [--height 2000] [--section ID ...] [--check]

Writes ``DIR/<report>-<width>.png`` for each width (``-<section>`` added where a
section of the page, e.g. ``runs``, is scrolled to by its anchor) and prints each
path. ``--check`` also lays the page out at each width and prints what does not
fit (a table wider than the page, an image shrunk under 90 %), exit 1 if anything.
A check a person makes by looking: the report as a flight-test engineer opens it,
at a desktop width and a narrow one. Needs ``chromium`` (``apt-get install
chromium``); without it, one line and exit 2. Not part of the tests' route: the
browser costs install time, and the tests parse the HTML the report writes instead.
"""

from __future__ import annotations

import argparse
import html
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: Chromium's flags: headless on a machine with no display, GPU or network (without
#: the background-networking ones it stalls on a closed network).
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)
#: One screenshot's limit, s (a report renders in about one).
TIMEOUT_S = 60.0
#: Run in the page once laid out: what does not fit the window. A table box
#: (``.scroll``) wider than the page scrolls, so part of it is out of sight; an
#: image shown under 90 % of its pixels has its text shrunk. The findings go into
#: the body's ``data-layout`` attribute, read back from ``--dump-dom``.
_PROBE = """<script>
window.addEventListener("load", () => {
  const found = [];
  const page = document.documentElement;
  if (page.scrollWidth > page.clientWidth + 1)
    found.push(`page ${page.scrollWidth} px wide`);
  document.querySelectorAll(".scroll").forEach((box) => {
    if (box.scrollWidth > box.clientWidth + 1) {
      const head = box.previousElementSibling;
      const name = head && head.id ? head.id : "a";
      found.push(`${name} table ${box.scrollWidth} px in ${box.clientWidth}`);
    }
  });
  document.querySelectorAll("img").forEach((img) => {
    if (img.naturalWidth && img.clientWidth < 0.9 * img.naturalWidth)
      found.push(`${img.alt} shown at ${img.clientWidth} of ${img.naturalWidth} px`);
  });
  document.body.setAttribute("data-layout", found.join("; ") || "fits");
});
</script>"""
#: Leaves out what comes before a section, so the shot starts at its heading.
_FROM = """<script>
const head = document.getElementById(SECTION);
if (head) while (head.previousElementSibling) head.previousElementSibling.remove();
</script>"""


def chromium() -> str | None:
    """The Chromium binary on PATH (Debian names it ``chromium``), or None."""
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _chromium(binary: str, page: str, width: int, height: int, *what: str) -> str:
    """Run Chromium headless on an HTML text; its stdout.

    The page goes to a temporary file (the report is self-contained: nothing
    beside it is needed), so that a script can be added to a copy, never to the
    report itself.

    Raises:
        RuntimeError: Chromium exited non-zero.
    """
    with tempfile.TemporaryDirectory(prefix="hil-chromium-") as tmp:
        path = Path(tmp) / "page.html"
        path.write_text(page, "utf-8")
        argv = [
            binary,
            *FLAGS,
            f"--user-data-dir={Path(tmp) / 'profile'}",
            f"--window-size={width},{height}",
            *what,
            path.as_uri(),
        ]
        done = subprocess.run(argv, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    if done.returncode != 0:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"chromium exited {done.returncode}: {tail}")
    return done.stdout


def _inject(page: str, script: str) -> str:
    return page.replace("</body>", script + "</body>", 1)


def screenshot(
    binary: str, page: str, png: Path, width: int, height: int, section: str | None = None
) -> None:
    """Render the HTML text ``page`` into ``png`` at ``width`` x ``height`` CSS px.

    Args:
        binary: Chromium.
        page: The report's text.
        png: The file to write.
        width: Window width, px.
        height: Window height, px.
        section: An ``id`` of the page: the shot starts there (what comes before
            it is left out of the copy: a headless shot does not scroll to an anchor).

    Raises:
        RuntimeError: Chromium failed or wrote no file.
    """
    if section is not None:
        page = _inject(page, _FROM.replace("SECTION", json.dumps(section)))
    png.unlink(missing_ok=True)
    _chromium(binary, page, width, height, f"--screenshot={png.resolve()}")
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no {png}")


def layout(binary: str, page: str, width: int, height: int) -> str:
    """What does not fit a ``width`` px window (``fits``: all does), by `_PROBE`.

    Raises:
        RuntimeError: Chromium failed or the probe did not run.
    """
    dom = _chromium(binary, _inject(page, _PROBE), width, height, "--dump-dom")
    found = re.search(r'<body[^>]*data-layout="([^"]*)"', dom)
    if found is None:
        raise RuntimeError("the layout probe did not run")
    return html.unescape(found.group(1))


def _widths(text: str) -> list[int]:
    try:
        widths = [int(w) for w in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--widths: not integers: {text!r}") from None
    if not widths or any(not 200 <= w <= 4000 for w in widths):
        raise argparse.ArgumentTypeError(f"--widths: each in [200, 4000] px: {text!r}")
    return widths


def main(argv: list[str] | None = None) -> int:
    """Take the screenshots; 0 done, 2 bad input or no Chromium."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path, help="the report (hil suite --report PATH.html)")
    parser.add_argument("--out", type=Path, default=None, help="folder (default: the report's)")
    parser.add_argument("--widths", type=_widths, default=[1400, 800], help="px, comma-separated")
    parser.add_argument("--height", type=int, default=2000, help="window height, px")
    parser.add_argument(
        "--section", action="append", default=[], help="an anchor of the page (e.g. deviation)"
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="also say, per width, what does not fit (exit 1 if anything)",
    )
    args = parser.parse_args(argv)
    report: Path = args.report
    if not report.is_file():
        print(f"screenshot_report: no such report: {report}", file=sys.stderr)
        return 2
    if not 200 <= args.height <= 16000:
        print(f"screenshot_report: --height: in [200, 16000] px: {args.height}", file=sys.stderr)
        return 2
    binary = chromium()
    if binary is None:
        print(
            "screenshot_report: chromium not found on PATH (install it: apt-get install chromium)",
            file=sys.stderr,
        )
        return 2
    out: Path = args.out or report.parent
    out.mkdir(parents=True, exist_ok=True)
    page = report.read_text("utf-8")
    try:
        for width in args.widths:
            for section in [None, *args.section]:
                suffix = f"-{section}" if section else ""
                png = out / f"{report.stem}-{width}{suffix}.png"
                screenshot(binary, page, png, width, args.height, section)
                print(png)
        misfits = 0
        for width in args.widths if args.check else []:
            found = layout(binary, page, width, args.height)
            misfits += found != "fits"
            print(f"at {width} px: {found}")
    except (RuntimeError, subprocess.TimeoutExpired) as exc:
        print(f"screenshot_report: {exc}", file=sys.stderr)
        return 1
    return 1 if misfits else 0


if __name__ == "__main__":
    sys.exit(main())
