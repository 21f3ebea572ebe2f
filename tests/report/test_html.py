"""The HTML report: one self-contained file with its plots embedded."""

import base64
import re

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_the_report_embeds_its_png_plots_and_needs_no_other_file(smoke_cli_run):
    text = smoke_cli_run.html_path.read_text()
    assert text.startswith("<!DOCTYPE html>")
    images = re.findall(r'<img alt="([^"]*)" src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    alts = [alt for alt, _ in images]
    # A panel per scenario (trajectories, altitude), the CDF, a panel per stage.
    for scenario in ("static", "linear"):
        assert f"{scenario}: top-down trajectories" in alts
        assert f"{scenario}: altitude against time" in alts
    assert "deviation CDF" in alts
    assert {"detect: latency histogram", "total: latency histogram"} <= set(alts)
    for _, data in images:
        assert base64.b64decode(data).startswith(PNG_MAGIC)
    # Self-contained: no external scripts, stylesheets or images.
    assert not re.search(r'(src|href)="(?!data:)', text)


def test_the_report_holds_the_verdict_the_table_and_every_run(smoke_cli_run):
    text = smoke_cli_run.html_path.read_text()
    words = re.sub(r"<[^>]+>", "", text)  # a run's name has a break point in it
    assert 'class="pass">PASS' in text
    assert "Average distance from the center" in text
    for run in ("static-seed1", "static-seed2", "linear-seed1", "linear-seed2"):
        assert run in words
    for title in ("Trajectories", "Altitude", "Deviation", "Latency"):
        assert re.search(f"<h2[^>]*>{title}", text)
